"""FB-CPR on the G1: expert clips encoded by the env, expert windows, the runner with a
discriminator, and goal / motion prompts from clips."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from legged_rl.algos.fb.prompting import make_prompt, motion_prompt, parse_spec
from legged_rl.cli import main
from legged_rl.compose import compose_config
from legged_rl.errors import UserError
from legged_rl.logging.mcap_log import read_scalars
from legged_rl.motion.data import MOTION_DIR_ENV, expand_clips
from legged_rl.terms.quat import rotate_inverse
from legged_rl.train import make_env, train
from tasks.fb.expert import ClipRows, ExpertMotions
from tasks.tracking.tracking import RobotReference

WALK = "assets/motions/g1/deepmimic_walk.npz"
"""A clip in the repository (DeepMimic's walk retargeted to the G1), so CI needs no data folder."""
TINY = [
    "algo.z_dim=16",
    "algo.forward_hidden_dims=[32,32]",
    "algo.backward_hidden_dims=[32,32]",
    "algo.actor_hidden_dims=[32,32]",
    "algo.cpr.discriminator_hidden_dims=[32,32]",
    "algo.cpr.critic_hidden_dims=[32,32]",
    "algo.batch_size=64",
    "algo.cpr.expert_batch_windows=8",
]


def g1_config(*overrides: str):
    return compose_config(
        [
            "task=fbcpr_g1",
            "num_envs=4",
            "progress=false",
            f"task.expert_clips=[{WALK}]",
            "task.heldout_clips=[]",
        ]
        + list(overrides)
    )


@pytest.fixture(scope="module")
def env():
    return make_env(g1_config())


def test_clip_rows_are_the_env_terms_at_the_clip_state(env):
    rows, ref = env.clip_reference(WALK)
    assert rows.shape == (len(ref["joint_pos"]), env.get_observations()["backward"].shape[1])
    f = env.backward_features(rows)
    # Flat ground at 0: the base height is the clip's root height.
    np.testing.assert_allclose(f["base_height"][:, 0], ref["root_pos"][:, 2], atol=1e-5)
    np.testing.assert_allclose(f["joint_pos_rel"], ref["joint_pos"] - env.default_joint_pos, atol=1e-5)
    gravity = rotate_inverse(ref["root_quat"], torch.tensor([[0.0, 0.0, -1.0]], dtype=torch.float64))
    np.testing.assert_allclose(f["projected_gravity"], gravity, atol=1e-5)
    # Hands of a walking robot hang at hip height, below the shoulders.
    hands = f["hand_height"]
    assert bool(((hands > 0.5) & (hands < 1.1)).all())


def test_a_share_of_episodes_starts_on_clip_frames():
    env = make_env(g1_config("num_envs=200", "task.reset_from_clips=0.5", "seed=3"))
    ref = RobotReference.load(env, WALK)
    # Each env's joints against the nearest clip frame: zero for a clip start, the default pose's
    # (reset noise and all) distance for the others.
    gap = torch.cdist(env.joint_pos, ref.joint_pos).min(dim=1).values
    on_clip = gap < 1e-6
    assert 70 <= int(on_clip.sum()) <= 130  # about half of 200
    assert bool((gap[~on_clip] > 0.05).all())
    off_default = (env.joint_pos - env.default_joint_pos).abs().max(dim=1).values
    assert bool((off_default[~on_clip] <= env.task_cfg.reset_joint_noise_rad + 1e-9).all())
    # The clip's height, on the env's own spawn point rather than the clip's ground track.
    frame = torch.cdist(env.joint_pos[on_clip], ref.joint_pos).argmin(dim=1)
    np.testing.assert_allclose(env.base_pos[on_clip, 2], ref.root_pos[frame, 2], atol=1e-9)
    start = env.terrain.spawn_points(torch.arange(env.num_envs))
    np.testing.assert_allclose(env.base_pos[:, :2], start[:, :2], atol=1e-9)


def test_clip_starts_need_clips_and_a_share_in_the_unit_interval():
    with pytest.raises(UserError, match="reset_from_clips must lie in"):
        make_env(g1_config("task.reset_from_clips=1.5"))
    with pytest.raises(UserError, match="reset_from_clips needs task.expert_clips"):
        make_env(g1_config("task.expert_clips=[]"))


def test_expert_windows_stay_inside_one_clip():
    clips = [
        ClipRows("a", torch.stack([torch.zeros(10), torch.arange(10.0)], 1)),
        ClipRows("b", torch.stack([torch.ones(5), torch.arange(5.0)], 1)),
        ClipRows("short", torch.stack([torch.full((2,), 2.0), torch.arange(2.0)], 1)),
    ]
    expert = ExpertMotions(clips, window=4)
    assert expert.names == ["a", "b"] and expert.num_frames == 15  # "short" holds no window
    windows = expert.windows(500, torch.Generator().manual_seed(0))
    assert windows.shape == (500, 4, 2)
    assert bool((windows[:, :, 0] == windows[:, :1, 0]).all())  # one clip per window
    assert bool((windows[:, 1:, 1] - windows[:, :-1, 1] == 1).all())  # consecutive frames
    starts = windows[:, 0]
    assert set(starts[starts[:, 0] == 1, 1].tolist()) == {0.0, 1.0}  # b: 5 frames, 2 starts
    assert len(set(starts[starts[:, 0] == 0, 1].tolist())) == 7
    with pytest.raises(UserError, match="no expert clip"):
        ExpertMotions(clips[2:], window=4)


def test_expand_clips_globs_and_holds_out():
    both = expand_clips(["assets/motions/g1/*.npz"])
    assert [p.stem for p in both] == ["deepmimic_spinkick", "deepmimic_walk"]
    kept = expand_clips(["assets/motions/g1/*.npz"], exclude=["assets/motions/g1/deepmimic_spinkick.npz"])
    assert [p.stem for p in kept] == ["deepmimic_walk"]
    with pytest.raises(UserError, match="match no file"):
        expand_clips(["assets/motions/g1/nothing_*.npz"])
    with pytest.raises(UserError, match="held-out clips assets/motions/g1/deepmimic_walkk.npz match no file"):
        expand_clips(["assets/motions/g1/*.npz"], exclude=["assets/motions/g1/deepmimic_walkk.npz"])


# ----- a fresh clone: no G1 Moves clips in the motion data folder -----
def test_clips_matching_nothing_are_one_line_naming_them_where_it_looked_and_where_they_come_from(
    tmp_path, monkeypatch
):
    patterns = ["g1/g1_moves/dance/*.csv", WALK, "g1/g1_moves/karate/*.csv"]
    for data, where in [(tmp_path, f"motion data folder {tmp_path}"), (tmp_path / "typo", "does not exist")]:
        monkeypatch.setenv(MOTION_DIR_ENV, str(data))
        with pytest.raises(UserError) as err:
            expand_clips(patterns, setting="task.expert_clips")
        message = str(err.value)
        assert "\n" not in message and where in message
        assert message.startswith("task.expert_clips g1/g1_moves/dance/*.csv, g1/g1_moves/karate/*.csv match")
        assert "G1 Moves" in message and "../shared/data/motions" in message and MOTION_DIR_ENV in message


def test_train_without_the_g1_moves_clips_says_in_one_line_what_is_missing(tmp_path, monkeypatch, capsys):
    """`legged-rl train task=fbcpr_g1` as a fresh clone runs it: an empty motion data folder."""
    (tmp_path / "motions").mkdir()
    monkeypatch.setenv(MOTION_DIR_ENV, str(tmp_path / "motions"))
    run_dir = tmp_path / "run"
    code = main(["train", "task=fbcpr_g1", "num_envs=4", "max_iterations=1", f"run_dir={run_dir}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith("legged-rl train: error: task.expert_clips g1/g1_moves/dance/*.csv")
    assert f"motion data folder {tmp_path / 'motions'}" in err and MOTION_DIR_ENV in err
    assert not run_dir.exists(), "a run that never started leaves no run folder"


def test_parse_spec_kinds():
    assert parse_spec("goal=clip.csv@2.5") == ("goal", "clip.csv@2.5")
    assert parse_spec("motion=clip.csv") == ("motion", "clip.csv")
    for bad in ("goal=clip.csv", "goal=clip.csv@-1", "goal=@2", "pose=x", "motion="):
        with pytest.raises(UserError):
            parse_spec(bad)


@pytest.fixture(scope="module")
def cpr_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("fbcpr")
    cfg = g1_config(
        *TINY,
        "num_envs=8",
        "max_iterations=8",
        f"run_dir={run_dir}",
        "algo.warmup_steps=64",
        "algo.num_steps_per_env=8",
        "algo.num_updates=12",
        "algo.update_every_steps=64",
        "algo.cpr.discriminator_lr=1e-3",
        "algo.save_buffer=true",
    )
    train(cfg)
    return run_dir


@pytest.mark.slow
def test_cpr_runner_trains_the_discriminator(cpr_run):
    curves = read_scalars(cpr_run / "train.mcap")
    assert curves["Train/total_updates"][-1][1] == 7 * 12  # the first iteration is the warm-up
    expert = np.array([v for _, v in curves["Loss/expert_logit"]])
    policy = np.array([v for _, v in curves["Loss/policy_logit"]])
    bce = np.array([v for _, v in curves["Loss/discriminator_loss"]])
    # The discriminator learns to tell the walk's states from the flailing policy's (seeded: the
    # logit gap grows 0.10 -> 0.89 over the 84 updates, the loss falls 1.34 -> 1.00).
    assert expert[-1] - policy[-1] > expert[0] - policy[0] + 0.5
    assert bce[-1] < bce[0] - 0.2
    for key in ("Loss/critic_loss", "Loss/q_critic", "Loss/fb_loss", "Loss/gradient_penalty"):
        assert np.isfinite([v for _, v in curves[key]]).all()


@pytest.mark.slow
def test_goal_and_motion_prompts_from_a_clip(cpr_run, env):
    goal_path = make_prompt(cpr_run, f"goal={WALK}@0.5", episodes=2)
    goal = json.loads(goal_path.read_text())
    rows, ref = env.clip_reference(WALK)
    assert goal["kind"] == "goal" and len(goal["z"]) == 16 and goal["source"]["frame"] == 25
    np.testing.assert_allclose(goal["source"]["goal"], rows[25].numpy(), atol=1e-6)
    assert goal["eval"]["metric"] == "goal_feature_rmse"

    motion = json.loads(make_prompt(cpr_run, f"motion={WALK}", episodes=2).read_text())
    z = torch.tensor(motion["z"])
    assert motion["kind"] == "motion" and z.shape == (len(rows), 16)
    np.testing.assert_allclose(z.norm(dim=-1), 4.0, rtol=1e-5)  # norm sqrt(d)
    assert np.shape(motion["reference"]["joint_pos"]) == (len(rows), 29)
    assert motion["reference"]["fps"] == pytest.approx(50.0)
    assert motion["eval"]["metric"] == "joint_pos_rmse" and motion["eval"]["prompt"] > 0.0

    with pytest.raises(UserError, match="lasts"):
        make_prompt(cpr_run, f"goal={WALK}@999", evaluate=False)


def test_motion_prompt_averages_b_over_the_next_frames():
    class Agent:
        def expert_z(self, windows):
            return windows.mean(1)  # stands in for normalise(mean B): checks the windows only

    rows = torch.arange(5.0).unsqueeze(1)
    z = motion_prompt(Agent(), rows, window=2)
    assert z[:, 0].tolist() == [1.5, 2.5, 3.5, 4.0, 4.0]  # frames t+1, t+2; the last one repeated
