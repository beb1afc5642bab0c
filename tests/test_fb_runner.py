"""FB's off-policy runner on the real fb_tiny_quad env: true final observations in the buffer, the
seeded warm-up, the update ratio, logs, atomic checkpoints and resume; `legged-rl prompt`; and the
CI smoke test: a reward prompt of a short FB training beats random z's on that reward."""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from pathlib import Path

import pytest
import torch
import yaml
from conftest import small_config
from omegaconf import OmegaConf

from legged_rl.algorithms import get_algorithm, register
from legged_rl.algos.fb import prompting
from legged_rl.algos.fb.replay import ReplayBuffer
from legged_rl.algos.fb.runner import BUFFER_FILE, FBRunner, build_runner
from legged_rl.checkpoint import load_checkpoint
from legged_rl.cli import main
from legged_rl.compose import compose_config
from legged_rl.errors import UserError
from legged_rl.export.onnx_export import export_run
from legged_rl.logging.mcap_log import read_run_scalars, run_segments
from legged_rl.train import CONFIG_FILE, make_env, train

# Every test here trains or starts a process: `make test-fast` skips them.
pytestmark = pytest.mark.slow

NUM_ENVS, STEPS = 8, 4  # 32 transitions per iteration
TINY = [
    "task=fb_tiny_quad",
    f"num_envs={NUM_ENVS}",
    "progress=false",
    f"algo.num_steps_per_env={STEPS}",
    "algo.z_dim=8",
    "algo.forward_hidden_dims=[32,32]",
    "algo.actor_hidden_dims=[32,32]",
    "algo.backward_hidden_dims=[16,16]",
    "algo.batch_size=32",
    "algo.buffer_capacity=4096",
    "algo.warmup_steps=32",
]


def fb_config(*overrides: str):
    return compose_config([*TINY, *overrides])


def fb_runner(tmp_path: Path, *overrides: str) -> FBRunner:
    cfg = fb_config(*overrides)
    return build_runner(cfg, make_env(cfg), tmp_path, progress=False)


def record_steps(runner: FBRunner) -> list:
    """Every (obs, reward, done, extras) the runner's env returns, in order."""
    seen, step = [], runner.env.step

    def recording(actions):
        seen.append(step(actions))
        return seen[-1]

    runner.env.step = recording  # the instance attribute shadows the method
    return seen


def same(a, b) -> bool:
    """Equal state: tensors bitwise, containers element by element."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], *needles: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert all(n in err for n in needles), err
    return err


# ----- collection -----
def test_the_buffer_holds_final_observations_at_episode_ends(tmp_path: Path) -> None:
    runner = fb_runner(tmp_path, "task.episode_length_s=0.1")  # 5 steps: time-outs at steps 5 and 10
    seen = record_steps(runner)
    step = runner.env.step

    def fall_env_0_at_step_3(actions):
        if len(seen) == 2:
            runner.env.qpos[0, 2] = 0.0  # far below the fall height: env 0 terminates this step
        return step(actions)

    runner.env.step = fall_env_0_at_step_3
    runner.learn(3)
    data = runner.buffer.chronological()
    assert len(data["obs"]) == 3 * STEPS * NUM_ENVS
    ended = 0
    for t, (obs, _, done, extras) in enumerate(seen):
        rows = slice(t * NUM_ENVS, (t + 1) * NUM_ENVS)
        time_out = extras["time_outs"].bool()
        assert torch.equal(data["terminated"][rows].bool(), done.bool() & ~time_out)
        if t + 1 < len(seen):  # the next transition starts where the env continued: the reset obs
            assert torch.equal(data["obs"][(t + 1) * NUM_ENVS : (t + 2) * NUM_ENVS], obs["policy"])
        ids = extras.get("final_observation_ids", torch.zeros(0, dtype=torch.long)).tolist()
        for i in range(NUM_ENVS):
            stored_goal, stored_obs = data["next_goal"][rows][i], data["next_obs"][rows][i]
            if i not in ids:
                assert torch.equal(stored_goal, obs["backward"][i]) and torch.equal(
                    stored_obs, obs["policy"][i]
                )
                continue
            final = extras["final_observation"][ids.index(i)]
            assert torch.equal(stored_goal, final["backward"]) and torch.equal(stored_obs, final["policy"])
            assert not torch.equal(stored_goal, obs["backward"][i])  # not the reset observation
            ended += 1
    terminated = data["terminated"].bool()
    assert terminated[2 * NUM_ENVS] and int(terminated.sum()) == 1  # env 0's fall, nothing else
    # Env 0: its fall at step 3 and a time-out at step 8; the others: time-outs at steps 5 and 10.
    assert ended == 2 + 2 * (NUM_ENVS - 1)
    # Per iteration, the mean length of the episodes that ended in it: env 0's 3 steps, then 5-step ones.
    lengths = [v for _, v in read_run_scalars(run_segments(tmp_path))["Episode/length_s"]]
    assert lengths == pytest.approx([0.06, 0.1, 0.1])


# ----- warm-up and the update ratio -----
def test_the_warm_up_is_seeded_random_actions_without_updates(tmp_path: Path) -> None:
    runs = [
        fb_runner(tmp_path / name, "algo.warmup_steps=64", "algo.num_updates=1", "algo.update_every_steps=1")
        for name in "ab"
    ]
    actor = [p.clone() for p in runs[0].agent.actor.parameters()]
    for runner in runs:
        runner.learn(2)  # 64 transitions: all warm-up
        assert runner.agent.num_updates == 0
    assert all(torch.equal(p, q) for p, q in zip(runs[0].agent.actor.parameters(), actor, strict=True))
    actions = [r.buffer.chronological()["action"] for r in runs]
    assert torch.equal(actions[0], actions[1])  # seeded
    assert actions[0].min() < -0.9 and actions[0].max() > 0.9 and abs(actions[0].mean()) < 0.1  # uniform
    runs[0].learn(1)
    assert runs[0].agent.num_updates == STEPS * NUM_ENVS  # one per transition past the warm-up


def test_updates_follow_the_ratio_with_the_remainder_carried_and_are_logged(tmp_path: Path) -> None:
    # 3 updates per 20 transitions, 32 per iteration, the first 16 warm-up: 2.4, 4.8, 4.8, 4.8 owed.
    runner = fb_runner(
        tmp_path,
        "algo.warmup_steps=16",
        "algo.num_updates=3",
        "algo.update_every_steps=20",
        "task.episode_length_s=0.1",
    )
    runner.learn(4)
    assert runner.agent.num_updates == (4 * 32 - 16) * 3 // 20 == 16
    curves = read_run_scalars(run_segments(tmp_path))
    assert [v for _, v in curves["Train/updates"]] == [2, 5, 5, 4]
    assert [v for _, v in curves["Train/buffer_size"]] == [32, 64, 96, 128]
    assert [s for s, _ in curves["Loss/fb_loss"]] == [0, 1, 2, 3]
    assert {"Loss/ortho_loss", "Loss/actor_loss", "Perf/total_fps", "Episode_Prompt/stand_still"} <= set(
        curves
    )
    assert all(0.0 <= v <= 1.0 for _, v in curves["Episode_Prompt/stand_still"])


# ----- checkpoints and resume -----
@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 iterations of tiny FB with its buffer saved, checkpoints at 2 and 4; short episodes."""
    run = tmp_path_factory.mktemp("fb") / "run"
    cfg = fb_config(
        "max_iterations=4", "algo.save_interval=2", "algo.save_buffer=true", "task.episode_length_s=0.5"
    )
    train(dataclasses.replace(cfg, run_dir=str(run)))
    return run


def test_checkpoints_hold_the_runner_state_and_load_safely(trained_run: Path) -> None:
    names = {p.name for p in trained_run.iterdir()} - {prompting.PROMPTS_DIR}
    assert names == {BUFFER_FILE, CONFIG_FILE, "model_2.pt", "model_4.pt", "train.mcap"}  # no partial writes
    checkpoint = load_checkpoint(trained_run / "model_4.pt")  # the weights-only loader accepts it
    get_algorithm("fb").check_checkpoint(checkpoint, "model_4.pt")
    assert checkpoint["iterations_done"] == 4 and checkpoint["transitions"] == 4 * 32
    assert checkpoint["buffer_saved"] and {"env_state", "generator", "rollout_z"} <= set(checkpoint)
    assert len(ReplayBuffer.from_file(trained_run / BUFFER_FILE)) == 4 * 32


def test_a_failed_save_leaves_no_checkpoint_or_buffer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    runner = fb_runner(tmp_path, "algo.save_interval=1", "algo.save_buffer=true")
    real_save = torch.save

    def killed_mid_write(obj, path, *args, **kwargs):
        Path(path).write_bytes(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", killed_mid_write)
    with pytest.raises(OSError):
        runner.learn(1)
    assert not list(tmp_path.glob("model_*.pt")) and not (tmp_path / BUFFER_FILE).exists()
    monkeypatch.setattr(torch, "save", real_save)
    fb_runner(tmp_path)  # a new runner clears the buffer's unfinished write (train.py the checkpoint's)
    assert not (tmp_path / f".{BUFFER_FILE}.tmp").exists()


def test_resume_restores_weights_buffer_and_iteration_count(trained_run: Path, tmp_path: Path) -> None:
    cfg = fb_config("algo.save_interval=2", "algo.save_buffer=true", "task.episode_length_s=0.5")
    saved = load_checkpoint(trained_run / "model_4.pt")
    runner = build_runner(cfg, make_env(cfg), trained_run, progress=False)
    runner.load(trained_run / "model_4.pt")
    assert runner.current_learning_iteration == 4 and runner.transitions == 4 * 32
    assert same(runner.agent.state_dict(), saved["agent"])  # networks, optimisers, normalisers, RNG
    assert torch.equal(runner.generator.get_state(), saved["generator"])
    assert same(runner.rollout_z.state_dict(), saved["rollout_z"])
    restored = runner.buffer.chronological()
    for key, value in ReplayBuffer.from_file(trained_run / BUFFER_FILE).chronological().items():
        assert torch.equal(restored[key], value), key

    run = tmp_path / "run"  # a copy, so the module's run stays as it was
    shutil.copytree(trained_run, run)
    resumed = dataclasses.replace(cfg, run_dir=str(run), resume=True, max_iterations=6)
    train(resumed)
    assert load_checkpoint(run / "model_6.pt")["iterations_done"] == 6
    steps = [s for s, _ in read_run_scalars(run_segments(run))["Train/buffer_size"]]
    assert steps == list(range(6)) and (run / "train.1.mcap").is_file()


def test_resume_without_a_saved_buffer_warms_up_again(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ratio = ("algo.num_updates=1", "algo.update_every_steps=8")
    runner = fb_runner(tmp_path, "algo.save_interval=1", *ratio)
    runner.learn(2)
    assert runner.agent.num_updates == 4  # the 32 transitions past the warm-up
    resumed = fb_runner(tmp_path, *ratio)
    resumed.load(tmp_path / "model_2.pt")
    out = capsys.readouterr().out
    assert "no saved replay buffer; warming up again for 32 transitions" in out
    assert len(resumed.buffer) == 0
    updates = resumed.agent.num_updates
    resumed.learn(1)  # 32 transitions: the new warm-up
    assert resumed.agent.num_updates == updates and resumed.current_learning_iteration == 3


# ----- export -----
def test_export_hands_an_fb_run_to_the_algorithms_exporter(trained_run: Path, tmp_path: Path) -> None:
    fb = get_algorithm("fb")
    assert fb.export is None and fb.exporter == "legged_rl.export.fb_export:export_run"
    calls = []

    def exporter(run_dir: Path, out: Path | None) -> Path:
        calls.append((run_dir, out))
        return tmp_path / "fb.onnx"

    register(dataclasses.replace(fb, exporter=exporter), replace=True)
    try:
        assert export_run(trained_run, tmp_path / "x.onnx") == tmp_path / "fb.onnx"
        with pytest.raises(UserError, match="latest checkpoint"):
            export_run(trained_run, checkpoint=trained_run / "model_2.pt")
    finally:
        register(fb, replace=True)
    assert calls == [(trained_run, tmp_path / "x.onnx")]


# ----- `legged-rl prompt` -----
def test_prompt_writes_a_reward_prompt_and_scores_it(
    trained_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["prompt", str(trained_run), "reward=stand_still", "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    record = json.loads((trained_run / "prompts" / "stand_still.json").read_text())
    assert record["name"] == "stand_still" and record["kind"] == "reward" and len(record["z"]) == 8
    assert record["source"]["samples_from"] == "buffer" and record["source"]["samples"] == 4 * 32
    assert record["source"]["reward"] == {"function": "stand_still", "params": {}}
    run = prompting.load_run(trained_run)
    goals = ReplayBuffer.from_file(trained_run / BUFFER_FILE).chronological()["next_goal"]
    torch.testing.assert_close(torch.tensor(record["z"]), prompting.reward_prompt(run, "stand_still", goals))
    scores = record["eval"]
    assert scores["metric"] == "mean_step_reward" and len(scores["random_z"]) == 8
    assert 0.0 <= scores["prompt"] <= 1.0
    assert f"prompt {scores['prompt']:.4f}" in out
    again = prompting.prompt_return(trained_run, torch.tensor(record["z"]), "stand_still", episodes=2, seed=0)
    assert again == scores["prompt"]  # fixed seed, noise-free actions: deterministic


def test_prompt_writes_a_goal_prompt_from_a_buffer_row(trained_run: Path) -> None:
    assert main(["prompt", str(trained_run), "goal=3", "--no-eval"]) == 0
    record = json.loads((trained_run / "prompts" / "goal_3.json").read_text())
    goal = ReplayBuffer.from_file(trained_run / BUFFER_FILE).chronological()["next_goal"][3]
    assert record["kind"] == "goal" and record["source"]["goal"] == goal.tolist() and "eval" not in record
    torch.testing.assert_close(
        torch.tensor(record["z"]), prompting.load_run(trained_run).agent.backward(goal)
    )


def test_prompt_without_a_saved_buffer_collects_samples(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    train(dataclasses.replace(fb_config("max_iterations=2"), run_dir=str(run)))
    assert main(["prompt", str(run), "reward=walk", "--samples", "200", "--no-eval"]) == 0
    assert "collecting 200 transitions with the trained actor" in capsys.readouterr().out
    source = json.loads((run / "prompts" / "walk.json").read_text())["source"]
    assert source["samples_from"] == "collected" and source["samples"] == 200


def test_prompt_bad_input_is_one_line(
    trained_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    one_line_error(
        capsys, ["prompt", str(trained_run), "reward=moonwalk"], "unknown prompt 'moonwalk'", "stand_still"
    )
    one_line_error(capsys, ["prompt", str(tmp_path / "nowhere"), "reward=walk"], "not a legged_rl run")
    one_line_error(capsys, ["prompt", str(trained_run), "walk"], "expected reward=NAME, goal=INDEX")
    one_line_error(capsys, ["prompt", str(trained_run), "goal=-1"], "or CLIP@SECONDS")
    one_line_error(capsys, ["prompt", str(trained_run), "goal=100000", "--no-eval"], "hold only 128 states")
    ppo = tmp_path / "ppo"
    ppo.mkdir()
    (ppo / CONFIG_FILE).write_text(
        yaml.safe_dump(OmegaConf.to_container(OmegaConf.structured(small_config())))
    )
    one_line_error(capsys, ["prompt", str(ppo), "reward=walk"], "not an FB run (algo=ppo)")


# ----- the CI smoke test -----
@pytest.mark.slow
def test_fb_learns_a_reward_prompt_that_beats_random_z(tmp_path: Path) -> None:
    """About a minute of FB on fb_tiny_quad (61k transitions, 1.9k updates), fixed seed, one thread;
    then the crouch prompt (its base held at 0.15 m, below its 0.20 m stance) against 8 random z's,
    16 full episodes each. Crouch is the prompt a short reward-free run learns: random z's already
    stand still (~0.7), and walking or turning needs far more training."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        start = time.perf_counter()
        run = tmp_path / "smoke"
        train(dataclasses.replace(compose_config(SMOKE), run_dir=str(run)))
        trained = time.perf_counter()
        assert main(["prompt", str(run), "reward=crouch"]) == 0
        scores = json.loads((run / "prompts" / "crouch.json").read_text())["eval"]
    finally:
        torch.set_num_threads(threads)
    report = (
        f"train {trained - start:.0f} s, prompt+eval {time.perf_counter() - trained:.0f} s; crouch: "
        f"prompt {scores['prompt']:.3f}, random z mean {scores['random_z_mean']:.3f}"
        f" (each: {', '.join(f'{v:.3f}' for v in scores['random_z'])})"
    )
    print(report)
    # Measured at this seed: prompt 0.703, random z's 0.098 (0.002-0.270); 63 s on a busy 2-core
    # machine. Seed 2 gave 0.690 against 0.133 (max 0.364), 200 iterations 0.461 against 0.111.
    assert scores["prompt"] > 2.0 * scores["random_z_mean"], report
    assert scores["prompt"] > scores["random_z_mean"] + 0.15, report


SMOKE = [
    "task=fb_tiny_quad",
    "num_envs=64",
    "progress=false",
    "backend.num_threads=1",
    "seed=1",
    "max_iterations=120",
    "algo.num_steps_per_env=8",
    "algo.z_dim=32",
    "algo.forward_hidden_dims=[256,256]",
    "algo.actor_hidden_dims=[256,256]",
    "algo.backward_hidden_dims=[128,128]",
    "algo.batch_size=256",
    "algo.buffer_capacity=200000",
    "algo.warmup_steps=5000",
    "algo.num_updates=16",
    "algo.update_every_steps=512",
    "algo.save_buffer=true",
    "algo.save_interval=1000",
]
