"""An evaluator written from docs/contract.md alone (numpy + mujoco + onnxruntime, no legged_rl).

It exists to check that the published contract is enough to reproduce `legged-rl eval --success`
to the bit. It reads the contract from the ONNX metadata, builds the target model as
"Model paths" / "Actuation" say, resets as "Reset" says, runs the episode loop of "Writing your own
evaluator" with the velocity command schedule and the fall test, and scores the episodes as
"The success protocol" says.

Where docs/contract.md was silent, the choice made here is marked ``DOC GAP`` with what was found
to match `legged-rl eval` (run as a black box); each now cites the section of the page that settles
it.

    python tests/independent_evaluator.py POLICY.onnx [--model PATH] [--seed N] [--json OUT]
"""

from __future__ import annotations

import argparse
import importlib.resources
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime as ort

PREFIX = "legged_rl."
SUPPORTED_VERSION = 5
DEPLOYABLE_TERMS = (
    "base_ang_vel",
    "projected_gravity",
    "velocity_command",
    "joint_pos_rel",
    "joint_vel",
    "last_action",
    "gait_phase",
    "base_lin_vel",
)


class EvaluatorError(RuntimeError):
    pass


# --------------------------------------------------------------------------- contract


def read_contract(policy: str | Path) -> dict:
    """Every `legged_rl.<field>` metadata entry, decoded from JSON, keyed by <field>."""
    meta = ort.InferenceSession(str(policy), providers=["CPUExecutionProvider"])
    props = meta.get_modelmeta().custom_metadata_map
    contract = {k[len(PREFIX) :]: json.loads(v) for k, v in props.items() if k.startswith(PREFIX)}
    version = contract.get("version")
    if version not in (2, 3, 4, SUPPORTED_VERSION):
        raise EvaluatorError(f"contract version {version!r}: this evaluator reads 2 to 5")
    if version < SUPPORTED_VERSION:
        contract = upgrade(contract)
    if contract["command"]["kind"] != "velocity":
        raise EvaluatorError("the success protocol is velocity-only")
    if not contract["success"]:
        raise EvaluatorError("the contract has no success block")
    return contract


# DOC GAP, settled by contract.md "The success protocol" (first item, "The numbers") and the
# `success` row of "Versions": a file whose `success` is {} (every pre-v5 file) is judged on its
# *training* ranges (the shipped v2 quadruped: vy +-0.5) with 10 x 20 s, < 0.2 m/s, < 0.3 rad/s.
# (The page used to say "chosen by robot name" and "vy in [-0.3, 0.3]"; ours never did that.)
FALLBACK_SUCCESS = {
    "episodes": 10,
    "duration_s": 20.0,
    "max_lin_vel_rmse_mps": 0.2,
    "max_yaw_rate_rmse_radps": 0.3,
}


def upgrade(contract: dict) -> dict:
    """ "Versions": a v2-v4 file read as v5."""
    c = dict(contract)
    if "command" not in c:  # v2/v3 velocity fields -> v4 command block
        c["command"] = {
            "kind": "velocity",
            "params": {
                **c.pop("command_ranges"),
                "resample_s": c.pop("command_resample_s"),
                "standing_fraction": c.pop("standing_fraction"),
            },
        }
    c.setdefault("estimates", [])
    c.setdefault("privileged", {})
    c.setdefault("held_joints_mode", "")
    c.setdefault("action_latency_steps", None)
    if "reset" not in c:
        velocity = c["command"]["kind"] == "velocity"
        c["reset"] = (
            {"base_yaw_rad": [-math.pi, math.pi], "joint_pos_noise_rad": 0.1, "base_vel_noise": 0.1}
            if velocity
            else {}
        )
    if not c.get("success") and c["command"]["kind"] == "velocity":
        ranges = {k: c["command"]["params"][k] for k in ("lin_vel_x", "lin_vel_y", "ang_vel_yaw")}
        c["success"] = {**FALLBACK_SUCCESS, "command_ranges": ranges}
    c["version"] = SUPPORTED_VERSION
    return c


def repo_root() -> Path:
    """The legged_rl repository root: the folder holding pyproject.toml (docs, "Model paths")."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file():
            return parent
    raise EvaluatorError("cannot find the legged_rl repository root (no pyproject.toml above)")


def resolve_model(path: str) -> Path:
    if path.startswith("pkg://"):
        package, _, rest = path[len("pkg://") :].partition("/")
        return Path(str(importlib.resources.files(package) / rest))
    p = Path(path)
    return p if p.is_absolute() else repo_root() / p


def success_model_path(contract: dict) -> str:
    # DOC GAP, settled by contract.md "The success protocol" ("The model") and the `target_model`
    # row of "Fields": --model, else `target_model`, else (if "") `default_model`.
    return contract["target_model"] or contract["default_model"]


# --------------------------------------------------------------------------- model


def _joint_actuator(model: mujoco.MjModel, joint_id: int, joint_name: str) -> int:
    found = [
        a
        for a in range(model.nu)
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == joint_id
    ]
    if len(found) != 1:
        raise EvaluatorError(f"joint {joint_name!r} has {len(found)} actuators (needs exactly 1)")
    return found[0]


def _make_position_actuator(model: mujoco.MjModel, act: int, kp: float, kd: float, limit: float):
    """ "Actuation": a position actuator, gain kp, bias [0, -kp, -kd], gear 1, no ctrl range,
    forcerange +-torque_limit. Unlike ours it also clears the activation dynamics (contract.md
    "Actuation": ours keeps the file's `dyntype`); the same on models whose is `none`, as every
    shipped one's is."""
    model.actuator_dyntype[act] = mujoco.mjtDyn.mjDYN_NONE
    model.actuator_dynprm[act] = 0.0
    model.actuator_gaintype[act] = mujoco.mjtGain.mjGAIN_FIXED
    model.actuator_gainprm[act] = 0.0
    model.actuator_gainprm[act, 0] = kp
    model.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
    model.actuator_biasprm[act] = 0.0
    model.actuator_biasprm[act, 1] = -kp
    model.actuator_biasprm[act, 2] = -kd
    model.actuator_gear[act] = 0.0
    model.actuator_gear[act, 0] = 1.0
    model.actuator_ctrllimited[act] = 0
    model.actuator_forcelimited[act] = 1
    model.actuator_forcerange[act] = (-limit, limit)


@dataclass
class Robot:
    model: mujoco.MjModel
    data: mujoco.MjData
    free_qpos: int
    free_dof: int
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    joint_act: np.ndarray
    held_qpos: np.ndarray
    held_act: np.ndarray
    ground_geoms: list = field(default_factory=list)


def build_robot(contract: dict, model_path: str) -> Robot:
    model = mujoco.MjModel.from_xml_path(str(resolve_model(model_path)))
    model.opt.timestep = contract["sim_dt_s"]
    if contract["integrator"]:
        model.opt.integrator = getattr(mujoco.mjtIntegrator, "mjINT_" + contract["integrator"].upper())

    # DOC GAP, settled by contract.md "Fields" (the Frames paragraph): the floating base is the
    # model's *first* free joint. This evaluator is stricter (it refuses a model with several).
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise EvaluatorError(f"the model has {len(free)} free joints (needs exactly 1)")

    def joints(names, kps, kds, limits):
        qadr, dadr, acts = [], [], []
        for name, kp, kd, lim in zip(names, kps, kds, limits, strict=True):
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise EvaluatorError(f"joint {name!r} is not in {model_path}")
            act = _joint_actuator(model, jid, name)
            _make_position_actuator(model, act, kp, kd, lim)
            qadr.append(model.jnt_qposadr[jid])
            dadr.append(model.jnt_dofadr[jid])
            acts.append(act)
        return np.array(qadr, int), np.array(dadr, int), np.array(acts, int)

    jq, jd, ja = joints(contract["joint_names"], contract["kp"], contract["kd"], contract["torque_limit"])
    held = contract["held_joints"]
    hq, _, ha = joints(held["names"], held["kp"], held["kd"], held["torque_limit"])

    # DOC GAP, settled by contract.md "The fall test" ("The ground"): under --success `ground` is
    # 0 everywhere, whatever floor the MJCF has. The ray cast below (highest hit on the world
    # body's planes and height fields) agrees only on a flat floor at z = 0, which every shipped
    # target has; on a raised or uneven floor it would differ from ours.
    ground_geoms = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == 0
        and model.geom_type[g] in (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD)
    ]
    data = mujoco.MjData(model)
    return Robot(
        model,
        data,
        int(model.jnt_qposadr[free[0]]),
        int(model.jnt_dofadr[free[0]]),
        jq,
        jd,
        ja,
        hq,
        ha,
        ground_geoms,
    )


def ground_height(robot: Robot, x: float, y: float) -> float:
    m, d = robot.model, robot.data
    best = -math.inf
    top = 1e3
    pnt = np.array([x, y, top])
    vec = np.array([0.0, 0.0, -1.0])
    for g in robot.ground_geoms:
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            # a plane is infinite in MuJoCo: intersect the vertical line with it
            n = d.geom_xmat[g].reshape(3, 3)[:, 2]
            p0 = d.geom_xpos[g]
            if abs(n[2]) < 1e-12:
                continue
            z = p0[2] - (n[0] * (x - p0[0]) + n[1] * (y - p0[1])) / n[2]
        else:
            dist = mujoco.mj_rayHfield(m, d, g, pnt, vec)
            if dist < 0:
                continue
            z = top - dist
        best = max(best, z)
    return 0.0 if best == -math.inf else float(best)


# --------------------------------------------------------------------------- state read-outs


def quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v (world) into the frame of unit quaternion q (w x y z), float64.

    DOC GAP, settled by contract.md "Observation terms" ("Rotating into the base frame"), which
    now gives this expression: u.v summed left to right, q not renormalised (the page's
    `2.0 * w * cross` and this `cross * w * 2.0` are the same bits: doubling is exact).
    `np.dot(u, v)` (BLAS, may fuse), `mju_rotVecQuat` with the negated quaternion, or
    `R(q).T @ v` each differed by 1-6 ulp on a fast-moving base.
    """
    w, u = q[0], q[1:4]
    uv = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    return v * (2.0 * w * w - 1.0) - np.cross(u, v) * w * 2.0 + u * uv * 2.0


def base_quat(robot: Robot) -> np.ndarray:
    return robot.data.qpos[robot.free_qpos + 3 : robot.free_qpos + 7]


def projected_gravity(robot: Robot) -> np.ndarray:
    return quat_rotate_inverse(base_quat(robot), np.array([0.0, 0.0, -1.0]))


def base_lin_vel(robot: Robot) -> np.ndarray:
    v = robot.data.qvel[robot.free_dof : robot.free_dof + 3]
    return quat_rotate_inverse(base_quat(robot), np.asarray(v, float))


def base_ang_vel(robot: Robot) -> np.ndarray:
    return robot.data.qvel[robot.free_dof + 3 : robot.free_dof + 6].copy()


# --------------------------------------------------------------------------- the episode


def reset(robot: Robot, contract: dict) -> None:
    """ "Reset": mj_resetData, base at (0, 0, ground + init height), identity quaternion, policy
    joints at default, held joints at target, ctrl = those, velocities zero, mj_forward."""
    m, d = robot.model, robot.data
    mujoco.mj_resetData(m, d)
    mujoco.mj_kinematics(m, d)  # geom poses for the ground query
    g0 = ground_height(robot, 0.0, 0.0)
    a = robot.free_qpos
    d.qpos[a : a + 3] = (0.0, 0.0, g0 + contract["init_base_height_m"])
    d.qpos[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
    d.qpos[robot.joint_qpos] = contract["default_joint_pos"]
    d.qpos[robot.held_qpos] = contract["held_joints"]["target_pos"]
    d.ctrl[robot.joint_act] = contract["default_joint_pos"]
    d.ctrl[robot.held_act] = contract["held_joints"]["target_pos"]
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    # DOC GAP, settled by contract.md "Writing your own evaluator" ("Random streams"): the
    # command stream of episode e under seed s is child 0 of SeedSequence([s, e]).spawn(2) (a
    # child's key does not depend on how many are spawned, so spawn(1)[0] is the same stream).
    return np.random.default_rng(np.random.SeedSequence([seed, episode]).spawn(1)[0])


def sample_command(rng: np.random.Generator, ranges: dict, standing_fraction: float) -> np.ndarray:
    cmd = np.array(
        [
            rng.uniform(*ranges["lin_vel_x"]),
            rng.uniform(*ranges["lin_vel_y"]),
            rng.uniform(*ranges["ang_vel_yaw"]),
        ]
    )
    if rng.uniform() < standing_fraction:
        cmd[:] = 0.0
    return cmd


def observe(robot: Robot, contract: dict, command, last_action, k: int) -> np.ndarray:
    d = robot.data
    parts = []
    for term in contract["observation"]:
        name = term["name"]
        if name == "base_ang_vel":
            raw = base_ang_vel(robot)
        elif name == "projected_gravity":
            raw = projected_gravity(robot)
        elif name == "velocity_command":
            raw = np.asarray(command, float)
        elif name == "joint_pos_rel":
            raw = d.qpos[robot.joint_qpos] - np.asarray(contract["default_joint_pos"])
        elif name == "joint_vel":
            raw = d.qvel[robot.joint_dof].copy()
        elif name == "last_action":
            raw = np.asarray(last_action, float)
        elif name == "gait_phase":
            t = k * contract["control_dt_s"]
            phi = 2.0 * math.pi * ((t / contract["gait_period_s"]) % 1.0)
            raw = np.array([math.sin(phi), math.cos(phi)])
        elif name == "base_lin_vel":
            raw = base_lin_vel(robot)
        else:
            raise EvaluatorError(f"observation term {name!r} is not implemented here")
        if raw.shape != (term["size"],):
            raise EvaluatorError(f"term {name!r}: size {raw.shape} != {term['size']}")
        parts.append(np.clip(raw * term["scale"], -term["clip"], term["clip"]))
    return np.concatenate(parts).astype(np.float32)


def fallen(robot: Robot, contract: dict) -> bool:
    a = robot.free_qpos
    x, y, z = robot.data.qpos[a : a + 3]
    if z - ground_height(robot, x, y) < contract["min_base_height_m"]:
        return True
    tilt = math.acos(float(np.clip(-projected_gravity(robot)[2], -1.0, 1.0)))
    return tilt > contract["max_tilt_rad"]


_UNSTABLE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


def _warnings(d: mujoco.MjData) -> int:
    return sum(int(d.warning[w].number) for w in _UNSTABLE)


def run_episode(
    session: ort.InferenceSession,
    robot: Robot,
    contract: dict,
    ranges: dict,
    duration_s: float,
    seed: int,
    episode: int,
) -> dict:
    dt = contract["control_dt_s"]
    substeps = int(round(dt / contract["sim_dt_s"]))
    steps = int(round(duration_s / dt))
    params = contract["command"]["params"]
    resample = int(round(params["resample_s"] / dt))
    rng = episode_rng(seed, episode)
    n_act = len(contract["joint_names"])
    hist_len = contract["history_length"]
    default = np.asarray(contract["default_joint_pos"], float)
    scale = np.asarray(contract["action_scale"], float)
    input_name = session.get_inputs()[0].name

    reset(robot, contract)  # step 1
    d = robot.data
    last_action = np.zeros(n_act)
    history: list[np.ndarray] = []
    command = np.zeros(3)
    lin_sq: list[float] = []
    yaw_sq: list[float] = []
    fell = exploded = False
    k = 0
    while True:
        if k % resample == 0:  # step 2
            command = sample_command(rng, ranges, params["standing_fraction"])
        frame = observe(robot, contract, command, last_action, k)  # step 3
        # after a reset the first frame fills every slot; then oldest first
        history = history[1:] + [frame] if history else [frame] * hist_len
        obs = np.concatenate(history)[None, :]
        action = session.run(None, {input_name: obs})[0][0].astype(np.float64)  # step 4
        d.ctrl[robot.joint_act] = default + scale * action  # steps 5-6
        before = _warnings(d)
        qpos_before, qvel_before = d.qpos.copy(), d.qvel.copy()
        for _ in range(substeps):  # step 7
            mujoco.mj_step(robot.model, d)
            if _warnings(d) != before or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
                # DOC GAP, settled by contract.md "The fall test" ("Explosions"): a bad
                # qacc/qvel/qpos warning or a non-finite qpos/qvel ends the substeps; the step
                # counts towards survival and the RMSE, is a fall, and is scored on the state from
                # before the control step. Ours disables MuJoCo's auto-reset and restores the
                # whole state (mj_setState + mj_forward); restoring qpos/qvel only, as here, gives
                # the same scores, since they read nothing else and the episode ends.
                exploded = True
                d.qpos[:], d.qvel[:] = qpos_before, qvel_before
                break
        # score: this step's command against the state after the substeps
        v = base_lin_vel(robot)
        lin_sq.append((v[0] - command[0]) ** 2 + (v[1] - command[1]) ** 2)
        yaw_sq.append((d.qvel[robot.free_dof + 5] - command[2]) ** 2)
        last_action = action  # step 8
        k += 1
        if exploded or fallen(robot, contract):  # step 10
            fell = True
            break
        if k >= steps:  # step 11
            break
    lin_ms = float(np.mean(lin_sq))
    yaw_ms = float(np.mean(yaw_sq))
    return {
        "episode": episode,
        "steps": k,
        "survival_time_s": k * dt,
        "fell": fell,
        "exploded": exploded,
        "lin_vel_ms": lin_ms,
        "yaw_rate_ms": yaw_ms,
        "lin_vel_rmse_mps": math.sqrt(lin_ms),
        "yaw_rate_rmse_radps": math.sqrt(yaw_ms),
    }


def pooled_rmse(per_episode: list[dict], key: str) -> float:
    """ "The success protocol": pooled over episodes, each episode's mean square weighted by its
    duration.

    DOC GAP (to the last bit only), settled by contract.md "The success protocol" ("Pooled"):
    each episode's *RMSE* squared again (not its exact mean square), weighted by the survival time
    in seconds, summed with numpy. Exact mean squares, or weights in steps, differ from ours by
    1 ulp in ~1 of 6 verdicts tried.
    """
    dur = np.array([p["survival_time_s"] for p in per_episode], dtype=np.float64)
    rmse = np.array([p[key] for p in per_episode], dtype=np.float64)
    return math.sqrt(float(np.sum(dur * rmse**2) / np.sum(dur)))


def evaluate_success(
    policy: str | Path,
    model: str | None = None,
    seed: int = 0,
    episodes: int | None = None,
    duration_s: float | None = None,
) -> dict:
    """The success protocol of the contract's `success` block (optionally fewer/shorter episodes)."""
    contract = read_contract(policy)
    success = contract["success"]
    episodes = success["episodes"] if episodes is None else episodes
    duration_s = success["duration_s"] if duration_s is None else duration_s
    model_path = model or success_model_path(contract)
    robot = build_robot(contract, model_path)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    session = ort.InferenceSession(str(policy), opts, providers=["CPUExecutionProvider"])
    per_episode = [
        run_episode(session, robot, contract, success["command_ranges"], duration_s, seed, e)
        for e in range(episodes)
    ]
    lin = pooled_rmse(per_episode, "lin_vel_rmse_mps")
    yaw = pooled_rmse(per_episode, "yaw_rate_rmse_radps")
    falls = sum(p["fell"] for p in per_episode)
    checks = {
        "no_fall": falls == 0,
        "lin_vel_rmse": lin < success["max_lin_vel_rmse_mps"],
        "yaw_rate_rmse": yaw < success["max_yaw_rate_rmse_radps"],
    }
    return {
        "policy": str(policy),
        "model": model_path,
        "seed": seed,
        "episodes": episodes,
        "duration_s": duration_s,
        "per_episode": per_episode,
        "verdict": {
            "success": all(checks.values()),
            "checks": checks,
            "falls": falls,
            "explosions": sum(p["exploded"] for p in per_episode),
            "lin_vel_rmse_mps": lin,
            "yaw_rate_rmse_radps": yaw,
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy")
    parser.add_argument("--model", default=None, help="MJCF (default: the contract's target)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--json", default=None, help="write the report here")
    args = parser.parse_args(argv)
    report = evaluate_success(args.policy, args.model, args.seed, args.episodes, args.duration)
    v = report["verdict"]
    print(
        f"{'PASS' if v['success'] else 'FAIL'}: falls {v['falls']}/{report['episodes']}, "
        f"lin vel RMSE {v['lin_vel_rmse_mps']:.3f} m/s, "
        f"yaw rate RMSE {v['yaw_rate_rmse_radps']:.3f} rad/s"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0 if v["success"] else 1


if __name__ == "__main__":
    sys.exit(main())
