"""The env core as every family uses it: command terms, reset to a state, final observations,
terminations as public state, stateful and switched-off reward terms, per-family schemas."""

from __future__ import annotations

import pytest
import torch
from conftest import small_config

from legged_rl.compose import compose_config
from legged_rl.config import ObsGroup, ObsTerm, VelocityTaskConfig
from legged_rl.errors import UserError
from legged_rl.train import make_env


def test_reset_to_a_given_state_puts_exactly_that_state_in_the_sim(cfg) -> None:
    env = make_env(cfg)
    ids = torch.tensor([1, 3])
    qpos = env.qpos[ids].clone()
    qpos[:, 0] += torch.tensor([0.5, -0.25])  # move the bases
    qpos[:, env.qpos_idx] += 0.05
    qvel = torch.zeros(2, env.model.nv, dtype=torch.float64)
    qvel[:, env.root_dof] = 0.3
    env.episode_length_buf[ids] = 7
    env.reset_to_state(ids, qpos, qvel)
    torch.testing.assert_close(env.qpos[ids], qpos)
    torch.testing.assert_close(env.qvel[ids], qvel)
    assert env.episode_length_buf[ids].tolist() == [0, 0]


def test_step_returns_the_true_final_observation_of_ended_envs(cfg) -> None:
    env = make_env(cfg)
    env.add_noise = False
    env.max_episode_length = 3  # every env times out at step 3
    actions = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(2):
        env.step(actions)
    ended = []  # the state the episodes ended in, seen just before the env resets them
    reset = env._reset
    env._reset = lambda ids: (ended.append(env.qpos.clone()), reset(ids))[1]
    obs, _, dones, extras = env.step(actions)
    before_reset = ended[0]
    assert dones.all()
    final = extras["final_observation"]
    ids = extras["final_observation_ids"]
    assert torch.equal(ids, torch.arange(env.num_envs))
    # The returned observation is of the new episodes; the final one differs from it and matches
    # the state the episodes ended in (their bases had moved away from the reset pose).
    assert not torch.allclose(final["policy"], obs["policy"])
    assert not torch.allclose(before_reset, env.qpos)
    joint_pos_rel = final["critic"][:, 3 + 3 + 3 + 3 : 3 + 3 + 3 + 3 + env.num_actions]
    expected = (before_reset[:, env.qpos_idx] - env.default_joint_pos).float()
    torch.testing.assert_close(joint_pos_rel, expected * 1.0, atol=1e-6, rtol=0)


def test_terminations_are_public_and_reward_terms_read_them(cfg) -> None:
    env = make_env(cfg)
    env.qpos[:, 2] = 0.0  # every base on the floor: a fall
    _, _, dones, _ = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert dones.all()
    assert env.terminations.all() and env.fell.all()


class _CountingTerm:
    """A stateful reward term: counts steps since its env's reset; records the resets it saw."""

    def __init__(self, env) -> None:
        self.count = torch.zeros(env.num_envs, dtype=torch.float64)
        self.resets: list[list[int]] = []

    def __call__(self, env) -> torch.Tensor:
        self.count += 1
        return self.count.clone()

    def reset(self, ids: torch.Tensor) -> None:
        self.resets.append(ids.tolist())
        self.count[ids] = 0.0


@pytest.fixture
def test_terms():
    """Two reward terms of this test's own, registered while it runs: `counting` (stateful) and
    `never`, which records its calls."""
    from legged_rl.terms.registry import REWARDS

    calls: list[int] = []
    REWARDS(_CountingTerm, name="counting")
    REWARDS(lambda env: calls.append(1) or torch.zeros(env.num_envs), name="never")
    yield calls
    REWARDS.remove("counting")
    REWARDS.remove("never")


def test_stateful_reward_terms_reset_with_their_envs_and_weight_zero_terms_are_not_computed(
    test_terms,
) -> None:
    cfg = small_config()
    cfg.task.rewards = {"counting": 1.0, "never": 0.0}
    env = make_env(cfg)
    counting = env.reward_terms["counting"]  # one instance per env, built from its class
    actions = torch.zeros(env.num_envs, env.num_actions)
    env.step(actions)
    env.step(actions)
    assert counting.count.tolist() == [2.0] * env.num_envs
    env._reset(torch.tensor([0, 5]))
    assert counting.resets[-1] == [0, 5]
    assert counting.count[[0, 5]].tolist() == [0.0, 0.0] and counting.count[1] == 2.0
    assert test_terms == [], "a weight-0 term was computed"
    assert "never" not in env.episode_sums and "never" not in env.reward_terms


def test_terminations_are_config_lines_and_an_old_config_gets_its_familys(cfg) -> None:
    floor = small_config("~task.terminations.fall")  # no termination: a base on the floor goes on
    env = make_env(floor)
    env.qpos[:, 2] = 0.0
    _, _, dones, _ = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert not dones.any() and not env.terminations.any()
    cfg.task.terminations = None  # a run saved before terminations were config lines
    assert list(make_env(cfg).termination_terms) == ["fall"]


def test_reward_params_come_from_config_over_the_tasks_knob() -> None:
    line = "task.rewards.track_lin_vel_xy={weight:2.0,params:{sigma:0.5}}"
    env = make_env(small_config(line, "task.tracking_sigma=0.1"))
    assert env.reward_weights["track_lin_vel_xy"] == 2.0
    assert env.reward_terms["track_lin_vel_xy"].keywords == {"sigma": 0.5}
    assert env.reward_terms["track_ang_vel_z"].keywords == {"sigma": 0.1}  # the knob, where no params
    with pytest.raises(UserError, match=r"track_lin_vel_xy has no parameters \['width'\]"):
        make_env(small_config("task.rewards.track_lin_vel_xy={weight:1.0,params:{width:0.5}}"))


def test_each_family_has_its_own_schema_and_an_unknown_key_is_a_one_line_error() -> None:
    cfg = compose_config([])
    assert isinstance(cfg.task, VelocityTaskConfig) and cfg.task.family == "velocity"
    with pytest.raises(UserError, match="not in 'VelocityTaskConfig'"):
        compose_config(["task.no_such_knob=1"])


def test_a_term_of_another_command_kind_is_refused(cfg) -> None:
    cfg.task.observations["policy"].terms.append(ObsTerm(name="motion_command"))
    with pytest.raises(UserError, match="reads a motion command"):
        make_env(cfg)


def test_further_observation_groups_come_from_config(cfg) -> None:
    cfg.task.observations["reference"] = ObsGroup(
        terms=[ObsTerm(name="joint_pos_rel"), ObsTerm(name="base_ang_vel")]
    )
    env = make_env(cfg)
    obs = env.get_observations()
    assert obs["reference"].shape == (env.num_envs, env.num_actions + 3)


def test_only_positive_rewards_clips_the_step_sum_but_not_the_fall() -> None:
    """legged_gym's rule: each step's summed terms, `termination` aside, clipped at 0, then the fall's
    cost added; off by default (the same step then sums to a negative reward)."""
    heavy = ["task.rewards.action_rate=-50.0", "task.rewards.termination=-10.0", "seed=3"]
    rewards = {}
    for clip in (False, True):
        env = make_env(small_config(*heavy, f"task.only_positive_rewards={str(clip).lower()}"))
        env.add_noise = False
        g = torch.Generator().manual_seed(0)
        actions = 3.0 * torch.randn(env.num_envs, env.num_actions, generator=g)
        before = {k: v.clone() for k, v in env.episode_sums.items()}
        _, reward, dones, _ = env.step(actions)
        kept = ~dones.bool()
        terms = {k: (env.episode_sums[k] - before[k])[kept] for k in before}
        others = sum(v for k, v in terms.items() if k != "termination")
        expected = (others.clamp(min=0.0) if clip else others) + terms["termination"]
        torch.testing.assert_close(reward[kept].double(), expected, rtol=1e-5, atol=1e-6)
        rewards[clip] = reward[kept]
    assert (rewards[False] < 0).all() and (rewards[True] >= 0).all()
    # A fall still costs `termination` under the clip: every env's step scored again as a fall.
    before = {k: v.clone() for k, v in env.episode_sums.items()}
    everyone = torch.ones(env.num_envs, dtype=torch.bool)
    fell = env._reward(everyone, torch.zeros(env.num_envs, dtype=torch.bool))
    cost = env.episode_sums["termination"] - before["termination"]
    torch.testing.assert_close(cost, torch.full_like(cost, -10.0 * env.control_dt_s))
    assert (fell - cost >= 0).all() and (fell < 0).any()
