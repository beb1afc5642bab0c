"""The env core: every task runs, timeouts vs falls, deployable policy obs, seeding, noise."""

from __future__ import annotations

import pytest
import torch
from conftest import small_config
from test_fb_cpr import WALK

from legged_rl import registry
from legged_rl.config import REPO_ROOT
from legged_rl.envs import observations as obs_terms
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.motion.data import MOTION_DIR_ENV, motion_data_dir
from legged_rl.train import make_env


def _term_size(name: str, env: LeggedEnv) -> int:
    """Expected width of an observation term, from the robot config (not from the term itself)."""
    n = len(env.robot_cfg.joint_names)
    sizes = {
        "base_ang_vel": 3,
        "base_lin_vel": 3,
        "projected_gravity": 3,
        "velocity_command": 3,
        "joint_pos_rel": n,
        "joint_vel": n,
        "last_action": n,
        "foot_contact": len(env.robot_cfg.foot_sites),
        "base_height": 1,
        "gait_phase": 2,
        "height_scan": len(env.height_scan_points),
        "height_map": len(env.height_map.points),
        "height_map_mask": len(env.height_map.points),
        "friction_scale": 1,
        "added_mass": 1,
        "com_offset": 3,
        "motor_strength": 2,
    }
    if hasattr(env, "tracked_bodies"):  # a tracker's reference and body terms
        b = len(env.tracked_bodies)
        sizes |= {"motion_command": 2 * n, "motion_anchor_pos_b": 3, "motion_anchor_ori_b": 6}
        sizes |= {"robot_body_pos_b": 3 * b, "robot_body_ori_b": 6 * b}
    if hasattr(env.commands, "offsets"):  # a universal tracker's reference window, K frames
        k = len(env.commands.offsets)
        sizes |= {"motion_window": k * (n + 12), "motion_window_anchor_pos_b": 3 * k}
    return sizes[name]


def _config_or_skip(task: str):
    """The task's small config. A task regularised by expert clips runs on a clip the repository
    ships, so the smoke test is the same with or without the motion data folder; one that tracks a
    clip found neither in the repository nor in that folder is skipped (a fresh clone without
    ../shared/data/motions)."""
    cfg = small_config(f"task={task}")
    if getattr(cfg.task, "expert_clips", None):
        cfg = small_config(f"task={task}", f"task.expert_clips=[{WALK}]", "task.heldout_clips=[]")
    clip = getattr(getattr(cfg.task, "motion", None), "clip", None)
    data = motion_data_dir()
    if getattr(getattr(cfg.task, "motion", None), "clips", None) and data is None:
        pytest.skip(f"{task} trains on a clip library from the motion data folder, which is absent")
    if clip is not None and not any((root / clip).exists() for root in (REPO_ROOT, data) if root is not None):
        pytest.skip(
            f"{task} tracks {clip}, in neither the repository nor the motion data folder"
            f" ({data or 'absent'}); set {MOTION_DIR_ENV} or put ../shared/data/motions beside the repo"
        )
    return cfg


def _random_actions(env: LeggedEnv, gen: torch.Generator, scale: float = 1.0) -> torch.Tensor:
    return scale * (2.0 * torch.rand(env.num_envs, env.num_actions, generator=gen) - 1.0)


def _clean(env: LeggedEnv, terms) -> torch.Tensor:
    """The noise-free observation, rebuilt from the term functions."""
    parts = [torch.clamp(obs_terms.ALL_TERMS[t.name](env) * t.scale, -t.clip, t.clip) for t in terms]
    return torch.cat(parts, dim=-1).float()


@pytest.mark.parametrize("task", registry.task_names())
def test_every_task_creates_resets_and_steps(task: str) -> None:
    cfg = _config_or_skip(task)
    env = make_env(cfg)
    assert env.num_envs == 16
    policy_dim = sum(_term_size(t.name, env) for t in cfg.task.group_terms("policy"))
    critic_dim = sum(_term_size(t.name, env) for t in cfg.task.group_terms("critic"))

    env.reset_all()
    obs = env.get_observations()
    assert obs["policy"].shape == (16, policy_dim)
    assert obs["critic"].shape == (16, critic_dim)

    gen = torch.Generator().manual_seed(0)
    for _ in range(50):
        obs, reward, done, extras = env.step(_random_actions(env, gen))
        assert obs["policy"].shape == (16, policy_dim)
        assert obs["critic"].shape == (16, critic_dim)
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()
        assert reward.shape == (16,) and torch.isfinite(reward).all()
        assert done.shape == (16,)
        assert "time_outs" in extras and extras["time_outs"].shape == (16,)


def test_timeout_is_not_a_termination() -> None:
    env = make_env(small_config("task.episode_length_s=0.1"))
    steps = env.max_episode_length
    assert steps == 5  # 0.1 s at 0.02 s per control step
    zero = torch.zeros(env.num_envs, env.num_actions)
    for k in range(1, steps + 1):
        _, _, done, extras = env.step(zero)
        if k < steps:
            assert not done.any(), f"standing robot done after {k} of {steps} steps"
            assert not extras["time_outs"].any()
    assert (done == 1).all()
    assert (extras["time_outs"] == 1).all()
    assert extras["log"]["Episode_Termination/fall"] == 0.0
    assert extras["log"]["Episode/length_s"] == pytest.approx(0.1)  # the full 5 steps
    assert (env.episode_length_buf == 0).all(), "timed-out envs must be reset"


def test_the_episode_log_names_the_termination_that_ended_it() -> None:
    # A second term that fires at once (every foot is below 10 m) ends every episode, and the log
    # gives it the ended share, not `fall`, which did not fire.
    env = make_env(small_config("+task.terminations.stepped_into_gap={params:{below_m:10.0}}"))
    _, _, done, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert (done == 1).all() and (extras["time_outs"] == 0).all()
    assert extras["log"]["Episode_Termination/stepped_into_gap"] == 1.0
    assert extras["log"]["Episode_Termination/fall"] == 0.0


def test_fall_is_a_termination_not_a_timeout() -> None:
    env = make_env(small_config())
    assert env.robot_cfg.min_base_height_m > 0.0
    # Far enough below the limit that the ground contact cannot lift it back within one step.
    env.qpos[:, 2] = 0.0
    _, _, done, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert (done == 1).all()
    assert (extras["time_outs"] == 0).all()
    assert extras["log"]["Episode_Termination/fall"] == 1.0
    assert extras["log"]["Env/exploded_resets_total"] == 0.0, "a fall, not a numerical blow-up"


@pytest.mark.parametrize("term", sorted(obs_terms.PRIVILEGED))
def test_privileged_term_in_policy_group_is_rejected(term: str) -> None:
    cfg = small_config(f"task.observations.policy.terms.0.name={term}")
    assert cfg.task.group_terms("policy")[0].name == term
    with pytest.raises(ValueError, match=term):
        make_env(cfg)


@pytest.mark.parametrize("task", registry.task_names())
def test_no_task_feeds_its_policy_a_privileged_term(task: str) -> None:
    cfg = small_config(f"task={task}")
    policy_terms = {t.name for t in cfg.task.group_terms("policy")}
    if cfg.task.privileged_policy and cfg.task.family == "fb":
        # An FB actor reads the base velocity (judged in sim2sim; a robot needs an estimator): nothing else.
        assert policy_terms - set(obs_terms.DEPLOYABLE) == {"base_lin_vel"}
        return
    if cfg.task.privileged_policy:  # only a teacher, and only one that a student task distills
        assert (
            task.endswith("_teacher") and task.removesuffix("_teacher") + "_student" in registry.task_names()
        )
        return
    assert policy_terms <= set(obs_terms.DEPLOYABLE), policy_terms - set(obs_terms.DEPLOYABLE)
    assert not policy_terms & set(obs_terms.PRIVILEGED)
    assert "base_lin_vel" not in policy_terms


def _rollout(seed: int, steps: int = 20) -> list[torch.Tensor]:
    env = make_env(small_config(f"seed={seed}"))
    gen = torch.Generator().manual_seed(123)
    for _ in range(steps):
        obs, reward, _, _ = env.step(_random_actions(env, gen))
    return [obs["policy"], obs["critic"], reward, env.qpos.clone()]


def test_same_seed_same_rollout_different_seed_different() -> None:
    a, b, c = _rollout(1), _rollout(1), _rollout(2)
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x, y)
    assert not torch.equal(a[0], c[0])
    assert not torch.equal(a[1], c[1])


def test_observation_noise_switch() -> None:
    env = make_env(small_config())
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        env.step(_random_actions(env, gen, scale=0.3))
    policy_terms = env.task_cfg.group_terms("policy")
    assert any(t.noise > 0 for t in policy_terms), "the default task should have policy noise"
    clean = _clean(env, policy_terms)

    assert env.add_noise
    noisy = env.get_observations()
    assert not torch.allclose(noisy["policy"], clean, atol=1e-6), "noise is on but the obs are clean"
    # The critic group never gets noise.
    assert torch.allclose(noisy["critic"], _clean(env, env.task_cfg.group_terms("critic")), atol=1e-6, rtol=0)
    # Noise stays within each term's +-noise (scaled), and terms without noise are untouched.
    start = 0
    for t in policy_terms:
        width = _term_size(t.name, env)
        diff = (noisy["policy"][:, start : start + width] - clean[:, start : start + width]).abs()
        assert diff.max() <= t.noise * abs(t.scale) + 1e-5, t.name
        if t.noise == 0:
            assert diff.max() <= 1e-6, t.name
        start += width

    env.add_noise = False
    assert torch.allclose(env.get_observations()["policy"], clean, atol=1e-6, rtol=0)
