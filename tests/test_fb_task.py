"""The FB task family: reward-free envs with a `backward` group, prompt rewards written once for
torch and numpy (hand-computed values), feature splitting, the PPO-baseline reward
(`task.reward_prompt`), one-line errors, and a short PPO run whose prompt reward rises."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from legged_rl.compose import compose_config
from legged_rl.config import ObsTerm, PromptConfig
from legged_rl.envs import observations as obs_terms
from legged_rl.errors import UserError
from legged_rl.logging.mcap_log import read_scalars
from legged_rl.terms import prompts
from legged_rl.terms.prompts import REWARDS, resolve_prompt, split_features
from legged_rl.train import make_env, train

TASKS = ["fb_tiny_quad", "fb_quadruped"]


def fb_config(task: str = "fb_tiny_quad", *overrides: str):
    return compose_config([f"task={task}", "num_envs=8", "progress=false", *overrides])


def with_task(cfg, **changes):
    return dataclasses.replace(cfg, task=dataclasses.replace(cfg.task, **changes))


# ----- the envs -----
@pytest.mark.parametrize("task", TASKS)
def test_fb_tasks_build_and_step_with_policy_and_backward_groups(task: str) -> None:
    cfg = fb_config(task)
    env = make_env(cfg)
    joints = len(cfg.robot.joint_names)
    # policy: base_lin_vel, base_ang_vel, projected_gravity (3 each); joint_pos_rel, joint_vel, last_action.
    # backward: the same three, base_height (1); joint_pos_rel, joint_vel.
    widths = {"policy": 9 + 3 * joints, "backward": 10 + 2 * joints}
    assert env.backward_widths == [3, 3, 3, 1, joints, joints]
    assert env.commands.contract() == {"kind": "prompt", "params": {}}
    assert env.max_episode_length == round(cfg.task.episode_length_s / env.control_dt_s)
    assert len(cfg.task.prompts) >= 4
    obs = env.get_observations()
    assert {k: obs[k].shape[1] for k in widths} == widths
    assert "velocity_command" not in [t.name for t in cfg.task.group_terms("policy")]
    gen = torch.Generator().manual_seed(0)
    for _ in range(20):
        obs, reward, done, extras = env.step(0.3 * torch.randn(8, env.num_actions, generator=gen))
        assert {k: obs[k].shape for k in widths} == {k: (8, w) for k, w in widths.items()}
        assert all(torch.isfinite(obs[k]).all() for k in widths)
        assert torch.equal(reward, torch.zeros(8))  # reward-free: FB gets no task reward
        for name in cfg.task.prompts:
            r = env.prompt_reward(name)
            assert r.shape == (8,) and bool(((r >= 0) & (r <= 1)).all())
    # The state the prompt reward is computed from is the backward group's, by the task's functions.
    for name in cfg.task.prompts:
        r = env.prompt_reward_of(name, obs["backward"])
        fn = resolve_prompt(name, cfg.task.prompts)
        torch.testing.assert_close(
            r,
            fn(
                split_features(
                    obs["backward"].double(), cfg.task.group_terms("backward"), env.backward_widths
                )
            ),
        )


def test_final_observations_carry_the_backward_group() -> None:
    env = make_env(fb_config())
    gen = torch.Generator().manual_seed(0)
    for _ in range(200):
        _, _, done, extras = env.step(2.0 * torch.randn(8, env.num_actions, generator=gen))
        if done.any():
            final = extras["final_observation"]
            assert final["backward"].shape == (int(done.sum()), sum(env.backward_widths))
            return
    pytest.fail("no episode ended in 200 steps of wild actions")


def test_split_features_of_the_env_give_the_raw_state() -> None:
    env = make_env(fb_config())
    env.step(0.3 * torch.randn(8, env.num_actions, generator=torch.Generator().manual_seed(1)))
    f = env.backward_features()
    raw = {
        "base_lin_vel": obs_terms.base_lin_vel(env),
        "base_ang_vel": env.base_ang_vel,
        "projected_gravity": env.projected_gravity,
        "base_height": env.base_height_above_ground.unsqueeze(-1),
        "joint_pos_rel": env.joint_pos - env.default_joint_pos,
        "joint_vel": env.joint_vel,  # scaled by 0.05 in the group
    }
    assert set(f) == set(raw)
    for name, value in raw.items():
        torch.testing.assert_close(f[name], value, rtol=1e-6, atol=1e-6, msg=name)


def test_split_features_inverts_the_scaling_on_numpy_and_torch() -> None:
    terms = [ObsTerm(name="a", scale=2.0), ObsTerm(name="b", scale=0.05), ObsTerm(name="c")]
    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(5, 3)), rng.normal(size=(5, 2)), rng.normal(size=(5, 1))
    flat = np.concatenate([a * 2.0, b * 0.05, c], axis=-1)
    for obs in (flat, torch.from_numpy(flat)):
        f = split_features(obs, terms, [3, 2, 1])
        for name, want in zip("abc", (a, b, c), strict=True):
            np.testing.assert_allclose(np.asarray(f[name]), want, rtol=1e-12)
    with pytest.raises(ValueError, match="wide"):
        split_features(flat, terms, [3, 2, 2])


# ----- the prompt functions -----
def features(
    lin=(0.0, 0.0, 0.0), ang=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, -1.0), height=0.2, hands=(0.8, 0.8)
):
    return {
        "base_lin_vel": np.array([lin], dtype=np.float64),
        "base_ang_vel": np.array([ang], dtype=np.float64),
        "projected_gravity": np.array([gravity], dtype=np.float64),
        "base_height": np.array([[height]], dtype=np.float64),
        "hand_height": np.array([hands], dtype=np.float64),
    }


E = math.exp
TILT_45 = (0.0, math.sin(math.pi / 4), -math.cos(math.pi / 4))
CASES = [
    # (function, params, features, hand-computed reward)
    ("stand_still", {}, features(), 1.0),
    ("stand_still", {}, features(lin=(0.1, 0.0, 0.0), ang=(0.0, 0.0, 0.25)), E(-0.25) * E(-0.25)),
    ("stand_still", {}, features(gravity=TILT_45), 0.5),
    ("stand_still", {}, features(gravity=(0.0, 1.0, 0.0)), 0.0),
    ("stand_still", {}, features(gravity=(0.0, 0.0, 1.0)), 0.0),
    ("walk", {"vx": 0.5}, features(lin=(0.5, 0.0, 0.3)), 1.0),
    ("walk", {"vx": 0.5}, features(lin=(0.25, 0.0, 0.0)), E(-1.0)),
    ("walk", {"vx": 0.5}, features(lin=(0.5, 0.25, 0.0), ang=(0.0, 0.0, 0.5)), E(-1.0) * E(-1.0)),
    ("walk", {"vx": 0.5}, features(), E(-4.0)),
    ("walk", {"vx": -0.3, "lin_sigma": 0.1}, features(lin=(-0.2, 0.0, 0.0), gravity=TILT_45), 0.5 * E(-1.0)),
    ("turn", {"yaw_rate": 1.0}, features(ang=(0.0, 0.0, 1.0)), 1.0),
    ("turn", {"yaw_rate": 1.0}, features(ang=(0.0, 0.0, 0.5), lin=(0.0, 0.25, 0.0)), E(-1.0) * E(-1.0)),
    ("crouch", {"height": 0.15}, features(height=0.15), 1.0),
    ("crouch", {"height": 0.15}, features(height=0.18), E(-1.0)),
    ("crouch", {"height": 0.15}, features(height=0.12, lin=(0.25, 0.0, 0.0)), E(-1.0) * E(-1.0)),
    ("raise_hand", {"height": 1.2}, features(hands=(1.3, 0.8)), 1.0),
    ("raise_hand", {"height": 1.2}, features(hands=(1.1, 0.9)), E(-1.0)),
    ("raise_hand", {"height": 1.2, "hand": 1}, features(hands=(1.3, 1.0)), E(-4.0)),
]


@pytest.mark.parametrize(("name", "params", "f", "want"), CASES)
def test_prompt_rewards_match_hand_computed_values(name: str, params: dict, f: dict, want: float) -> None:
    fn = resolve_prompt("p", {"p": PromptConfig(reward=name, params=params)})
    np.testing.assert_allclose(fn(f), [want], rtol=1e-12, atol=1e-12)
    torch_f = {k: torch.from_numpy(v) for k, v in f.items()}
    np.testing.assert_allclose(fn(torch_f).numpy(), [want], rtol=1e-12, atol=1e-12)


def test_every_prompt_reward_runs_the_same_on_numpy_and_torch() -> None:
    rng = np.random.default_rng(3)
    n = 256
    gravity = np.array([0.0, 0.0, -1.0]) + rng.normal(scale=0.4, size=(n, 3))  # mostly upright
    f = {
        "base_lin_vel": rng.normal(scale=0.4, size=(n, 3)),
        "base_ang_vel": rng.normal(scale=0.6, size=(n, 3)),
        "projected_gravity": gravity / np.linalg.norm(gravity, axis=-1, keepdims=True),
        "base_height": rng.uniform(0.05, 0.35, size=(n, 1)),
        "hand_height": rng.uniform(0.3, 1.5, size=(n, 2)),
    }
    required = {"walk": {"vx": 0.5}, "turn": {"yaw_rate": -1.0}, "crouch": {"height": 0.2}}
    required["raise_hand"] = {"height": 1.0}
    assert set(REWARDS) >= {"stand_still", "walk", "turn", "crouch", "raise_hand"}
    for name in REWARDS:
        fn = resolve_prompt(name, {name: PromptConfig(reward=name, params=required.get(name, {}))})
        r_np = fn(f)
        r_torch = fn({k: torch.from_numpy(v) for k, v in f.items()})
        assert isinstance(r_np, np.ndarray) and isinstance(r_torch, torch.Tensor)
        assert r_np.shape == (n,) and ((r_np >= 0) & (r_np <= 1)).all()
        np.testing.assert_allclose(r_torch.numpy(), r_np, atol=1e-6, rtol=0)
        assert r_np.max() > 1e-3, name  # not trivially zero on these states


def test_uprightness_factor() -> None:
    g = np.array([[0.0, 0.0, -1.0], list(TILT_45), [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(prompts.upright(g), [1.0, 0.5, 0.0], atol=1e-12)


# ----- the PPO baseline's reward -----
def test_reward_prompt_makes_the_env_reward_that_prompts_reward() -> None:
    env = make_env(fb_config("fb_tiny_quad", "task.reward_prompt=walk"))
    gen = torch.Generator().manual_seed(2)
    total, ended = 0.0, 0
    for step in range(300):
        if step >= 60 and ended > 0:
            break
        _, reward, done, _ = env.step(3.0 * torch.randn(8, env.num_actions, generator=gen))
        want = env.prompt_reward("walk") * env.control_dt_s
        torch.testing.assert_close(reward.double(), want, rtol=1e-6, atol=1e-7)
        total += float(reward.sum())
        ended += int(done.sum())
    assert total > 0.0 and ended > 0  # a real signal, and compared across resets too


# ----- bad input: one-line UserErrors naming what is known -----
def _one_line_error(build, match: str) -> str:
    with pytest.raises(UserError, match=match) as err:
        build()
    assert "\n" not in str(err.value)
    return str(err.value)


def test_an_unknown_prompt_name_is_a_one_line_error_naming_the_known_ones() -> None:
    msg = _one_line_error(
        lambda: make_env(fb_config("fb_tiny_quad", "task.reward_prompt=hop")), "unknown prompt 'hop'"
    )
    assert "walk" in msg and "stand_still" in msg
    env = make_env(fb_config())
    msg = _one_line_error(lambda: env.prompt_reward("hop"), "unknown prompt 'hop'")
    assert "crouch" in msg
    _one_line_error(lambda: env.prompt_reward_of("hop", np.zeros((2, 26))), "unknown prompt 'hop'")


def test_an_unknown_reward_function_is_a_one_line_error_naming_the_known_ones() -> None:
    msg = _one_line_error(
        lambda: make_env(fb_config("fb_tiny_quad", "task.prompts.crouch.reward=hop")),
        "unknown prompt reward function 'hop'",
    )
    assert all(name in msg for name in ("stand_still", "walk", "turn", "crouch", "raise_hand"))


def test_bad_prompt_parameters_and_bad_combinations_are_one_line_errors() -> None:
    cfg = fb_config()
    bad = {
        "needs the parameters \\['vx'\\]": {"w": PromptConfig(reward="walk")},
        "has no parameters \\['speed'\\]": {
            "w": PromptConfig(reward="walk", params={"vx": 1.0, "speed": 1.0})
        },
        "reads \\['hand_height'\\]": {"h": PromptConfig(reward="raise_hand", params={"height": 1.0})},
    }
    for match, prompts_cfg in bad.items():
        _one_line_error(lambda p=prompts_cfg: make_env(with_task(cfg, prompts=p)), match)
    both = with_task(cfg, reward_prompt="walk", rewards={"action_rate": -0.01})
    _one_line_error(lambda: make_env(both), "reward alone")
    velocity = [*cfg.task.group_terms("policy"), ObsTerm(name="velocity_command")]
    _one_line_error(lambda: make_env(with_task(cfg, policy_obs=velocity)), "reads a velocity command")


# ----- a humanoid's hands -----
def test_hand_height_and_raise_hand_on_the_g1() -> None:
    cfg = fb_config("fb_tiny_quad", "robot=g1_feet", "num_envs=4", "task.hand_sites=[left_palm,right_palm]")
    backward = [*cfg.task.group_terms("backward"), ObsTerm(name="hand_height")]
    raise_left = {"raise_left": PromptConfig(reward="raise_hand", params={"height": 1.0, "hand": 0})}
    env = make_env(with_task(cfg, backward_obs=backward, prompts=raise_left))
    assert env.backward_widths[-1] == 2
    f = env.backward_features()
    # The palms' heights are MuJoCo's own site positions of the same state (flat ground at z = 0).
    data = mujoco.MjData(env.model)
    for i in range(env.num_envs):
        data.qpos[:] = env.qpos[i].numpy()
        mujoco.mj_forward(env.model, data)
        want = [data.site(s).xpos[2] for s in ("left_palm", "right_palm")]
        np.testing.assert_allclose(f["hand_height"][i].numpy(), want, atol=1e-5)
    left = f["hand_height"][:, 0]
    want = prompts.upright(f["projected_gravity"]) * torch.exp(-(((1.0 - left).clamp(min=0) / 0.1) ** 2))
    want = want * torch.exp(-(f["base_lin_vel"][:, :2] ** 2).sum(-1) / 0.25**2)
    torch.testing.assert_close(env.prompt_reward("raise_left"), want)


# ----- learning -----
@pytest.mark.slow
def test_ppo_on_a_walk_prompt_raises_that_prompts_reward(tmp_path: Path) -> None:
    """A PPO baseline of one prompt: 20-40 s on one thread, fixed seed."""
    run = tmp_path / "walk"
    train(
        fb_config(
            "fb_tiny_quad",
            "algo=ppo",  # the FB tasks train FB by default
            "task.reward_prompt=walk",
            "num_envs=128",
            "max_iterations=40",
            "seed=1",
            f"run_dir={run}",
        )
    )
    walk = [v for _, v in read_scalars(run / "train.mcap")["Episode_Prompt/walk"]]
    first, last = np.mean(walk[:3]), np.mean(walk[-3:])
    # Measured at this seed: ~0.001 -> ~0.17 (the episode's mean per-step prompt reward, max 1).
    assert last > first + 0.08 and last > 10 * first, f"walk prompt reward went {first:.4f} -> {last:.4f}"
