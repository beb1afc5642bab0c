"""Evaluator correctness (explosions, per-episode streams, applied torque), the robustness settings
of the success protocol, and report paths. On the tiny quad's untrained 2-iteration policy."""

from __future__ import annotations

import dataclasses
import json
import shutil
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import onnx
import pytest

from legged_rl.cli import main
from legged_rl.config import REPO_ROOT
from legged_rl.eval.perturbation import Perturbation, PerturbationError, standard_payload_kg
from legged_rl.eval.policy import Policy
from legged_rl.eval.robot import Robot, root_body
from legged_rl.eval.robustness import standard_settings
from legged_rl.eval.rollout import rollout
from legged_rl.eval.scorers import EffortScorer, Scorer, SurvivalScorer
from legged_rl.eval.sim2sim import EvalSettings, evaluate, load_policy
from legged_rl.eval.track import TrackSettings, evaluate_track
from legged_rl.eval.velocity import VelocitySchedule, VelocityScorer

TINY_SUCCESS = {
    "episodes": 1,
    "duration_s": 0.2,
    "command_ranges": {"lin_vel_x": [-0.2, 0.2], "lin_vel_y": [-0.1, 0.1], "ang_vel_yaw": [-0.3, 0.3]},
    "max_lin_vel_rmse_mps": 0.5,
    "max_yaw_rate_rmse_radps": 0.6,
}
"""A success block short enough for a test: one episode of 10 control steps."""


def contract_of(tiny_run: Path):
    return load_policy(tiny_run / "policy.onnx")[1]


def with_success_block(tiny_run: Path, out: Path, block: dict) -> Path:
    """A copy of the tiny run's policy whose contract carries `block` as its `success`."""
    model = onnx.load(str(tiny_run / "policy.onnx"))
    props = {p.key: p.value for p in model.metadata_props}
    props["legged_rl.success"] = json.dumps(block)
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, props)
    onnx.save(model, str(out))
    return out


# --- 1a: a diverging simulation is a fall, not a silent reset ------------------------------------


def test_exploding_simulation_is_counted_as_a_fall(tiny_run: Path) -> None:
    c = contract_of(tiny_run)
    n = c.num_actions
    # Stiff, unlimited servos on light links at a 5 ms step: explicit PD diverges within steps.
    unstable = dataclasses.replace(
        c, kp=[1e7] * n, kd=[0.0] * n, torque_limit=[1e12] * n, action_scale=[3.0] * n
    )
    robot = Robot(unstable)
    assert robot.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    policy = Policy(tiny_run / "policy.onnx")
    schedule = VelocitySchedule(c.command_params, c.control_dt_s, np.random.default_rng(0))
    scorers = [SurvivalScorer(), VelocityScorer(), EffortScorer()]
    [episode] = rollout(policy, robot, schedule, scorers, episodes=1, max_steps=200)
    assert episode.outcome == "fell" and episode.exploded and episode.steps < 200
    assert episode.metrics["fell"] and episode.metrics["exploded"]
    # The step that diverged was undone: what was read and scored stays finite.
    assert np.isfinite(robot.data.qpos).all() and np.isfinite(robot.data.qvel).all()
    assert all(np.isfinite(v) for k, v in episode.metrics.items() if isinstance(v, float)), episode.metrics


def test_nominal_robot_does_not_explode(tiny_run: Path) -> None:
    robot = Robot(contract_of(tiny_run))
    robot.reset()
    for _ in range(20):
        robot.step(np.zeros(robot.contract.num_actions))
    assert not robot.exploded and not robot.fallen()


# --- 1b: each episode has its own command stream ------------------------------------------------


class _Robot:
    """Falls at the first step of the episodes in `fall_in`; reports no explosion."""

    def __init__(self, fall_in: set[int]) -> None:
        self.contract = type("C", (), {"control_dt_s": 0.1})()
        self.command, self.exploded, self.fall_in, self.episode = np.zeros(3), False, fall_in, -1

    def reset(self) -> None:
        self.episode += 1

    def state(self) -> None:
        return None

    def step(self, action) -> None:
        pass

    def fallen(self) -> bool:
        return self.episode in self.fall_in


class _Policy:
    estimate = None

    def reset(self) -> None:
        pass

    def observe(self, state):
        return state

    def act(self, obs, step) -> np.ndarray:
        return np.zeros(1)


class _Commands(Scorer):
    def reset(self, robot) -> None:
        self.seen = []

    def after_step(self, robot, step) -> None:
        self.seen.append(robot.command.copy())

    def score(self, episode) -> dict:
        return {"commands": np.array(self.seen)}


def _commands(fall_in: set[int]) -> list[np.ndarray]:
    params = {
        "lin_vel_x": [-1.0, 1.0],
        "lin_vel_y": [-0.5, 0.5],
        "ang_vel_yaw": [-1.0, 1.0],
        "resample_s": 0.1,  # a new command every step: a fall consumes fewer draws
        "standing_fraction": 0.0,
    }
    schedule = VelocitySchedule(params, 0.1, np.random.default_rng(0))
    episodes = rollout(_Policy(), _Robot(fall_in), schedule, [_Commands()], episodes=3, max_steps=8, seed=5)
    return [e.metrics["commands"] for e in episodes]


def test_an_episode_commands_do_not_depend_on_how_earlier_episodes_went() -> None:
    steady, early_fall = _commands(set()), _commands({0})
    assert len(early_fall[0]) == 1 and len(steady[0]) == 8
    assert np.array_equal(early_fall[0], steady[0][:1])
    for k in (1, 2):
        assert np.array_equal(early_fall[k], steady[k]), k
    assert not np.array_equal(steady[1], steady[2]), "episodes must differ from each other"


# --- 1c: the reported torque is the one applied during the substeps -----------------------------


def test_reported_torque_is_the_pd_law_of_each_substep(tiny_run: Path) -> None:
    c = contract_of(tiny_run)
    robot = Robot(c)
    robot.reset()
    rng = np.random.default_rng(1)
    robot.data.qpos[robot.joints.qpos_adr] += rng.uniform(-0.2, 0.2, c.num_actions)
    robot.data.qvel[robot.joints.dof_adr] = rng.uniform(-2.0, 2.0, c.num_actions)
    mujoco.mj_forward(robot.model, robot.data)
    action = rng.uniform(-1.0, 1.0, c.num_actions)

    # By hand: each substep's torque from its starting state, on a copy stepped alongside.
    target = np.array(c.default_joint_pos) + np.array(c.action_scale) * action
    kp, kd, limit = np.array(c.kp), np.array(c.kd), np.array(c.torque_limit)
    copy = mujoco.MjData(robot.model)
    copy.qpos[:], copy.qvel[:], copy.ctrl[:] = robot.data.qpos, robot.data.qvel, robot.data.ctrl
    copy.ctrl[robot.joints.actuator_ids] = target
    expected, speeds = [], []
    for _ in range(c.decimation):
        q, qd = copy.qpos[robot.joints.qpos_adr], copy.qvel[robot.joints.dof_adr]
        expected.append(np.clip(kp * (target - q) - kd * qd, -limit, limit))
        speeds.append(qd.copy())
        mujoco.mj_step(robot.model, copy)
    expected, speeds = np.array(expected), np.array(speeds)

    robot.step(action)
    assert robot.joint_torque().shape == (c.decimation, c.num_actions)
    np.testing.assert_allclose(robot.joint_torque(), expected, rtol=0, atol=1e-9)
    assert not np.allclose(expected[0], expected[-1]), "substeps must differ for the test to mean anything"
    effort = EffortScorer()
    effort.reset(robot)
    effort.after_step(robot, 0)
    score = effort.score(None)
    assert score["mean_abs_torque_nm"] == pytest.approx(np.mean(np.abs(expected)), abs=1e-12)
    assert score["mean_mech_power_w"] == pytest.approx(np.mean(np.sum(np.abs(expected * speeds), axis=1)))


# --- 3: robustness settings really change the model ---------------------------------------------


def test_physics_dt_sets_the_step_and_the_substeps(tiny_run: Path) -> None:
    c = contract_of(tiny_run)
    robot = Robot(c, perturbation=Perturbation(physics_dt_s=0.001))
    assert robot.model.opt.timestep == 0.001
    assert robot.substeps == round(c.control_dt_s / 0.001) != c.decimation
    robot.reset()
    robot.step(np.zeros(c.num_actions))
    assert robot.data.time == pytest.approx(c.control_dt_s)
    assert robot.joint_torque().shape == (robot.substeps, c.num_actions)
    with pytest.raises(PerturbationError, match="does not divide"):
        Robot(c, perturbation=Perturbation(physics_dt_s=0.003))


def test_friction_payload_and_gains_edit_the_model(tiny_run: Path) -> None:
    c = contract_of(tiny_run)
    nominal = Robot(c).model
    slippery = Robot(c, perturbation=Perturbation(friction_scale=0.5)).model
    np.testing.assert_allclose(slippery.geom_friction[:, 0], 0.5 * nominal.geom_friction[:, 0])
    np.testing.assert_array_equal(slippery.geom_friction[:, 1:], nominal.geom_friction[:, 1:])

    loaded = Robot(c, perturbation=Perturbation(payload_kg=0.75)).model
    base = root_body(nominal)
    assert mujoco.mj_getTotalmass(loaded) == pytest.approx(mujoco.mj_getTotalmass(nominal) + 0.75)
    assert loaded.body_subtreemass[base] == pytest.approx(nominal.body_subtreemass[base] + 0.75)
    factor = loaded.body_mass[base] / nominal.body_mass[base]
    np.testing.assert_allclose(loaded.body_inertia[base], factor * nominal.body_inertia[base])

    weak = Robot(c, perturbation=Perturbation(kp_scale=0.8))
    ids = weak.joints.actuator_ids
    np.testing.assert_allclose(weak.model.actuator_gainprm[ids, 0], 0.8 * np.array(c.kp))
    np.testing.assert_allclose(weak.model.actuator_biasprm[ids, 1], -0.8 * np.array(c.kp))
    np.testing.assert_allclose(weak.model.actuator_biasprm[ids, 2], -0.8 * np.array(c.kd))


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_latency_delays_the_applied_target_by_exactly_n_steps(tiny_run: Path, latency: int) -> None:
    c = contract_of(tiny_run)
    robot = Robot(c, perturbation=Perturbation(latency_steps=latency))
    robot.reset()
    actions = [np.full(c.num_actions, 0.1 * (k + 1)) for k in range(6)]
    for k, action in enumerate(actions):
        robot.step(action)
        sent = actions[k - latency] if k >= latency else np.zeros(c.num_actions)
        np.testing.assert_array_equal(robot.applied_action, sent)
        target = np.array(c.default_joint_pos) + np.array(c.action_scale) * sent
        np.testing.assert_array_equal(robot.data.ctrl[robot.joints.actuator_ids], target)
        np.testing.assert_array_equal(robot.last_action, action)  # what the policy observes


def test_bad_perturbations_are_refused() -> None:
    for bad in ({"friction_scale": 0.0}, {"kp_scale": -1.0}, {"payload_kg": -1.0}, {"latency_steps": -1}):
        with pytest.raises(PerturbationError):
            Perturbation(**bad)


def test_eval_refuses_a_physics_dt_that_does_not_divide_the_control_step(
    tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        ["eval", str(tiny_run / "policy.onnx"), "--success", "--physics-dt", "0.003", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "does not divide" in err


def test_perturbation_is_recorded_in_the_report(tiny_run: Path, tmp_path: Path) -> None:
    p = Perturbation(friction_scale=1.5, latency_steps=2)
    report = evaluate(
        tiny_run / "policy.onnx",
        tmp_path,
        settings=EvalSettings(episodes=1, duration_s=0.1, video=False, perturbation=p),
    )
    assert report["perturbation"] == p.as_dict()
    assert p.changes() == {"friction_scale": 1.5, "latency_steps": 2}


def test_robustness_runs_the_standard_set_and_writes_one_row_each(
    tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    policy = with_success_block(tiny_run, tmp_path / "policy.onnx", TINY_SUCCESS)
    out = tmp_path / "robust"
    assert main(["eval", str(policy), "--robustness", "--out", str(out), "--no-video"]) == 0
    summary = json.loads((out / "robustness_report.json").read_text())
    payload = standard_payload_kg(Robot(load_policy(policy)[1]).model)
    expected = standard_settings(payload)
    assert [row["name"] for row in summary["settings"]] == list(expected)
    for row in summary["settings"]:
        assert row["settings"] == expected[row["name"]].as_dict()
        assert set(row) >= {"success", "falls", "lin_vel_rmse_mps", "yaw_rate_rmse_radps"}
        report = json.loads((out / row["report"]).read_text())
        assert report["perturbation"] == row["settings"] and report["episodes"] == 1
    assert {"physics_dt_s": 0.001} in [expected[n].changes() for n in expected]
    printed = capsys.readouterr().out
    assert all(name in printed for name in expected)
    with pytest.raises(SystemExit):  # argparse: --latency-steps takes a whole number
        main(["eval", str(policy), "--success", "--latency-steps", "x"])
    assert main(["eval", str(policy), "--robustness", "--kp-scale", "0.5", "--out", str(out)]) == 2


# --- 4: reports name files relative to the repository (or their own folder) ---------------------


def _strings(value) -> list[str]:
    if isinstance(value, dict):
        return [s for v in value.values() for s in _strings(v)]
    if isinstance(value, list):
        return [s for v in value for s in _strings(v)]
    return [value] if isinstance(value, str) else []


def test_reports_under_the_repository_hold_no_absolute_path(tiny_run: Path, tmp_path: Path) -> None:
    policy = with_success_block(tiny_run, tmp_path / "policy.onnx", TINY_SUCCESS)
    (REPO_ROOT / "runs").mkdir(exist_ok=True)
    out = Path(tempfile.mkdtemp(prefix="test-report-paths-", dir=REPO_ROOT / "runs"))
    try:
        shutil.copy(policy, out / "policy.onnx")
        evaluate(out / "policy.onnx", out / "eval", settings=EvalSettings(episodes=1, duration_s=0.1))
        main(["eval", str(out / "policy.onnx"), "--success", "--no-video", "--out", str(out / "success")])
        track = TrackSettings(types=["rough"], num_tiles=2, tile_size_m=2.0)
        evaluate_track(
            out / "policy.onnx", out / "track", REPO_ROOT / "assets/robots/tiny_quad/tiny_quad.xml", track
        )
        reports = [out / "eval/report.json", out / "success/report.json", out / "track/track_report.json"]
        for path in reports:
            report = json.loads(path.read_text())
            absolute = [s for s in _strings(report) if s.startswith("/") or str(REPO_ROOT) in s]
            assert not absolute, (path.name, absolute)
            rel = out.relative_to(REPO_ROOT).as_posix()
            assert report["policy"] == f"{rel}/policy.onnx"
            assert report["model"] == "assets/robots/tiny_quad/tiny_quad.xml"
        first = json.loads(reports[0].read_text())
        assert first["rollout_mcap"] == f"{out.relative_to(REPO_ROOT).as_posix()}/eval/rollout.mcap"
        # Outside the repository: relative to the report's folder.
        elsewhere = evaluate(
            policy, tmp_path / "e", settings=EvalSettings(episodes=1, duration_s=0.1, video=False)
        )
        assert elsewhere["policy"] == "../policy.onnx" and elsewhere["rollout_mcap"] == "rollout.mcap"
    finally:
        shutil.rmtree(out)
