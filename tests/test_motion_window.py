"""The universal tracker (`motion_window` kind): its contract block, the window terms in lockstep
between the env and the evaluator, the evaluator building the window from clip files, a short
multi-clip training, and bad clips refused by the CLI. Uses clips the test makes itself; the tests
on G1 Moves files skip where the motion data folder is absent."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from legged_rl.cli import main
from legged_rl.compose import compose_config
from legged_rl.config import RandomizationConfig
from legged_rl.contract.motion_window import DEFAULT_OFFSETS, frame_size, window_block
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import Contract
from legged_rl.errors import UserError
from legged_rl.eval.kinds import command_kind
from legged_rl.eval.motion import params_with_clip
from legged_rl.eval.motion_window import MotionWindowSchedule
from legged_rl.eval.sim2sim import Sim2Sim
from legged_rl.export.onnx_export import build_contract, export_run, read_metadata
from legged_rl.logging.mcap_log import read_scalars
from legged_rl.motion.clip import from_joint_trajectory
from legged_rl.motion.data import load_model, motion_data_dir, robot_spec
from legged_rl.terms.observations import TERMS
from legged_rl.train import load_run_config, make_env, train

FPS = 50.0
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
WINDOW_LOCKSTEP_TERMS = {"motion_window", "motion_window_anchor_pos_b"}
"""The shared terms the lockstep below covers (tests/test_tracking_eval.py counts them)."""
TINY = ["algo.actor_hidden_dims=[32,32]", "algo.critic_hidden_dims=[32,32]"]


def moving_clip(
    path: Path, seconds: float, joint: str, amplitude: float, hz: float, fps: float = FPS
) -> Path:
    """The G1 at its home pose moving one joint pair (left and right) sinusoidally, through our FK."""
    cfg = compose_config(["task=tracking_g1", "task.motion.clip=unused"])
    spec = robot_spec("g1")
    t = np.arange(int(round(seconds * fps))) / fps
    names = list(cfg.robot.joint_names)
    joints = np.tile(np.array(cfg.robot.default_joint_pos), (len(t), 1))
    for side in ("left", "right"):
        joints[:, names.index(f"{side}_{joint}")] += amplitude * np.sin(2 * np.pi * hz * t)
    root_pos = np.stack([0.05 * t, np.zeros_like(t), np.full_like(t, 0.79)], axis=-1)  # a slow drift forward
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    header = {
        "source": "synthetic",
        "licence": "Apache-2.0",
        "attribution": "legged_rl tests",
        "made_by": "tests/test_motion_window.py",
        "robot_model": spec.model,
    }
    from_joint_trajectory(load_model(spec.model), fps, root_pos, root_quat, joints, names, header).save(path)
    return path


@pytest.fixture(scope="module")
def clips(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    root = tmp_path_factory.mktemp("clips")
    return [
        moving_clip(root / "arms.npz", 3.0, "shoulder_pitch_joint", 0.3, 0.5),
        moving_clip(root / "elbows.npz", 2.0, "elbow_joint", 0.4, 1.0),
    ]


def universal_config(clips: list[Path], *overrides: str, task: str = "tracking_g1_universal"):
    listed = ",".join(str(c) for c in clips)
    return compose_config(
        [
            f"task={task}",
            f"task.motion.clip={clips[0]}",
            f"task.motion.clips=[{listed}]",
            "task.motion.validation_clips=[]",
            "progress=false",
            *overrides,
        ]
    )


@pytest.fixture(scope="module")
def policy(clips: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("universal") / "run"
    cfg = universal_config(
        clips, "num_envs=4", "max_iterations=1", "algo.num_steps_per_env=4", f"run_dir={run}", *TINY
    )
    train(cfg)
    export_run(run)
    return run / "policy.onnx"


def window_params(num_joints: int = 2, frames: int = 3) -> dict:
    """A small valid `motion_window` block (one tracked body, `num_joints` joints)."""
    vec3 = [[0.0] * 3] * frames
    return {
        "fps": 50.0,
        "anchor_body": "a",
        "body_names": ["a"],
        "end_effector_bodies": [],
        "anchor_height_limit_m": 0.25,
        "anchor_gravity_limit": 0.8,
        "end_effector_height_limit_m": 0.25,
        "clip": {},
        "reference": {
            "root_pos": vec3,
            "root_quat": [[1.0, 0.0, 0.0, 0.0]] * frames,
            "root_lin_vel": vec3,
            "root_ang_vel": vec3,
            "joint_pos": [[0.0] * num_joints] * frames,
            "joint_vel": [[0.0] * num_joints] * frames,
            "body_pos": [[[0.0] * 3]] * frames,
            "body_quat": [[[1.0, 0.0, 0.0, 0.0]]] * frames,
        },
        "window": window_block(list(DEFAULT_OFFSETS)),
    }


# ----- the contract block -----
def test_the_window_block_survives_a_contract_round_trip(clips: list[Path]) -> None:
    cfg = universal_config(clips, "num_envs=1")
    env = make_env(cfg)
    contract = build_contract(cfg, env)
    assert contract.command_kind == "motion_window"
    back = Contract.from_metadata(contract.to_metadata())
    assert back.command == contract.command
    window = back.command_params["window"]
    assert window["offsets"] == list(DEFAULT_OFFSETS) and window["past_end"] == "hold_last"
    sizes = {t["name"]: t["size"] for t in back.observation}
    assert sizes["motion_window"] == len(DEFAULT_OFFSETS) * frame_size(env.num_actions)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda p: p.pop("window"), "lack window"),
        (lambda p: p["window"].pop("past_end"), "must have exactly"),
        (lambda p: p["window"].update(offsets=[0, 5, 2]), "increasing whole numbers"),
        (lambda p: p["window"].update(offsets=[]), "increasing whole numbers"),
        (lambda p: p["window"].update(offsets=[0, 1.5]), "increasing whole numbers"),
        (lambda p: p["window"].update(offsets=[0, 10**6]), "increasing whole numbers"),
        (lambda p: p["window"].update(frame=["joint_pos"]), "this evaluator builds"),
        (lambda p: p["window"].update(anchor_pos="anchor_pos_w"), "this evaluator builds"),
        (lambda p: p["window"].update(past_end="loop"), "past_end"),
        (lambda p: p.pop("fps"), "lack fps"),
        (lambda p: p["reference"].update(joint_pos=[[0.0, 0.0]]), "differ in length"),
    ],
)
def test_a_broken_window_block_is_refused_in_one_line(change, message: str) -> None:
    validate = command_kind("motion_window").validate
    good = window_params()
    validate(copy.deepcopy(good))
    bad = copy.deepcopy(good)
    change(bad)
    with pytest.raises(ContractError, match=message) as err:
        validate(bad)
    assert "\n" not in str(err.value)


# ----- the library command -----
def test_the_library_splits_off_validation_clips_and_refuses_one_in_both(clips: list[Path]) -> None:
    from tasks.tracking.universal import training_clips

    motion = universal_config(clips).task.motion
    motion.clips, motion.validation_clips = [str(clips[0])], [str(clips[1])]
    assert training_clips(motion) == [clips[0]]
    motion.clips = [str(clips[0].parent / "*.npz")]  # a glob: the held-out clip is removed from it
    assert training_clips(motion) == [clips[0]]
    motion.clips = [str(c) for c in clips]  # named in both lists
    with pytest.raises(UserError, match="never trained on"):
        training_clips(motion)


def test_starts_spread_over_clips_and_the_window_holds_each_clips_last_frame(clips: list[Path]) -> None:
    env = make_env(universal_config(clips, "num_envs=16"))
    m = env.commands
    assert set(m.clip_id.tolist()) == {0, 1}, "starts are drawn from every clip"
    m.frame[:] = m.clip_end - 3  # near the end of each env's clip
    frames = m.window_frames
    assert (frames <= m.clip_end[:, None]).all() and (frames[:, -1] == m.clip_end).all()
    assert (frames[:, 0] == m.frame).all()


def test_the_log_gives_each_clips_success_from_the_episodes_that_ended(clips: list[Path]) -> None:
    m = make_env(universal_config(clips, "num_envs=4")).commands
    m.clip_id[:] = torch.tensor([0, 1, 1, 0])  # arms, elbows, elbows, arms
    terminated = torch.tensor([True, False, True, False])
    log = m.episode_log(torch.tensor([0, 1, 2]), terminated)  # env 3 is still running
    assert log["Library/success/arms"].tolist() == [0.0]
    assert log["Library/success/elbows"].tolist() == [1.0, 0.0]
    assert log["Library/success"].tolist() == [0.0, 1.0, 0.0]


# ----- env and evaluator in lockstep -----
@pytest.fixture(scope="module")
def teacher_policy(clips: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An exported (untrained) privileged teacher of the library."""
    run = tmp_path_factory.mktemp("teacher") / "run"
    short = ["num_envs=4", "max_iterations=1", "algo.num_steps_per_env=4", *TINY]
    train(universal_config(clips, *short, f"run_dir={run}", task="tracking_g1_universal_teacher"))
    return export_run(run)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["policy", "teacher_policy"])
def test_window_observation_matches_the_evaluator_built_from_the_clip_file(
    which: str, clips: list[Path], request: pytest.FixtureRequest
) -> None:
    # The deployable tracker, and the teacher whose privileged terms (true base velocity, each
    # frame's reference anchor position, foot contacts) the evaluator computes itself.
    policy = request.getfixturevalue(which)
    assert set(TERMS) >= WINDOW_LOCKSTEP_TERMS
    cfg = load_run_config(policy.parent)
    cfg.task.motion.start = "uniform"
    cfg.task.randomization = RandomizationConfig()  # the evaluator's model is the unrandomised one
    env = make_env(cfg, num_envs=1)
    env.add_noise = False
    gen = torch.Generator().manual_seed(3)

    def small_action() -> torch.Tensor:
        return 0.1 * (2.0 * torch.rand(1, env.num_actions, generator=gen) - 1.0)

    for _ in range(2):
        env.step(small_action())
    sim = Sim2Sim(policy)
    c = sim.contract
    # Everything the policy reads, the critic's window terms too, in one evaluator frame.
    m = env.commands
    clip = int(m.clip_id[0])
    params = params_with_clip(c.command_params, clips[clip], c.joint_names)
    schedule = command_kind("motion_window").schedule(params, c.control_dt_s, np.random.default_rng(0))
    assert isinstance(schedule, MotionWindowSchedule)
    mujoco.mj_setState(sim.model, sim.data, env.backend.state[0], INTEGRATION)
    sim.robot.last_action[:] = env.last_action[0].numpy()
    sim.robot.step_count = int(env.episode_length_buf[0])
    contacts = 0.0
    for _ in range(3):
        action = small_action()
        _, _, done, _ = env.step(action)
        assert not done.any()
        sim.robot.step(action[0].double().numpy())
        assert np.array_equal(sim.data.qpos, env.qpos[0].numpy())
        schedule.frame = int(m.frame[0] - m.clip_start[clip])
        sim.robot.motion = schedule.frame_state(sim.robot)
        state = sim.robot.state()
        for name in WINDOW_LOCKSTEP_TERMS:
            np.testing.assert_allclose(TERMS[name](state), TERMS[name](env)[0].numpy(), rtol=0, atol=1e-6)
        obs_env = env.get_observations()["policy"][0].numpy()
        obs_sim = Sim2Sim(policy).policy.observe(sim.robot.state())
        np.testing.assert_allclose(obs_sim, obs_env, rtol=0, atol=1e-6)
        contacts += float(env.foot_contact.sum())
    assert contacts > 0, "the feet must touch the ground in the compared steps"


# ----- the evaluator on clip files -----
G1_MOVES = (motion_data_dir() or Path("/nonexistent")) / "g1" / "g1_moves"
needs_g1_moves = pytest.mark.skipif(
    not (G1_MOVES / "bonus" / "B_HandsUp.npz").is_file(),
    reason="the G1 Moves clips are not in the motion data folder (../shared/data/motions)",
)


def window_at(policy: Path, clip: Path | str, frame: int) -> np.ndarray:
    """The `motion_window` command built by the evaluator from `clip` at `frame`, robot on frame 0."""
    sim = Sim2Sim(policy)
    c = sim.contract
    params = params_with_clip(c.command_params, clip, c.joint_names)
    schedule = MotionWindowSchedule(params, c.control_dt_s, np.random.default_rng(0))
    sim.robot.reset()
    schedule.reset(sim.robot, 0)
    schedule.frame = frame
    return TERMS["motion_window"](type("S", (), {"motion": schedule.frame_state(sim.robot)}))


@pytest.mark.slow
@needs_g1_moves
def test_the_window_from_a_g1_moves_csv_equals_the_one_from_its_npz(policy: Path, tmp_path: Path) -> None:
    from legged_rl.motion.cli import load_robot_clip

    csv = G1_MOVES / "bonus" / "B_HandsUp.csv"
    ours = tmp_path / "hands_up.npz"
    load_robot_clip(csv)[0].save(ours)
    for frame in (0, 100, 300):
        from_csv = window_at(policy, csv, frame)
        np.testing.assert_array_equal(window_at(policy, ours, frame), from_csv)  # our NPZ of it: exactly
        # The dataset's own NPZ: its own FK (to ~1e-5) and velocities, and it lacks the CSV's last
        # frame; the root's angular velocity at frame 0 differs by its one-sided difference.
        if frame > 0:
            dataset = window_at(policy, G1_MOVES / "bonus" / "B_HandsUp.npz", frame)
            np.testing.assert_allclose(dataset, from_csv, rtol=0, atol=1e-3)


# ----- bad clips at the command line -----
@pytest.mark.slow
def test_the_cli_refuses_a_wrong_robot_a_short_clip_and_a_corrupt_file(
    policy: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    quad = compose_config(["task=velocity_flat_quadruped"])
    spec_model = quad.robot.mjcf
    model = load_model(spec_model)
    names = list(quad.robot.joint_names)
    t = np.arange(20) / FPS
    header = {
        "source": "synthetic",
        "licence": "Apache-2.0",
        "attribution": "",
        "made_by": "",
        "robot_model": spec_model,
    }
    root_pos = np.tile([0.0, 0.0, 0.3], (len(t), 1))
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    joints = np.tile(np.array(quad.robot.default_joint_pos), (len(t), 1))
    wrong = tmp_path / "quadruped.npz"
    from_joint_trajectory(model, FPS, root_pos, root_quat, joints, names, header).save(wrong)
    # 10 ms at 200 Hz: one frame at the policy's 50 Hz.
    short = moving_clip(tmp_path / "short.npz", 0.01, "elbow_joint", 0.1, 1.0, fps=200.0)
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"not a zip file at all")
    for bad, words in (
        (wrong, "lacks the policy's joints"),
        (short, "control step"),
        (corrupt, "not a readable NPZ"),
    ):
        argv = ["eval", str(policy), "--motion", str(bad), "--no-video", "--out", str(tmp_path / "o")]
        assert main(argv) == 2, bad
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err, err


@pytest.mark.slow
def test_eval_on_several_clips_gives_a_row_per_clip_and_a_summary(
    policy: Path, clips: list[Path], tmp_path: Path
) -> None:
    out = tmp_path / "many"
    argv = ["eval", str(policy), "--motion", str(clips[0]), "--motion", str(clips[1]), "--episodes", "1"]
    assert main([*argv, "--no-video", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert [Path(r["clip"]).name for r in report["per_clip"]] == ["arms.npz", "elbows.npz"]
    for key in (
        "success_rate",
        "clips_tracked",
        "mpjpe_anchor_mm",
        "mpjpe_global_mm",
        "joint_error_rad",
        "root_drift_m",
    ):
        assert np.isfinite(report[key]), key
    assert report["per_clip"][1]["frames_tracked"] <= 100  # the 2 s clip, not the embedded 3 s one
    assert report["per_clip"][1]["clip_frames"] == 100
    for row in report["per_clip"]:  # the share of each clip played before the loss
        assert row["tracked_share"] == pytest.approx(row["frames_tracked"] / row["clip_frames"])
        assert 0.0 < row["tracked_share"] <= 1.0
    shares = [row["tracked_share"] for row in report["per_clip"]]
    assert report["tracked_share"] == pytest.approx(np.mean(shares))
    for row in report["per_clip"]:  # each failed episode says when and why the clip was lost
        assert len(row["lost"]) == row["episodes"] - row["successes"]
        assert all(
            lost["lost_cause"] in {"joint range", "ground contact", "fall", "drift"} for lost in row["lost"]
        )
    folder = tmp_path / "folder"
    assert (
        main(
            [
                "eval",
                str(policy),
                "--motion",
                str(clips[0].parent),
                "--episodes",
                "1",
                "--no-video",
                "--out",
                str(folder),
            ]
        )
        == 0
    )
    assert json.loads((folder / "report.json").read_text())["clips"] == 2


# ----- a short training on two clips -----
@pytest.mark.slow
def test_short_multi_clip_training_raises_the_tracking_reward(clips: list[Path], tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(
        universal_config(
            clips,
            "seed=1",
            "num_envs=32",
            "max_iterations=10",
            "algo.num_steps_per_env=16",
            "algo.num_learning_epochs=2",
            "algo.num_mini_batches=2",
            "algo.init_noise_std=0.3",
            "algo.actor_hidden_dims=[64,64]",
            "algo.critic_hidden_dims=[64,64]",
            f"run_dir={run}",
        )
    )
    scalars = read_scalars(run / "train.mcap")
    # The run's progress per clip is in its log (the sampler's success rate of each clip's starts).
    for key in ("Library/success/arms", "Library/success/elbows", "Library/success"):
        values = [v for _, v in scalars[key]]
        assert values and all(0.0 <= v <= 1.0 for v in values), (key, values)
    assert 0.0 < scalars["Sampling/entropy"][-1][1] <= 1.0
    for key, factor in (("Episode_Reward/motion_body_pos", 1.3), ("Train/mean_reward", 1.5)):
        values = [v for _, v in scalars[key]]
        first, last = np.mean(values[:3]), np.mean(values[-3:])
        assert last > factor * first, f"{key} went {first:.4f} -> {last:.4f}"


# ----- teacher-student over the library -----
@pytest.mark.slow
def test_teacher_student_and_fine_tune_give_a_deployable_window_policy(
    clips: list[Path], teacher_policy: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    short = ["num_envs=4", "max_iterations=1", "algo.num_steps_per_env=4", *TINY]
    teacher, student, tuned = teacher_policy.parent, tmp_path / "student", tmp_path / "tuned"
    privileged = {t.name for t in load_run_config(teacher).task.group_terms("policy")}
    assert {"base_lin_vel", "motion_window_anchor_pos_b", "foot_contact"} <= privileged

    student_task = "tracking_g1_universal_student"
    train(universal_config(clips, *short, f"teacher_run={teacher}", f"run_dir={student}", task=student_task))
    train(
        universal_config(
            clips,
            *short,
            "algo=ppo_bc_tracking",
            f"teacher_run={teacher}",
            f"init_from={student}",
            f"run_dir={tuned}",
            task=student_task,
        )
    )
    # The teacher is scored in sim2sim on the privileged inputs it trained with.
    argv = ["eval", str(teacher_policy), "--motion", str(clips[1]), "--episodes", "1"]
    assert main([*argv, "--no-video", "--out", str(tmp_path / "teacher_eval")]) == 0, capsys.readouterr().err
    for run in (student, tuned):
        contract = Contract.from_metadata(read_metadata(export_run(run)))
        assert contract.command_kind == "motion_window" and contract.history_length == 5
        assert [t["name"] for t in contract.observation] == [
            "motion_window",
            "base_ang_vel",
            "projected_gravity",
            "joint_pos_rel",
            "joint_vel",
            "last_action",
        ], "the student reads the window and proprioception only"
        out = tmp_path / f"{run.name}_eval"
        argv = ["eval", str(run / "policy.onnx"), "--motion", str(clips[1]), "--episodes", "1"]
        assert main([*argv, "--no-video", "--out", str(out)]) == 0, capsys.readouterr().err
        assert np.isfinite(json.loads((out / "report.json").read_text())["mpjpe_anchor_mm"])


@pytest.mark.slow
def test_both_splits_of_the_library_are_reported(clips: list[Path], tmp_path: Path) -> None:
    sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
    import tracking_splits

    run = tmp_path / "run"
    cfg = universal_config(
        clips, "num_envs=4", "max_iterations=1", "algo.num_steps_per_env=4", f"run_dir={run}", *TINY
    )
    cfg.task.motion.clips = [str(clips[0].parent / "*.npz")]
    cfg.task.motion.validation_clips = [str(clips[1])]  # held out of what the glob matches
    train(cfg)
    export_run(run)
    assert {k: [p.name for p in v] for k, v in tracking_splits.split_clips(run).items()} == {
        "validation": ["elbows.npz"],
        "training": ["arms.npz"],
    }
    out = tmp_path / "splits"
    argv = [str(run), str(run / "policy.onnx"), "--out", str(out)]
    assert tracking_splits.main([*argv, "--episodes", "2", "1"]) == 0
    table = (out / "splits.md").read_text()
    assert "| validation | 1 |" in table and "| training | 1 |" in table
    for split, episodes in (("validation", 2), ("training", 1)):
        report = json.loads((out / split / "report.json").read_text())
        assert report["clips"] == 1 and report["per_clip"][0]["episodes"] == episodes
    assert tracking_splits.main([*argv, "--episodes", "2", "1", "1"]) == 2  # not one per split
    import compare_trackers

    table = tmp_path / "table.md"
    assert compare_trackers.main(["teacher=" + str(out), "again=" + str(out), "--out", str(table)]) == 0
    figures = json.loads(table.with_suffix(".json").read_text())
    held = json.loads((out / "validation" / "report.json").read_text())
    assert figures["again"]["validation"]["success_rate"] == held["success_rate"]
    assert "| teacher | validation | 1 |" in table.read_text()
    assert compare_trackers.main(["teacher=" + str(tmp_path), "--out", str(table)]) == 2  # no reports
    assert compare_trackers.main([str(out), "--out", str(table)]) == 2  # no NAME=
