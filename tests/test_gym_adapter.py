"""Gymnasium adapters: check_env, spaces, SAME_STEP autoreset with true final observations, seeding."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from conftest import small_config
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers.vector import DictInfoToList, RecordEpisodeStatistics

from legged_rl.envs.gym_adapter import LeggedGymEnv, LeggedVectorEnv, make_gym_env, make_vector_env
from legged_rl.train import make_env

TASK = "velocity_flat_tiny_quad"


def _vec(*overrides: str, num_envs: int = 4, **kwargs) -> LeggedVectorEnv:
    return LeggedVectorEnv(make_env(small_config(*overrides), num_envs=num_envs), **kwargs)


def _single(*overrides: str) -> LeggedGymEnv:
    return LeggedGymEnv(make_env(small_config(*overrides), num_envs=1))


def _last_action(obs: np.ndarray, num_actions: int) -> np.ndarray:
    """The policy group ends with `last_action`: zero in a new episode, the applied action otherwise."""
    return obs[..., -num_actions:]


def _drop_base(env: LeggedVectorEnv | LeggedGymEnv, ids: slice) -> None:
    env.legged_env.qpos[ids, env.legged_env.root_qpos + 2] = 0.0  # a live view: the next step falls


def test_single_env_passes_check_env() -> None:
    env = make_gym_env(TASK, seed=3)
    assert (
        env.legged_env.cfg.task.group_terms("policy")[-1].name == "last_action"
    )  # _last_action relies on it
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any gymnasium (or other) warning fails the test
        # The render check is skipped: there are no render modes, and with no spec (not built through
        # gymnasium.make) check_env only warns that it cannot make alternative render modes.
        check_env(env, skip_render_check=True)


def test_single_env_returns_terminal_obs_then_resets() -> None:
    env = _single("task.episode_length_s=0.1")
    na, min_height = env.legged_env.num_actions, env.legged_env.robot_cfg.min_base_height_m
    env.reset(seed=0)
    _drop_base(env, slice(None))
    obs, reward, terminated, truncated, info = env.step(np.full(na, 3.0, dtype=np.float32))
    assert terminated is True and truncated is False and np.isfinite(reward)
    # The fallen episode's own last observation: it applied the (clipped) action and sits low.
    np.testing.assert_array_equal(_last_action(obs, na), 1.0)
    assert info["critic"][-1] < min_height  # critic group ends with base_height
    assert "Episode_Termination/fall" in info["log"]

    obs, _ = env.reset()
    np.testing.assert_array_equal(_last_action(obs, na), 0.0)
    zero = np.zeros(na, dtype=np.float32)
    for k in range(1, 6):
        _, _, terminated, truncated, _ = env.step(zero)
        assert terminated is False and truncated is (k == 5)


def test_vector_spaces_and_dtypes() -> None:
    env = _vec()
    core = env.legged_env
    assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert env.num_envs == 4
    assert env.single_observation_space.shape == (33,) and env.observation_space.shape == (4, 33)
    assert env.single_observation_space.dtype == np.float32
    np.testing.assert_array_equal(env.single_observation_space.high, 100.0)  # the configs' obs clip
    assert env.single_action_space.shape == (core.num_actions,) and env.action_space.shape == (4, 8)
    np.testing.assert_array_equal(env.single_action_space.low, -1.0)
    np.testing.assert_array_equal(env.single_action_space.high, 1.0)

    obs, infos = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == (4, 33) and obs in env.observation_space
    assert infos["critic"].shape == (4, 41) and infos["critic"].dtype == np.float32
    obs, rew, term, trunc, infos = env.step(env.action_space.sample())
    assert obs.dtype == np.float32 and rew.dtype == np.float32 and rew.shape == (4,)
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_ and term.shape == trunc.shape == (4,)


def test_obs_space_follows_term_clips() -> None:
    env = _vec("task.observations.policy.terms.0.clip=0.05")  # base_ang_vel, 3 values
    np.testing.assert_array_equal(env.single_observation_space.high[:3], np.float32(0.05))
    np.testing.assert_array_equal(env.single_observation_space.high[3:], 100.0)
    env.action_space.seed(0)
    for _ in range(10):
        obs, *_ = env.step(env.action_space.sample())
        assert obs in env.observation_space


def test_terminations_vs_truncations_with_final_obs() -> None:
    env = _vec("task.episode_length_s=0.1")  # 5 control steps
    na, min_height = env.legged_env.num_actions, env.legged_env.robot_cfg.min_base_height_m
    env.reset(seed=0)
    _drop_base(env, slice(0, 2))
    obs, _, term, trunc, infos = env.step(np.full((4, na), 0.5, dtype=np.float32))
    np.testing.assert_array_equal(term, [True, True, False, False])
    np.testing.assert_array_equal(trunc, False)
    np.testing.assert_array_equal(infos["_final_obs"], term)
    np.testing.assert_array_equal(infos["_final_info"], term)
    assert infos["final_obs"][2] is None
    for i in (0, 1):
        np.testing.assert_array_equal(_last_action(infos["final_obs"][i], na), 0.5)
        np.testing.assert_array_equal(_last_action(obs[i], na), 0.0)  # the next episode's first
        assert infos["final_info"]["critic"][i, -1] < min_height
    np.testing.assert_array_equal(_last_action(obs[2:], na), 0.5)
    assert infos["final_info"]["log"]["Episode_Termination/fall"][0] == 1.0

    zero = np.zeros((4, na), dtype=np.float32)
    for _ in range(4):
        _, _, term, trunc, infos = env.step(zero)
    np.testing.assert_array_equal(term, False)
    np.testing.assert_array_equal(trunc, [False, False, True, True])  # envs 0, 1 restarted a step later
    np.testing.assert_array_equal(infos["_final_obs"], trunc)


def test_final_obs_is_the_true_last_observation() -> None:
    """A 5-step env's final observation equals a 10-step twin's observation after the same 5 steps."""
    short, long = _vec("task.episode_length_s=0.1"), _vec("task.episode_length_s=0.2")
    for env in (short, long):
        env.legged_env.add_noise = False  # the adapter noises final observations from its own stream
        env.reset(seed=4)
    gen = np.random.default_rng(0)
    for _ in range(5):
        actions = gen.uniform(-1, 1, (4, 8)).astype(np.float32)
        obs, _, _, trunc, infos = short.step(actions)
        long_obs, _, _, long_trunc, long_infos = long.step(actions)
    assert trunc.all() and not long_trunc.any()
    np.testing.assert_array_equal(np.stack(infos["final_obs"]), long_obs)
    np.testing.assert_array_equal(infos["final_info"]["critic"], long_infos["critic"])
    assert not np.allclose(obs, long_obs)  # the returned obs are the new episodes'


def test_adapter_keeps_the_core_random_stream() -> None:
    """Capturing final observations draws no numbers from the core's generator."""
    overrides = ("task.episode_length_s=0.06", "seed=9")
    core, env = make_env(small_config(*overrides), num_envs=4), _vec(*overrides)
    gen = np.random.default_rng(1)
    for _ in range(10):  # three episodes, so several auto-resets
        actions = gen.uniform(-1, 1, (4, 8)).astype(np.float32)
        core_obs, core_rew, core_done, _ = core.step(torch.from_numpy(actions))
        obs, rew, term, trunc, _ = env.step(actions)
        np.testing.assert_array_equal(obs, core_obs["policy"].numpy())
        np.testing.assert_array_equal(rew, core_rew.numpy())
        np.testing.assert_array_equal(term | trunc, core_done.bool().numpy())


def _rollout(env: LeggedVectorEnv, seed: int, steps: int = 20) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    out = [obs.copy()]
    gen = np.random.default_rng(seed)
    for _ in range(steps):
        obs, rew, *_ = env.step(gen.uniform(-1, 1, (env.num_envs, 8)).astype(np.float32))
        out += [obs.copy(), rew.copy()]
    return out


def test_seeding_is_deterministic() -> None:
    a, b = _vec("task.episode_length_s=0.1", "seed=0"), _vec("task.episode_length_s=0.1", "seed=5")
    first = _rollout(a, seed=7)  # 20 steps of 5-step episodes: resets included
    for x, y in zip(first, _rollout(b, seed=7), strict=True):  # built with another seed, same reset seed
        np.testing.assert_array_equal(x, y)
    for x, y in zip(first, _rollout(a, seed=7), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(first[0], a.reset(seed=8)[0])


def test_random_rollout_stays_finite() -> None:
    env = _vec(num_envs=8)
    env.reset(seed=2)
    env.action_space.seed(2)
    for _ in range(100):
        obs, rew, _, _, infos = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert np.isfinite(rew).all() and np.isfinite(infos["critic"]).all()
    env.reset()  # mid-episode: the episode logs' running sums start over too
    assert all((sums == 0).all() for sums in env.legged_env.episode_sums.values())


def test_actions_are_clipped_and_checked() -> None:
    env = _vec(action_clip=0.5)
    np.testing.assert_array_equal(env.single_action_space.high, 0.5)
    env.reset(seed=0)
    obs, *_ = env.step(np.full((4, 8), -5.0, dtype=np.float32))
    np.testing.assert_array_equal(_last_action(obs, 8), -0.5)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((4 * 8,), dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full((4, 8), np.nan, dtype=np.float32))


def test_core_final_obs_hook_is_used_when_present() -> None:
    env = _vec("task.episode_length_s=0.04")
    core = env.legged_env
    core_step = core.step

    def step_with_hook(actions: torch.Tensor):
        obs, rew, done, extras = core_step(actions)
        extras["final_obs"] = torch.full((core.num_envs, 33), 7.0)
        return obs, rew, done, extras

    core.step = step_with_hook
    env.reset(seed=0)
    zero = np.zeros((4, 8), dtype=np.float32)
    env.step(zero)
    *_, trunc, infos = env.step(zero)
    assert trunc.all()
    np.testing.assert_array_equal(np.stack(infos["final_obs"]), 7.0)


def test_make_vector_env_and_ecosystem_wrappers() -> None:
    env = make_vector_env(TASK, 3, seed=2, **{"task.episode_length_s": 0.1})
    assert env.num_envs == 3 and env.legged_env.cfg.seed == 2 and env.legged_env.max_episode_length == 5
    wrapped = DictInfoToList(RecordEpisodeStatistics(env))  # both read SAME_STEP from the metadata
    wrapped.reset(seed=0)
    for _ in range(5):
        *_, trunc, infos = wrapped.step(np.zeros((3, 8), dtype=np.float32))
    assert trunc.all()
    for info in infos:
        assert info["episode"]["l"] == 5
        assert info["final_obs"].shape == (33,) and "Episode_Termination/fall" in info["final_info"]["log"]
