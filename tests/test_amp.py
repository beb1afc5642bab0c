"""AMP: features from the env and from a clip agree, the discriminator's losses against hand
numbers, the replay ring, bad clip lists, and a short fixed-seed run where the discriminator and the
style reward move as they should."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import small_config

from legged_rl.algos.amp.discriminator import (
    Discriminator,
    discriminator_loss,
    least_squares_loss,
    style_reward,
)
from legged_rl.algos.amp.replay import TransitionReplay
from legged_rl.compose import compose_config
from legged_rl.errors import UserError
from legged_rl.logging.mcap_log import read_run_scalars, run_segments
from legged_rl.motion.cli import load_robot_clip
from legged_rl.motion.clip import from_joint_trajectory
from legged_rl.motion.lookup import resample
from legged_rl.sim.model import ModelError
from legged_rl.terms.registry import reward_weights
from legged_rl.train import make_env, train
from tasks.amp.amp_task import AMP_GROUP
from tasks.amp.expert import ClipState, motion_frames, transitions
from tasks.tracking.tracking import RobotReference, reference_state

WALK = "assets/motions/g1/deepmimic_walk.npz"
TINY_QUAD = "assets/robots/tiny_quad/tiny_quad.xml"
TINY_QUAD_FEET = ["FL_calf", "FR_calf", "RL_calf", "RR_calf"]


# ----- features: the env's amp group and the clip's, from the same terms -----
def test_a_clip_replayed_in_the_env_gives_the_clips_own_amp_features():
    cfg = small_config("task=amp_g1_walk")
    env = make_env(cfg)
    clip = resample(load_robot_clip(WALK)[0], 1.0 / env.control_dt_s)
    joints = list(env.robot_cfg.joint_names)
    # Every 0.1 s: frames the 30 fps clip and the 50 Hz control grid share, where the resampled
    # body positions are the clip's FK itself (between them they are interpolated, ~1 mm off).
    frames = torch.arange(env.num_envs) * 5
    ids = torch.arange(env.num_envs)
    qpos, qvel = reference_state(
        env, env.default_reset_state(ids)[0], RobotReference(clip, joints, WALK), frames
    )
    env.reset_to_state(ids, qpos, qvel)
    from_env = env.observe_group(AMP_GROUP)

    terms = cfg.task.observations[AMP_GROUP].terms
    state = ClipState(clip, joints, env.default_joint_pos, list(cfg.task.key_bodies), WALK)
    from_clip = motion_frames(terms, state)[frames]
    assert from_env.shape == from_clip.shape == (env.num_envs, 1 + 6 + 3 + 3 + 29 + 29 + 4 * 3)
    torch.testing.assert_close(from_env, from_clip, atol=2e-5, rtol=0)
    # Most features move along the clip (constant ones would agree trivially).
    assert (from_clip.std(0) > 1e-3).float().mean() > 0.5


def test_expert_transitions_pair_consecutive_frames_of_one_clip():
    frames = torch.arange(12.0).reshape(4, 3)
    pairs = transitions(frames)
    assert pairs.shape == (3, 6)
    torch.testing.assert_close(pairs[1], torch.tensor([3.0, 4.0, 5.0, 6.0, 7.0, 8.0]))


def test_the_tasks_expert_rows_come_from_its_clips():
    env = make_env(small_config("task=amp_g1_walk"))
    expert = env.expert_transitions()
    clip = resample(load_robot_clip(WALK)[0], 1.0 / env.control_dt_s)
    assert expert.names == ["deepmimic_walk"]
    assert expert.counts == [clip.num_frames - 1]
    width = env.observe_group(AMP_GROUP).shape[1]
    assert expert.rows.shape == (clip.num_frames - 1, 2 * width)
    # s' of one row is s of the next.
    torch.testing.assert_close(expert.rows[:-1, width:], expert.rows[1:, :width])


# ----- the discriminator's objective against numbers worked by hand -----
def _linear_discriminator(weights: list[float], bias: float) -> Discriminator:
    """D(x) = w·x + b on inputs the normaliser leaves unchanged (mean 0, variance 1)."""
    disc = Discriminator(len(weights), hidden_dims=[])
    disc.normalizer.var.fill_(1.0 - disc.normalizer.eps)
    with torch.no_grad():
        disc.head.weight.copy_(torch.tensor([weights]))
        disc.head.bias.fill_(bias)
    return disc


def test_discriminator_loss_and_gradient_penalty_match_hand_numbers():
    disc = _linear_discriminator([1.0, 2.0], 0.5)
    expert = torch.tensor([[1.0, 0.0], [0.0, 1.0]])  # D = 1.5, 2.5
    policy = torch.tensor([[-1.0, 0.0]])  # D = -0.5
    terms = discriminator_loss(disc, expert, policy, 10.0, 0.05, 5.0e-4)
    # ½ mean(0.5², 1.5²) + ½ 0.5² = 0.625 + 0.125
    assert terms.least_squares.item() == pytest.approx(0.75)
    # ∇D = w everywhere: ||w||² = 5
    assert terms.gradient_penalty.item() == pytest.approx(5.0)
    # 0.75 + (10 / 2)·5 + 0.05·||w||² (no hidden layer: no weight decay)
    assert terms.total.item() == pytest.approx(0.75 + 25.0 + 0.25)
    torch.testing.assert_close(terms.expert_scores, torch.tensor([1.5, 2.5]))


def test_weight_decay_counts_the_hidden_layers_weights():
    disc = Discriminator(2, hidden_dims=[3])
    with torch.no_grad():
        disc.trunk[0].weight.fill_(0.5)  # 6 weights of 0.25 each squared
        disc.trunk[0].bias.fill_(1.0)  # biases are not decayed
    x = torch.zeros(4, 2)
    with_decay = discriminator_loss(disc, x, x, 0.0, 0.0, 2.0).total
    without = discriminator_loss(disc, x, x, 0.0, 0.0, 0.0).total
    assert (with_decay - without).item() == pytest.approx(2.0 * 6 * 0.25)


def test_least_squares_loss_is_zero_at_the_targets():
    assert least_squares_loss(torch.ones(3), -torch.ones(2)).item() == 0.0


def test_style_reward_is_one_at_expert_scores_and_zero_at_policy_scores():
    scores = torch.tensor([1.0, -1.0, 0.0, 3.0, -3.0])
    torch.testing.assert_close(style_reward(scores), torch.tensor([1.0, 0.0, 0.75, 0.0, 0.0]))


# ----- the replay ring -----
def test_replay_keeps_the_latest_rows_across_the_wrap():
    replay = TransitionReplay(capacity=5, width=1)
    replay.add(torch.arange(3.0)[:, None])
    replay.add(torch.arange(3.0, 7.0)[:, None])  # wraps: 5 and 6 overwrite 0 and 1
    assert replay.size == 5
    assert sorted(replay.rows.squeeze(1).tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    replay.add(torch.arange(10.0, 17.0)[:, None])  # more than fit: the newest 5
    assert sorted(replay.rows.squeeze(1).tolist()) == [12.0, 13.0, 14.0, 15.0, 16.0]
    assert set(replay.sample(50).squeeze(1).tolist()) <= {12.0, 13.0, 14.0, 15.0, 16.0}


def test_an_empty_replay_cannot_be_sampled():
    with pytest.raises(RuntimeError, match="empty"):
        TransitionReplay(3, 2).sample(1)


# ----- the tasks -----
def test_amp_g1_style_pays_no_task_reward_and_commands_nothing():
    cfg = compose_config(["task=amp_g1_style"])
    # Its rewards merge onto amp_g1_walk's: each must be switched off, or the "style alone" run
    # would be paid for standing still by the tracking terms.
    assert reward_weights(cfg.task.rewards) == {}
    c = cfg.task.commands
    assert c.lin_vel_x == c.lin_vel_y == c.ang_vel_yaw == [0.0, 0.0]
    assert cfg.task.reset_from_clips == 0.0
    assert reward_weights(compose_config(["task=amp_g1_walk"]).task.rewards), "the walk task pays its terms"


# ----- bad input -----
@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["task.amp_clips=[assets/motions/g1/no_such_clip.npz]"], "task.amp_clips .* match no file"),
        (["task.amp_clips=[]"], "needs task.amp_clips"),
        (
            ["task.key_bodies=[left_ankle_roll_link,no_such_body]"],
            "needs body 'no_such_body'",
        ),
        (["task.observations.amp.history_length=1"], "history_length 2"),
        (
            ["task.observations.amp.terms=[{name: last_action}]"],
            "last_action cannot be computed from a motion clip",
        ),
    ],
)
def test_bad_amp_settings_are_one_line(overrides: list[str], message: str):
    with pytest.raises((UserError, ModelError), match=message) as err:
        env = make_env(small_config("task=amp_g1_walk", *overrides))
        env.expert_transitions()
    assert "\n" not in str(err.value)


def _stand_clip(path: Path, seconds: float = 4.0, fps: float = 50.0) -> Path:
    """A synthetic TinyQuad standing in its default pose, knees breathing by 0.05 rad at 1 Hz: test
    data made here, not motion capture."""
    t = np.arange(int(seconds * fps)) / fps
    breath = 0.05 * np.sin(2 * math.pi * t)
    joints = np.tile([0.6, -1.2] * 4, (len(t), 1))
    joints[:, 1::2] += breath[:, None]
    root_pos = np.stack([np.zeros_like(t), np.zeros_like(t), 0.2 + 0.01 * breath], axis=1)
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    names = ["FL_hip", "FL_knee", "FR_hip", "FR_knee", "RL_hip", "RL_knee", "RR_hip", "RR_knee"]
    header = {
        "source": "synthetic stance (tests/test_amp.py)",
        "licence": "this repository's",
        "attribution": "",
        "made_by": "tests/test_amp.py",
    }
    from_joint_trajectory(TINY_QUAD, fps, root_pos, root_quat, joints, names, header).save(path)
    return path


def _tiny_quad_amp(*overrides: str, clip: Path) -> list[str]:
    return [
        "task=amp_g1_walk",
        "robot=tiny_quad",
        f"task.amp_clips=[{clip}]",
        f"task.key_bodies=[{','.join(TINY_QUAD_FEET)}]",
        "task.reset_from_clips=0.0",
        *overrides,
    ]


@pytest.mark.parametrize(
    ("starts", "message"),
    [
        ("0.0", "is not of this robot: it lacks 8 of its 8 joints"),  # the expert rows
        ("0.5", "lacks the policy joints"),  # the clip starts
    ],
)
def test_a_clip_of_another_robot_is_refused_in_one_line(starts: str, message: str):
    with pytest.raises(UserError, match=message) as err:
        env = make_env(
            small_config(*_tiny_quad_amp(f"task.reset_from_clips={starts}", clip=Path(WALK).resolve()))
        )
        env.expert_transitions()
    assert "\n" not in str(err.value)


def test_a_share_of_episodes_starts_on_the_clip():
    env = make_env(small_config("task=amp_g1_walk", "num_envs=64", "task.reset_from_clips=0.5"))
    env.reset_all()
    on_clip = (env.joint_pos - env.default_joint_pos).abs().max(dim=1).values > 0.15  # reset noise is 0.1
    assert 16 < int(on_clip.sum()) < 48, int(on_clip.sum())


# ----- learning -----
def _style_run(tmp_path: Path, clip: Path, style_weight: float) -> dict[str, np.ndarray]:
    run = tmp_path / f"style_{style_weight:g}"
    overrides = _tiny_quad_amp(
        "num_envs=64",
        "max_iterations=30",
        "seed=1",
        f"run_dir={run}",
        "task.rewards={}",  # the style reward alone
        f"algo.style_weight={style_weight}",
        "algo.discriminator.hidden_dims=[64,64]",
        "algo.discriminator.batch_size=512",
        "algo.discriminator.steps_per_update=5",
        "algo.discriminator.learning_rate=1e-3",
        clip=clip,
    )
    train(small_config(*overrides))
    curves = read_run_scalars(run_segments(run))
    return {
        k: np.array([v for _, v in curves[f"AMP/{k}"]])
        for k in ("expert_score", "policy_score", "style_reward")
    }


@pytest.mark.slow
def test_tiny_quad_amp_smoke_discriminator_separates_and_the_policy_chases_the_style(tmp_path: Path):
    """Two 30-iteration runs at one seed, paid only by the style reward of a standing clip: one
    with style weight 5, one with 0 (its policy is paid nothing; the discriminator trains the same).
    Measured: the gap between expert and policy scores goes 0.08 -> ~1.5 in both; the style reward
    falls from 0.76 as the discriminator learns, then the paid policy wins back to ~0.33 over the
    last five iterations against ~0.23 for the unpaid one."""
    clip = _stand_clip(tmp_path / "stand.npz")
    paid = _style_run(tmp_path, clip, style_weight=5.0)
    unpaid = _style_run(tmp_path, clip, style_weight=0.0)
    for curves in (paid, unpaid):
        gap = curves["expert_score"] - curves["policy_score"]
        assert len(gap) == 30
        assert gap[0] < 0.3 and gap[-5:].mean() > 1.0, gap  # the discriminator learns to tell them apart
        assert curves["style_reward"][0] > 0.6  # an untrained discriminator scores both alike
    # The policy paid for style looks more like the clip to the same discriminator than one that is not.
    assert paid["style_reward"][-5:].mean() > unpaid["style_reward"][-5:].mean() + 0.05, (paid, unpaid)


def test_checkpoints_carry_the_discriminator_and_init_from_leaves_it(tmp_path: Path):
    from legged_rl.train import rsl_rl_runner

    clip = _stand_clip(tmp_path / "stand.npz")
    cfg = small_config(*_tiny_quad_amp("algo.discriminator.hidden_dims=[16]", clip=clip))
    saved = rsl_rl_runner(cfg, make_env(cfg), str(tmp_path / "a"))
    with torch.no_grad():
        saved.alg.discriminator.head.weight.fill_(0.25)
    path = tmp_path / "model_0.pt"
    saved.save(str(path))
    resumed = rsl_rl_runner(cfg, make_env(cfg), str(tmp_path / "b"))
    resumed.load(str(path))
    torch.testing.assert_close(resumed.alg.discriminator.head.weight, saved.alg.discriminator.head.weight)
    fresh = rsl_rl_runner(cfg, make_env(cfg), str(tmp_path / "c"))
    fresh.init_weights(path)  # init_from: the actor and critic only
    assert not torch.equal(fresh.alg.discriminator.head.weight, saved.alg.discriminator.head.weight)


def test_amp_on_a_task_without_an_amp_group_is_one_line(tmp_path: Path):
    from legged_rl.train import rsl_rl_runner

    cfg = small_config("task=velocity_flat_tiny_quad", "algo=amp")
    with pytest.raises(UserError, match="algo=amp needs an AMP task"):
        rsl_rl_runner(cfg, make_env(cfg), str(tmp_path))
