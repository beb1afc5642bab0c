"""Model building shared by training and the sim2sim evaluator.

Imports neither torch nor any task: the evaluator uses the same PD override as training, which is
what makes "same state + same action = same next state" hold between the two.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np


class ModelError(ValueError):
    """An MJCF that does not load, or that lacks what a task or a policy contract needs."""


REPO_ROOT = Path(__file__).resolve().parents[2]
PACKAGE_SCHEME = "pkg://"


def resolve_asset(path: str | Path) -> Path:
    """Resolve an MJCF reference: `pkg://<package>/<file>` (an installed data package, e.g. the
    humanoid models), a path relative to the repository root, or an absolute path."""
    text = str(path)
    if text.startswith(PACKAGE_SCHEME):
        package, _, rel = text[len(PACKAGE_SCHEME) :].partition("/")
        try:
            return Path(str(importlib.resources.files(package).joinpath(rel)))
        except ModuleNotFoundError as err:
            raise ModelError(f"{text}: package '{package}' is not installed") from err
    p = Path(text)
    return p if p.is_absolute() else REPO_ROOT / p


@dataclass(frozen=True)
class SensorRequest:
    """A sensor a task asks the builder to add: MuJoCo sensor type name, its site, and its name."""

    kind: str  # e.g. "velocimeter", "gyro", "touch", "framequat"
    site: str
    name: str


_SENSOR_TYPES = {
    "velocimeter": mujoco.mjtSensor.mjSENS_VELOCIMETER,
    "gyro": mujoco.mjtSensor.mjSENS_GYRO,
    "accelerometer": mujoco.mjtSensor.mjSENS_ACCELEROMETER,
    "touch": mujoco.mjtSensor.mjSENS_TOUCH,
    "framequat": mujoco.mjtSensor.mjSENS_FRAMEQUAT,
}


def load_spec(mjcf_path: str | Path) -> mujoco.MjSpec:
    path = Path(mjcf_path)
    if not path.is_file():
        raise ModelError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as err:  # MuJoCo raises ValueError with the parser's message
        detail = " ".join(line.strip() for line in str(err).strip().splitlines() if line.strip())
        raise ModelError(f"MJCF {path} does not load: {detail}") from err


def build_model(mjcf_path: str | Path, sensors: Sequence[SensorRequest] = ()) -> mujoco.MjModel:
    """Compile an MJCF, adding the sensors a task needs (so robot files stay task-agnostic)."""
    spec = load_spec(mjcf_path)
    site_names = {s.name for s in spec.sites}
    for req in sensors:
        if req.site not in site_names:
            raise ModelError(f"{mjcf_path}: the task needs site '{req.site}', which the model lacks")
        if req.kind not in _SENSOR_TYPES:
            raise ModelError(f"unknown sensor kind '{req.kind}' (known: {sorted(_SENSOR_TYPES)})")
        spec.add_sensor(
            name=req.name, type=_SENSOR_TYPES[req.kind], objtype=mujoco.mjtObj.mjOBJ_SITE, objname=req.site
        )
    try:
        return spec.compile()
    except Exception as err:
        detail = " ".join(line.strip() for line in str(err).strip().splitlines() if line.strip())
        raise ModelError(f"MJCF {mjcf_path} does not compile: {detail}") from err


@dataclass(frozen=True)
class JointMap:
    """Where each named joint lives in a model: qpos/qvel addresses and its actuator id."""

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray


def map_joints(model: mujoco.MjModel, joint_names: Sequence[str]) -> JointMap:
    """Find joints and the actuator driving each, by name, so a policy can drive another MJCF."""
    qpos_adr, dof_adr, act_ids = [], [], []
    joint_to_actuator = {
        int(model.actuator_trnid[i, 0]): i
        for i in range(model.nu)
        if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
    }
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ModelError(f"joint '{name}' is not in the model")
        if model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ModelError(f"joint '{name}' is not a hinge joint")
        if jid not in joint_to_actuator:
            raise ModelError(f"joint '{name}' has no actuator")
        qpos_adr.append(model.jnt_qposadr[jid])
        dof_adr.append(model.jnt_dofadr[jid])
        act_ids.append(joint_to_actuator[jid])
    return JointMap(np.array(qpos_adr), np.array(dof_adr), np.array(act_ids))


def root_joint_adr(model: mujoco.MjModel) -> tuple[int, int]:
    """qpos and qvel address of the floating base (the first free joint)."""
    free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    if free.size == 0:
        raise ModelError("the model has no free joint for the floating base")
    return int(model.jnt_qposadr[free[0]]), int(model.jnt_dofadr[free[0]])


def apply_pd_gains(
    model: mujoco.MjModel,
    joints: JointMap,
    kp: np.ndarray,
    kd: np.ndarray,
    torque_limit: np.ndarray,
) -> None:
    """Turn each mapped actuator into a position servo with the given gains and torque limit.

    The training model and any sim2sim target get the same actuator law from the policy's contract,
    whatever gains their own files carry (Menagerie's G1 uses kp 500, training models far less).
    """
    ids = joints.actuator_ids
    model.actuator_gaintype[ids] = mujoco.mjtGain.mjGAIN_FIXED
    model.actuator_biastype[ids] = mujoco.mjtBias.mjBIAS_AFFINE
    model.actuator_gainprm[ids] = 0.0
    model.actuator_biasprm[ids] = 0.0
    model.actuator_gainprm[ids, 0] = kp
    model.actuator_biasprm[ids, 1] = -kp
    model.actuator_biasprm[ids, 2] = -kd
    model.actuator_gear[ids] = 0.0
    model.actuator_gear[ids, 0] = 1.0
    model.actuator_ctrllimited[ids] = 0
    model.actuator_forcelimited[ids] = 1
    model.actuator_forcerange[ids, 0] = -torque_limit
    model.actuator_forcerange[ids, 1] = torque_limit
