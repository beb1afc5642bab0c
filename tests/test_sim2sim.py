"""The sim2sim evaluator: same state + same action as training, seeded reports, no torch, name mapping."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from legged_rl.config import REPO_ROOT
from legged_rl.eval.rollout import Pushes, rollout
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer
from legged_rl.eval.sim2sim import EvalSettings, Sim2Sim, evaluate
from legged_rl.logging.mcap_log import read_topic
from legged_rl.sim.model import build_model
from legged_rl.train import load_run_config, make_env

TINY_QUAD = REPO_ROOT / "assets/robots/tiny_quad/tiny_quad.xml"
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
TOPICS = ("/base_pose", "/joint_pos", "/command", "/action")
REPORT_KEYS = (
    "survival_time_s",
    "falls",
    "lin_vel_rmse_mps",
    "yaw_rate_rmse_radps",
    "mean_abs_torque_nm",
    "mean_mech_power_w",
)


def test_observation_and_step_align_with_training_env(tiny_run: Path) -> None:
    env = make_env(load_run_config(tiny_run), num_envs=1)
    env.add_noise = False
    gen = torch.Generator().manual_seed(7)

    def small_action() -> torch.Tensor:  # small, so the robot stays up and env.step never resets
        return 0.3 * (2.0 * torch.rand(1, env.num_actions, generator=gen) - 1.0)

    for _ in range(5):
        _, _, done, _ = env.step(small_action())
        assert not done.any()

    sim = Sim2Sim(tiny_run / "policy.onnx")
    assert sim.model.nq == env.model.nq and sim.model.nv == env.model.nv
    sim.data.qpos[:] = env.qpos[0].numpy()
    sim.data.qvel[:] = env.qvel[0].numpy()
    mujoco.mj_setState(sim.model, sim.data, env.backend.state[0], INTEGRATION)
    sim.command[:] = env.commands.command[0].numpy()
    sim.last_action[:] = env.last_action[0].numpy()

    obs_env = env.get_observations()["policy"][0].numpy()
    obs_sim = sim.observe()
    assert obs_sim.shape == obs_env.shape == (sim.contract.obs_dim,)
    np.testing.assert_allclose(obs_sim, obs_env, rtol=0, atol=1e-6)
    assert np.abs(obs_env[-env.num_actions :]).max() > 0, "last_action must be part of the comparison"

    for _ in range(5):
        action = small_action()
        _, _, done, _ = env.step(action)
        sim.step(action[0].double().numpy())
        assert not done.any()
        # `mujoco.batch` is bitwise mj_step and both apply the same PD law: the next state is exact.
        assert np.array_equal(sim.data.qpos, env.qpos[0].numpy())
        assert np.array_equal(sim.data.qvel, env.qvel[0].numpy())
        assert np.array_equal(sim.last_action, env.last_action[0].numpy())
        sim.command[:] = env.commands.command[0].numpy()
        obs_env = env.get_observations()["policy"][0].numpy()
        np.testing.assert_allclose(sim.observe(), obs_env, rtol=0, atol=1e-6)


def _topics(mcap: Path) -> dict[str, list[dict]]:
    return {topic: read_topic(mcap, topic) for topic in TOPICS}


def test_evaluator_is_deterministic_and_logs(tiny_run: Path, tmp_path: Path) -> None:
    policy = tiny_run / "policy.onnx"
    out = tmp_path / "eval"

    def settings(seed: int) -> EvalSettings:
        return EvalSettings(seed=seed, episodes=2, duration_s=3.0, video=False)

    first = evaluate(policy, out, settings=settings(3))
    first_topics = _topics(out / "rollout.mcap")
    second = evaluate(policy, out, settings=settings(3))
    assert first == second
    assert _topics(out / "rollout.mcap") == first_topics

    for key in REPORT_KEYS:
        assert key in first, key
        assert np.isfinite(first[key]), key
    assert len(first["per_episode"]) == 2
    assert 0.0 < first["survival_time_s"] <= 3.0 + 1e-9
    for topic, messages in first_topics.items():
        assert messages, f"no messages on {topic}"
    assert first_topics["/joint_pos"][0]["names"] == list(load_run_config(tiny_run).robot.joint_names)

    other_dir = tmp_path / "eval_other"
    other = evaluate(policy, other_dir, settings=settings(4))
    assert _topics(other_dir / "rollout.mcap")["/command"] != first_topics["/command"]
    assert other["per_episode"] != first["per_episode"]


@pytest.mark.slow
def test_evaluator_imports_no_torch() -> None:
    code = "import sys, legged_rl.eval.sim2sim; assert 'torch' not in sys.modules, 'torch was imported'"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr


def _reordered_mjcf(path: Path) -> Path:
    """TinyQuad with legs declared in another order, actuators reversed and other gains in the file."""
    root = ET.fromstring(TINY_QUAD.read_text())
    base = root.find("./worldbody/body[@name='base']")
    legs = {leg.get("name"): leg for leg in base.findall("body")}
    for leg in legs.values():
        base.remove(leg)
    for name in ("RR_thigh", "FL_thigh", "RL_thigh", "FR_thigh"):
        base.append(legs[name])
    actuators = root.find("actuator")
    items = list(actuators)
    for item in items:
        actuators.remove(item)
    for item in reversed(items):
        actuators.append(item)
    position_default = root.find("./default/position")
    position_default.set("kp", "55")
    position_default.set("kv", "3")
    root.remove(root.find("keyframe"))  # its qpos follows the original joint order
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


def _actuator_of(model: mujoco.MjModel, joint: str) -> int:
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    hits = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == jid]
    assert len(hits) == 1
    return hits[0]


def test_joints_are_mapped_by_name(tiny_run: Path, tmp_path: Path) -> None:
    policy = tiny_run / "policy.onnx"
    moved = _reordered_mjcf(tmp_path / "tiny_quad_reordered.xml")
    raw = build_model(moved)
    assert np.all(raw.actuator_gainprm[:, 0] == 55.0), "the file's own gains must differ from the contract"

    ref, alt = Sim2Sim(policy), Sim2Sim(policy, model_path=moved)
    c = alt.contract
    names = c.joint_names
    ref_adr = [ref.model.joint(n).qposadr[0] for n in names]
    alt_adr = [alt.model.joint(n).qposadr[0] for n in names]
    assert ref_adr != alt_adr, "the reordered model must put the joints at other qpos addresses"
    assert [_actuator_of(ref.model, n) for n in names] != [_actuator_of(alt.model, n) for n in names]

    # The contract's PD law is imposed on each joint's own actuator, whatever the file says.
    for k, name in enumerate(names):
        a = _actuator_of(alt.model, name)
        assert alt.model.actuator_gainprm[a, 0] == c.kp[k], name
        assert alt.model.actuator_biasprm[a, 1] == -c.kp[k], name
        assert alt.model.actuator_biasprm[a, 2] == -c.kd[k], name
        assert list(alt.model.actuator_forcerange[a]) == [-c.torque_limit[k], c.torque_limit[k]], name

    # Same physical pose, set joint by joint through MuJoCo's names: identical observations.
    rng = np.random.default_rng(0)
    pose = dict(zip(names, np.array(c.default_joint_pos) + rng.uniform(-0.3, 0.3, len(names)), strict=True))
    for sim in (ref, alt):
        sim.reset()
        for name, q in pose.items():
            sim.data.joint(name).qpos[0] = q
        mujoco.mj_forward(sim.model, sim.data)
        sim.command[:] = [0.4, 0.0, 0.2]
    assert np.array_equal(ref.observe(), alt.observe())
    n = len(names)
    joint_pos_rel = slice(9, 9 + n)  # after base_ang_vel, projected_gravity, velocity_command
    assert [t["name"] for t in c.observation[:4]] == [
        "base_ang_vel",
        "projected_gravity",
        "velocity_command",
        "joint_pos_rel",
    ]
    expected = np.array([pose[name] for name in names]) - np.array(c.default_joint_pos)
    np.testing.assert_allclose(alt.observe()[joint_pos_rel], expected, rtol=0, atol=1e-6)

    # Same actions: the same joints move the same way (only summation order differs).
    for _ in range(20):
        action = rng.uniform(-0.5, 0.5, n)
        ref.step(action)
        alt.step(action)
        for name in names:
            np.testing.assert_allclose(
                alt.data.joint(name).qpos, ref.data.joint(name).qpos, atol=1e-9, rtol=0
            )
            np.testing.assert_allclose(
                alt.data.joint(name).qvel, ref.data.joint(name).qvel, atol=1e-7, rtol=0
            )
        np.testing.assert_allclose(alt.observe(), ref.observe(), atol=1e-6, rtol=0)
    moved_by = max(abs(ref.data.joint(name).qpos[0] - pose[name]) for name in names)
    assert moved_by > 0.05, "the joints must actually move for the comparison to mean anything"


def test_missing_joint_is_reported(tiny_run: Path, tmp_path: Path) -> None:
    wrong = "FL_hip"
    text = TINY_QUAD.read_text().replace(f'name="{wrong}"', f'name="{wrong}_renamed"')
    text = text.replace(f'joint="{wrong}"', f'joint="{wrong}_renamed"')
    path = tmp_path / "renamed.xml"
    path.write_text(text)
    with pytest.raises(ValueError, match=wrong):
        Sim2Sim(tiny_run / "policy.onnx", model_path=path)


class _FakeRobot:
    """Records what the rollout asks of it; falls or walks past x = 1 when told to."""

    def __init__(self, events: list, fall_at: int | None = None) -> None:
        self.events, self.fall_at = events, fall_at
        self.contract = type("C", (), {"control_dt_s": 0.5})()
        self.command = np.zeros(3)
        self.steps = 0
        self.exploded = False

    def reset(self) -> None:
        self.steps = 0
        self.events.append("robot.reset")

    def state(self):
        return self.steps

    def step(self, action) -> None:
        self.steps += 1
        self.events.append(f"step {action}")

    def push(self, velocity_xy) -> None:
        self.events.append("push")

    def fallen(self) -> bool:
        return self.steps == self.fall_at

    def base_position(self) -> np.ndarray:
        return np.array([0.4 * self.steps, 0.0, 0.3])


class _FakePolicy:
    estimate = None

    def __init__(self, events: list) -> None:
        self.events = events

    def reset(self) -> None:
        self.events.append("policy.reset")

    def observe(self, state):
        self.events.append(f"observe {state}")
        return state

    def act(self, obs, step):
        self.events.append(f"act {step}")
        return obs


class _Schedule(CommandSchedule):
    def __init__(self, events: list, end_x: float | None = None) -> None:
        self.events, self.end_x = events, end_x

    def command(self, step, robot):
        self.events.append(f"command {step}")
        return np.full(3, step)

    def done(self, robot) -> bool:
        return self.end_x is not None and robot.base_position()[0] > self.end_x


class _Recorder(Scorer):
    def __init__(self, events: list) -> None:
        self.events = events

    def before_step(self, robot, policy, step) -> None:
        self.events.append(f"before {step}")

    def after_step(self, robot, step) -> None:
        self.events.append(f"after {step}")

    def score(self, episode) -> dict:
        return {"steps": episode.steps, "outcome": episode.outcome}


def test_rollout_runs_each_step_in_order_and_ends_episodes_three_ways() -> None:
    events: list[str] = []
    robot, policy = _FakeRobot(events), _FakePolicy(events)
    pushes = Pushes(interval_steps=2, speed_mps=1.0, rng=np.random.default_rng(0))
    [episode] = rollout(
        policy, robot, _Schedule(events), [_Recorder(events)], episodes=1, max_steps=3, pushes=pushes
    )
    assert events == [
        "robot.reset",
        "policy.reset",
        *["command 0", "observe 0", "act 0", "before 0", "step 0", "after 0"],
        *["command 1", "observe 1", "act 1", "before 1", "step 1", "after 1", "push"],
        *["command 2", "observe 2", "act 2", "before 2", "step 2", "after 2"],
    ]  # every hook of step t is given the one index t (and the robot's clock reads t before it)
    assert (episode.outcome, episode.steps, episode.pushes, episode.survival_time_s) == ("timeout", 3, 1, 1.5)
    assert episode.metrics == {"steps": 3, "outcome": "timeout"}

    fell = rollout(_FakePolicy([]), _FakeRobot([], fall_at=2), _Schedule([]), [], episodes=2, max_steps=5)
    assert [(e.index, e.outcome, e.steps) for e in fell] == [(0, "fell", 2), (1, "fell", 2)]
    finished = rollout(_FakePolicy([]), _FakeRobot([]), _Schedule([], end_x=1.0), [], episodes=1, max_steps=9)
    assert (finished[0].outcome, finished[0].steps) == ("finished", 3)


def test_facade_is_the_policy_and_the_robot(tiny_run: Path) -> None:
    sim = Sim2Sim(tiny_run / "policy.onnx")
    assert sim.contract is sim.policy.contract is sim.robot.contract
    sim.reset()
    sim.command[:] = [0.3, 0.0, 0.1]
    assert np.array_equal(sim.robot.command, [0.3, 0.0, 0.1])
    np.testing.assert_array_equal(sim.observe(), sim.policy.observe(sim.robot.state()))
