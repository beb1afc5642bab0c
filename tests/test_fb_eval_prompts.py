"""The sim2sim evaluator's FB additions: motion (tracking) prompts and the `hand_height` backward term.

A motion prompt (one z per control step and the clip they encode) is exported into the contract,
refused in one line where malformed, fed to the policy row by row, and scored on tracking errors
that vanish against the robot's own trajectory and match hand-computed offsets. `hand_height` is
placed on the G1's wrist bodies from the contract alone, and equals the training env's, in the
training model and in Menagerie's G1 (which lacks the palm sites).

The FB run is test_fb_export's tiny random-weight FBAgent on task=fb_tiny_quad."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_fb_cpr import g1_config
from test_fb_export import Z_DIM, _write_run

from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import Contract
from legged_rl.errors import UserError
from legged_rl.eval import observations as eval_obs
from legged_rl.eval.policy import Policy
from legged_rl.eval.prompt import PromptSchedule, PromptScorer, prompt_params, prompt_z
from legged_rl.eval.robot import Robot, contract_model
from legged_rl.eval.rollout import rollout
from legged_rl.eval.scorers import Scorer
from legged_rl.eval.sim2sim import EvalSettings, evaluate
from legged_rl.export.fb_export import export_run, fb_contract
from legged_rl.logging.mcap_log import read_topic
from legged_rl.sim.model import ModelError
from legged_rl.train import load_run_config, make_env

STEPS = 6
"""The motion prompt's T: its z rows and reference frames."""


def _motion_record(num_joints: int, steps: int = STEPS, seed: int = 0) -> dict:
    """A motion prompt file: distinct z rows on the sphere and a standing reference (placeholder)."""
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(steps, Z_DIM))
    z *= np.sqrt(Z_DIM) / np.linalg.norm(z, axis=-1, keepdims=True)
    reference = {
        "fps": 50.0,
        "joint_pos": np.zeros((steps, num_joints)).tolist(),
        "root_pos": np.tile([0.0, 0.0, 0.3], (steps, 1)).tolist(),
        "root_quat": np.tile([1.0, 0.0, 0.0, 0.0], (steps, 1)).tolist(),
    }
    return {
        "name": "track",
        "kind": "motion",
        "z": z.tolist(),
        "source": {"test": "track"},
        "reference": reference,
    }


@pytest.fixture(scope="module")
def motion_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """(policy.onnx, the motion prompt's file record) of a tiny FB run with a motion prompt."""
    run = tmp_path_factory.mktemp("fb_motion") / "run"
    _write_run(run)
    num_joints = make_env(load_run_config(run), num_envs=1).num_actions
    record = _motion_record(num_joints)
    (run / "prompts" / "track.json").write_text(json.dumps(record))
    return export_run(run), record


def _params(policy: Path, name: str = "track") -> dict:
    return prompt_params(Policy(policy).contract, policy, name, 0.5)


# ----- export and validation -----
def test_export_carries_the_motion_prompt(motion_run) -> None:
    policy, record = motion_run
    contract = Policy(policy).contract
    prompt = contract.prompts["track"]
    assert prompt["kind"] == "motion" and prompt["source"] == {"test": "track"}
    assert prompt["z"] == record["z"] and prompt["reference"] == record["reference"]
    assert Contract.from_metadata(contract.to_metadata()) == contract
    assert "hand_sites" not in contract.backward, "absent for a task without hand sites"


BAD_MOTION_PROMPTS = {
    "ragged z rows": (lambda p: p["z"][2].pop(), "T >= 1 rows of d finite numbers"),
    "a flat z": (lambda p: p.update(z=p["z"][0]), "T >= 1 rows of d finite numbers"),
    "z rows of another width": (lambda p: p.update(z=[r[:-1] for r in p["z"]]), "differ in length"),
    "a NaN in z": (lambda p: p["z"][1].__setitem__(0, float("nan")), "finite numbers"),
    "no reference": (lambda p: p.pop("reference"), "must have exactly"),
    "a reward block": (lambda p: p.update(reward={"function": "walk", "params": {}}), "must have exactly"),
    "a reference key missing": (lambda p: p["reference"].pop("root_quat"), "exactly fps, joint_pos"),
    "a reference longer than z": (
        lambda p: p["reference"]["root_pos"].append([0.0, 0.0, 0.3]),
        f"root_pos must be {STEPS} rows",
    ),
    "joint_pos not in the contract's joints": (
        lambda p: p["reference"].update(joint_pos=[r[:-1] for r in p["reference"]["joint_pos"]]),
        rf"joint_pos must be {STEPS} rows \(one per z row\) of 8 finite",
    ),
    "another frame rate": (lambda p: p["reference"].update(fps=30.0), "at the policy's 50 Hz"),
    "a non-unit root_quat": (
        lambda p: p["reference"]["root_quat"].__setitem__(0, [2.0, 0.0, 0.0, 0.0]),
        "unit quaternions",
    ),
}


@pytest.mark.parametrize("case", BAD_MOTION_PROMPTS.values(), ids=BAD_MOTION_PROMPTS.keys())
def test_bad_motion_prompt_is_refused_in_one_line(motion_run, case) -> None:
    break_it, message = case
    fields = dataclasses.asdict(Policy(motion_run[0]).contract)
    break_it(fields["prompts"]["track"])
    with pytest.raises(ContractError, match=message) as err:
        Contract(**fields).validate()
    assert "\n" not in str(err.value)


def test_export_refuses_bad_motion_prompt_files(motion_run, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _write_run(run)
    record = _motion_record(len(Policy(motion_run[0]).contract.joint_names))
    bad = run / "prompts" / "track.json"
    cases = [
        ({**record, "z": [r[:-1] for r in record["z"]]}, f"each z row must be {Z_DIM} finite numbers"),
        ({k: v for k, v in record.items() if k != "reference"}, "reference must have exactly"),
        ({**record, "z": record["z"][:-1]}, f"joint_pos must be {STEPS - 1} rows"),
        (
            {**record, "reference": {**record["reference"], "joint_pos": [[0.0]] * STEPS}},
            "the FB export's contract is refused: .*joint_pos must be 6 rows",
        ),
    ]
    for saved, message in cases:
        bad.write_text(json.dumps(saved))
        with pytest.raises(UserError, match=message) as err:
            export_run(run)
        assert "\n" not in str(err.value)
    assert not list(run.glob("*.onnx"))


# ----- the z schedule -----
class RecordingSession:
    """An ONNX session that keeps every z it is fed."""

    def __init__(self, session) -> None:
        self.session, self.z = session, []

    def run(self, outputs, feed):
        self.z.append(feed["z"][0].copy())
        return self.session.run(outputs, feed)


def _policy_robot(policy_path: Path, name: str) -> tuple[Policy, Robot, dict]:
    policy = Policy(policy_path)
    params = prompt_params(policy.contract, policy_path, name, 0.5)
    policy.z = prompt_z(params)
    return policy, Robot(policy.contract), params


def test_policy_sees_row_t_at_step_t_and_a_fixed_prompt_its_z(motion_run) -> None:
    policy_path, record = motion_run
    z = np.asarray(record["z"], dtype=np.float32)
    for name, expected in (("track", [*z, z[-1], z[-1]]), ("walk", None)):
        policy, robot, params = _policy_robot(policy_path, name)
        policy.session = recorder = RecordingSession(policy.session)
        schedule = PromptSchedule(params, robot.contract.control_dt_s, np.random.default_rng(0))
        episodes = rollout(policy, robot, schedule, [], episodes=2, max_steps=STEPS + 2)
        assert [e.outcome for e in episodes] == ["timeout", "timeout"], "the tiny robot must stay up"
        if expected is None:  # a reward prompt: its one z throughout
            expected = [np.asarray(params["prompt"]["z"], dtype=np.float32)] * (STEPS + 2)
        # Row t at step t, the last row held past the clip; the next episode starts again at row 0.
        np.testing.assert_array_equal(np.array(recorder.z), np.array(expected * 2))


def test_motion_episode_lasts_the_clip_or_the_duration_whichever_is_shorter(motion_run, tmp_path) -> None:
    dt = 0.02
    for duration_steps, expected in ((STEPS + 4, STEPS), (STEPS - 2, STEPS - 2)):
        settings = EvalSettings(episodes=1, duration_s=duration_steps * dt, video=False, prompt="track")
        report = evaluate(motion_run[0], tmp_path / str(duration_steps), settings=settings)
        assert report["prompt_kind"] == "motion" and report["falls"] == 0
        assert report["survival_time_s"] == pytest.approx(expected * dt)
        for key in ("joint_pos_rmse_rad", "joint_error_rad", "root_height_error_m", "root_drift_m"):
            assert np.isfinite(report[key]) and report[key] >= 0.0, key
    long = json.loads((tmp_path / str(STEPS + 4) / "report.json").read_text())
    assert long["per_episode"][0]["survival_time_s"] == pytest.approx(STEPS * dt)


def test_the_log_records_the_z_row_of_the_one_step_index(motion_run, tmp_path: Path) -> None:
    """The `/command` message of step t names the row the policy was fed at t (the rollout's index,
    restarting at each episode), as the policy test above records it."""
    settings = EvalSettings(episodes=2, duration_s=(STEPS + 4) * 0.02, video=False, prompt="track")
    evaluate(motion_run[0], tmp_path, settings=settings)
    commands = read_topic(tmp_path / "rollout.mcap", "/command")
    logged = [(m["episode"], m["step"], m["z_row"], m["prompt"]) for m in commands]
    assert logged == [(e, t, t, "track") for e in (0, 1) for t in range(STEPS)]


# ----- tracking errors -----
class TrajectoryLog(Scorer):
    """The robot's root pose and joints at the reset and after every step."""

    def reset(self, robot: Robot) -> None:
        self.frames = [self._frame(robot)]

    def after_step(self, robot: Robot, step: int) -> None:
        self.frames.append(self._frame(robot))

    def _frame(self, robot: Robot) -> tuple:
        d, r = robot.data, robot.root_qpos
        return d.qpos[r : r + 3].copy(), d.qpos[r + 3 : r + 7].copy(), d.qpos[robot.joints.qpos_adr].copy()

    def score(self, episode) -> dict:
        return {}


def _yaw_quat(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def test_tracking_errors_vanish_on_the_robots_own_trajectory_and_match_hand_computed_offsets(
    motion_run,
) -> None:
    policy, robot, params = _policy_robot(motion_run[0], "track")
    schedule = PromptSchedule(params, robot.contract.control_dt_s, np.random.default_rng(0))
    log = TrajectoryLog()
    rollout(policy, robot, schedule, [log], episodes=1, max_steps=STEPS)
    # The clip as the robot moved: frame 0 its start, frame t + 1 the state step t reached.
    pos, quat, joints = (np.array(x) for x in zip(*log.frames[:STEPS], strict=True))
    assert np.ptp(joints, axis=0).max() > 1e-3 and np.linalg.norm(pos[-1, :2] - pos[0, :2]) > 1e-4
    turn = np.pi / 2  # the same motion filmed facing +y and elsewhere: no drift
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])
    turned_xy = (pos[:, :2] - pos[0, :2]) @ rot.T + [3.0, -2.0]
    drift_per_frame = np.array([0.01, 0.0])
    references = {
        "own": (pos, quat, joints),
        "joints +0.1": (pos, quat, joints + 0.1),
        "root 5 cm higher": (pos + [0.0, 0.0, 0.05], quat, joints),
        "turned and moved": (
            np.column_stack([turned_xy, pos[:, 2]]),
            np.array([_quat_multiply(_yaw_quat(turn), q) for q in quat]),
            joints,
        ),
        "drifting": (
            pos + np.column_stack([np.outer(np.arange(STEPS), drift_per_frame), np.zeros(STEPS)]),
            quat,
            joints,
        ),
    }
    scorers = {}
    for name, (p, q, j) in references.items():
        reference = {"fps": 50.0, "joint_pos": j.tolist(), "root_pos": p.tolist(), "root_quat": q.tolist()}
        scorers[name] = PromptScorer({**params, "prompt": {**params["prompt"], "reference": reference}})
    # The same z's, so the same motion: steps 0..T-2 reach frames 1..T-1 of the logged clip.
    [episode] = rollout(policy, robot, schedule, list(scorers.values()), episodes=1, max_steps=STEPS - 1)
    scores = dict(zip(scorers, episode.scores, strict=True))
    zero = {
        "joint_pos_rmse_rad": 0.0,
        "joint_error_rad": 0.0,
        "root_height_error_m": 0.0,
        "root_drift_m": 0.0,
    }
    expected = {
        "own": zero,
        "joints +0.1": {**zero, "joint_pos_rmse_rad": 0.1, "joint_error_rad": 0.1},
        "root 5 cm higher": {**zero, "root_height_error_m": 0.05},
        "turned and moved": zero,
        "drifting": {**zero, "root_drift_m": 0.01 * (STEPS - 1)},
    }
    for name, values in expected.items():
        assert scores[name] == pytest.approx(values, abs=1e-9), name


# ----- hand_height -----
@pytest.fixture(scope="module")
def g1():
    """(env, contract) of task fbcpr_g1, the contract as the FB export builds it. On the walk the
    repository ships: the hand sites need no G1 Moves clips (which a fresh clone lacks)."""
    cfg = g1_config("num_envs=1")
    env = make_env(cfg, num_envs=1)
    env.add_noise = False
    return env, fb_contract(cfg, env, "policy_backward.onnx", {})


def _set_state(robot: Robot, env) -> None:
    """The env's root and joints, mapped by joint name, into the robot's model."""
    src, dst = env.model, robot.model
    qpos, qvel = env.qpos[0].numpy(), env.qvel[0].numpy()
    for j in range(src.njnt):
        name = src.joint(j).name
        k = mujoco.mj_name2id(dst, mujoco.mjtObj.mjOBJ_JOINT, name)
        n = (7, 6) if src.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE else (1, 1)  # else hinges
        a, b = src.jnt_qposadr[j], dst.jnt_qposadr[k]
        robot.data.qpos[b : b + n[0]] = qpos[a : a + n[0]]
        a, b = src.jnt_dofadr[j], dst.jnt_dofadr[k]
        robot.data.qvel[b : b + n[1]] = qvel[a : a + n[1]]
    mujoco.mj_forward(dst, robot.data)


def test_contract_places_the_hand_sites_on_their_bodies(g1) -> None:
    env, contract = g1
    assert contract.backward["hand_sites"] == [
        {"name": "left_palm", "body": "left_wrist_yaw_link", "offset": [0.08, 0.0, 0.0]},
        {"name": "right_palm", "body": "right_wrist_yaw_link", "offset": [0.08, 0.0, 0.0]},
    ]
    assert Contract.from_metadata(contract.to_metadata()) == contract


def test_hand_height_matches_the_env_in_the_training_model_and_in_menagerie(g1) -> None:
    env, contract = g1
    # The env's reset state (random heading, joint noise): its sensors are computed at this very
    # state (after a step MuJoCo's sensors are those of the last substep's start).
    joints = env.qpos[0].numpy()[Robot(contract).joints.qpos_adr]
    assert np.abs(joints - np.array(contract.default_joint_pos)).max() > 1e-3
    expected = env.observation_terms["hand_height"](env)[0].numpy()
    terms = contract.backward["observation"]
    train = Robot(contract)
    menagerie = Robot(contract, contract_model(contract.target_model))
    assert mujoco.mj_name2id(menagerie.model, mujoco.mjtObj.mjOBJ_SITE, "left_palm") == -1
    for robot in (train, menagerie):
        _set_state(robot, env)
        np.testing.assert_allclose(eval_obs.hand_height(robot.state()), expected, rtol=0, atol=1e-9)
    # Exact in the training model: the whole backward group, and MuJoCo's own site positions.
    site_ids = [train.model.site(s["name"]).id for s in contract.backward["hand_sites"]]
    np.testing.assert_allclose(train.hand_positions(), train.data.site_xpos[site_ids], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        eval_obs.build_observation(terms, train.state()), env.backward_observation()[0].numpy(), atol=1e-6
    )
    # Menagerie's G1 agrees to 1e-9 because its kinematic tree is the training scene's: every body
    # the two share sits at the same place for the same joint angles.
    shared = [b for b in range(train.model.nbody) if train.model.body(b).name in _body_names(menagerie.model)]
    for b in shared:
        other = menagerie.model.body(train.model.body(b).name).id
        np.testing.assert_allclose(train.data.xpos[b], menagerie.data.xpos[other], rtol=0, atol=1e-9)


def _body_names(model: mujoco.MjModel) -> set[str]:
    return {model.body(b).name for b in range(model.nbody)}


BAD_HAND_SITES = {
    "hand_height without sites": (lambda b: b.pop("hand_sites"), "one 'backward.hand_sites' entry per hand"),
    "a site without an offset": (lambda b: b["hand_sites"][0].pop("offset"), "must be {name: str"),
    "a 2-d offset": (lambda b: b["hand_sites"][1].update(offset=[0.0, 0.1]), "must be {name: str"),
    "one site twice": (lambda b: b["hand_sites"].__setitem__(1, b["hand_sites"][0]), "names a site twice"),
    "an unknown key": (lambda b: b.update(hands=[]), "file, observation \\(and hand_sites\\)"),
}


@pytest.mark.parametrize("case", BAD_HAND_SITES.values(), ids=BAD_HAND_SITES.keys())
def test_bad_hand_sites_are_refused_in_one_line(g1, case) -> None:
    break_it, message = case
    fields = dataclasses.asdict(g1[1])
    break_it(fields["backward"])
    with pytest.raises(ContractError, match=message) as err:
        Contract(**fields).validate()
    assert "\n" not in str(err.value)


def test_a_model_without_a_hand_body_is_refused(g1) -> None:
    contract = dataclasses.replace(g1[1])
    contract.backward = {
        **contract.backward,
        "hand_sites": [dict(s) for s in contract.backward["hand_sites"]],
    }
    contract.backward["hand_sites"][0]["body"] = "left_hand_link"
    with pytest.raises(ModelError, match="lacks a hand site's body"):
        Robot(contract)
