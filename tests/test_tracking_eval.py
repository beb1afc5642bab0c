"""A tracker from training to the evaluator: the reference travels in the contract, the evaluator
observes exactly what the env did, and `eval` reports success and MPJPE. Uses the test's own clip."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from test_tracking_task import synthetic_clip

from legged_rl.cli import main
from legged_rl.compose import compose_config
from legged_rl.config import ObsTerm, RandomizationConfig
from legged_rl.contract.rules import ContractError
from legged_rl.eval.kinds import command_kind
from legged_rl.eval.motion import MotionSchedule
from legged_rl.eval.sim2sim import EvalSettings, Sim2Sim, evaluate
from legged_rl.export.onnx_export import export_run
from legged_rl.motion.data import resolve_motion_path
from legged_rl.motion.errors import MotionError
from legged_rl.terms.observations import TERMS
from legged_rl.train import load_run_config, make_env, train

INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
# Every shared term a tracker can read, so the lockstep below covers each of them.
TRACKER_TERMS = [
    "motion_command",
    "motion_anchor_pos_b",
    "motion_anchor_ori_b",
    "base_ang_vel",
    "projected_gravity",
    "joint_pos_rel",
    "joint_vel",
    "last_action",
    "gait_phase",
]
VELOCITY_LOCKSTEP_TERMS = {"velocity_command"}
"""What tests/test_sim2sim.py's lockstep adds for velocity tasks (the rest are shared with this one)."""


@pytest.fixture(scope="module")
def tracker(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("tracker")
    clip = synthetic_clip(root / "sway.npz")
    run = root / "run"
    cfg = compose_config(
        [
            "task=tracking_g1",
            f"task.motion.clip={clip}",
            "num_envs=8",
            "max_iterations=2",
            "algo.num_steps_per_env=8",
            f"run_dir={run}",
            "progress=false",
        ]
    )
    cfg.task.observations["policy"].terms = [ObsTerm(name=n, scale=1.0) for n in TRACKER_TERMS]
    train(cfg)
    export_run(run)
    return run


def test_every_shared_term_is_covered_by_a_lockstep_test() -> None:
    from test_height_map import MAP_LOCKSTEP_TERMS
    from test_motion_window import WINDOW_LOCKSTEP_TERMS

    covered = set(TRACKER_TERMS) | VELOCITY_LOCKSTEP_TERMS | WINDOW_LOCKSTEP_TERMS | MAP_LOCKSTEP_TERMS
    assert set(TERMS) <= covered


@pytest.mark.slow
def test_tracker_observation_and_step_align_with_the_training_env(tracker: Path) -> None:
    cfg = load_run_config(tracker)
    cfg.task.motion.start = "uniform"
    cfg.task.randomization = RandomizationConfig()  # the evaluator's model is the unrandomised one
    env = make_env(cfg, num_envs=1)
    env.add_noise = False
    gen = torch.Generator().manual_seed(3)

    def small_action() -> torch.Tensor:
        return 0.1 * (2.0 * torch.rand(1, env.num_actions, generator=gen) - 1.0)

    for _ in range(3):
        _, _, done, _ = env.step(small_action())
        assert not done.any()
    sim = Sim2Sim(tracker / "policy.onnx")
    contract = sim.contract
    assert contract.command_kind == "motion"
    schedule = command_kind("motion").schedule(
        contract.command_params, contract.control_dt_s, np.random.default_rng(0)
    )
    assert isinstance(schedule, MotionSchedule)
    mujoco.mj_setState(sim.model, sim.data, env.backend.state[0], INTEGRATION)
    sim.robot.last_action[:] = env.last_action[0].numpy()
    sim.robot.step_count = int(env.episode_length_buf[0])

    # Body poses are MuJoCo's of the last physics substep in both (the env's frame sensors, the
    # evaluator's xpos/xquat): compare after each common step, from the synced state on.
    for _ in range(4):
        action = small_action()
        _, _, done, _ = env.step(action)
        assert not done.any()
        sim.robot.step(action[0].double().numpy())
        assert np.array_equal(sim.data.qpos, env.qpos[0].numpy())
        assert np.array_equal(sim.data.qvel, env.qvel[0].numpy())
        schedule.frame = int(env.commands.frame[0])
        sim.robot.motion = schedule.frame_state(sim.robot)
        obs_env = env.get_observations()["policy"][0].numpy()
        obs_sim = sim.policy.observe(sim.robot.state())
        np.testing.assert_allclose(obs_sim, obs_env, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_eval_of_a_tracker_reports_success_and_mpjpe_and_is_seeded(tracker: Path, tmp_path: Path) -> None:
    settings = EvalSettings(seed=4, episodes=2, video=False)
    first = evaluate(tracker / "policy.onnx", tmp_path / "a", settings=settings)
    second = evaluate(tracker / "policy.onnx", tmp_path / "b", settings=settings)
    strip = ("rollout_mcap", "video", "policy")
    assert {k: v for k, v in first.items() if k not in strip} == {
        k: v for k, v in second.items() if k not in strip
    }
    for key in (
        "success",
        "successes",
        "mpjpe_anchor_mm",
        "mpjpe_global_mm",
        "joint_error_rad",
        "root_drift_m",
    ):
        assert key in first, key
    assert isinstance(first["success"], bool)
    assert first["mpjpe_anchor_mm"] > 0 and np.isfinite(first["mpjpe_global_mm"])
    saved = json.loads((tmp_path / "a" / "report.json").read_text())
    assert saved["mpjpe_anchor_mm"] == first["mpjpe_anchor_mm"]


@pytest.mark.slow
def test_the_exported_tracker_carries_its_whole_reference(tracker: Path) -> None:
    sim = Sim2Sim(tracker / "policy.onnx")
    params = sim.contract.command_params
    env = make_env(load_run_config(tracker), num_envs=1)
    np.testing.assert_allclose(np.array(params["reference"]["joint_pos"]), env.commands.joint_pos.numpy())
    assert params["body_names"][0] == params["anchor_body"] == "torso_link"
    assert params["clip"]["licence"] == "Apache-2.0"


def test_a_motion_block_with_a_broken_reference_is_refused() -> None:
    validate = command_kind("motion").validate
    with pytest.raises(ContractError, match="lack"):
        validate({"fps": 50.0})
    good = {
        "fps": 50.0,
        "anchor_body": "a",
        "body_names": ["a"],
        "end_effector_bodies": [],
        "anchor_height_limit_m": 0.25,
        "anchor_gravity_limit": 0.8,
        "end_effector_height_limit_m": 0.25,
        "clip": {},
        "reference": {
            k: [[0.0] * 3] * 3
            for k in ("root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel")
        }
        | {"body_pos": [[[0.0] * 3]] * 3, "body_quat": [[[1.0, 0, 0, 0]]] * 3},
    }
    good["reference"]["root_quat"] = [[1.0, 0.0, 0.0, 0.0]] * 3  # each frame's a quaternion (w x y z)
    validate(good)
    good["reference"]["joint_pos"] = good["reference"]["joint_pos"][:2]
    with pytest.raises(ContractError, match="differ in length"):
        validate(good)


@pytest.mark.slow
def test_eval_cli_on_a_tracker_writes_a_json_report(tracker: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli"
    assert (
        main(["eval", str(tracker / "policy.onnx"), "--episodes", "1", "--no-video", "--out", str(out)]) == 0
    )
    report = json.loads((out / "report.json").read_text())
    assert "success" in report and "mpjpe_anchor_mm" in report


@pytest.mark.slow
def test_eval_motion_override_tracks_another_clip(tracker: Path, tmp_path: Path) -> None:
    other = synthetic_clip(tmp_path / "short.npz", seconds=2.0)
    report = evaluate(
        tracker / "policy.onnx",
        tmp_path / "o",
        settings=EvalSettings(episodes=1, video=False, motion=str(other)),
    )
    assert report["motion"] == "../short.npz"  # relative to the report's folder (outside the repo)
    assert report["frames_tracked"] <= 100  # 2 s at 50 Hz, not the embedded 4 s clip
    bad = ["eval", str(tracker / "policy.onnx"), "--motion", str(tmp_path / "missing.npz"), "--no-video"]
    assert main(bad) == 2


POLICIES = Path(__file__).resolve().parents[1] / "assets" / "policies"
SHIPPED_TRACKERS = sorted(POLICIES.glob("tracking_*/policy.onnx"))


def test_a_tracker_is_shipped() -> None:
    assert SHIPPED_TRACKERS, f"no tracking_*/policy.onnx under {POLICIES}"


@pytest.mark.parametrize("policy", SHIPPED_TRACKERS, ids=[p.parent.name for p in SHIPPED_TRACKERS])
def test_a_shipped_tracker_still_tracks_its_whole_clip_on_menagerie(policy: Path, tmp_path: Path) -> None:
    """A single-clip tracker on the clip it carries; the universal one on the clip its report names
    (a held-out clip it tracks whole, in the motion data folder)."""
    shipped = json.loads((policy.parent / "eval_report.json").read_text())
    motion = None
    if shipped.get("motion"):
        try:
            motion = resolve_motion_path(shipped["motion"])
        except MotionError:
            pytest.skip(f"{shipped['motion']} is in the motion data folder, which this checkout lacks")
    settings = EvalSettings(seed=0, episodes=1, video=False, motion=None if motion is None else str(motion))
    report = evaluate(policy, tmp_path, settings=settings)
    assert "menagerie" in report["model"]
    assert report["success"] and report["frames_tracked"] == shipped["frames_tracked"]
    assert report["mpjpe_anchor_mm"] < 50.0
    # Episode 0 of the shipped report, same seed: equal up to another CPU's float rounding.
    first = shipped["per_episode"][0]
    assert report["mpjpe_anchor_mm"] == pytest.approx(first["mpjpe_anchor_mm"], rel=1e-2)
