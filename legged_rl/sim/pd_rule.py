"""Joint PD gains from the motors' reflected inertia (the "armature rule" of BeyondMimic).

BeyondMimic (Liao et al., arXiv 2508.08241, Sec. "Joint impedance and actions"; public code
HybridRobotics/whole_body_tracking, `robots/g1.py`) sets each joint's PD law so that the joint,
seen as the motor's reflected inertia J alone, is a second-order system of one natural frequency
and damping ratio:

    kp = J * w^2,   kd = 2 * zeta * J * w,   w = 2 * pi * f   (f = 10 Hz, zeta = 2)

and scales the policy's action per joint by `0.25 * effort_limit / kp`, so that an action of 1 asks
for a quarter of the joint's torque limit at the setpoint. Low stiffness keeps the robot compliant
(impacts are absorbed, past commands carry torque information); over-damping keeps it smooth.

Pure numpy except `joint_armature_and_effort`, which reads a compiled MuJoCo model.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np


class PDGains(NamedTuple):
    """Per-joint PD law and action scale, in the order of the inputs."""

    kp: np.ndarray
    """Position gain, N·m/rad."""
    kd: np.ndarray
    """Damping gain, N·m·s/rad."""
    action_scale: np.ndarray
    """Joint target = default pose + action_scale * action, rad per unit action."""


def armature_pd_gains(
    armature: Sequence[float] | np.ndarray,
    effort_limit: Sequence[float] | np.ndarray,
    natural_freq_hz: float = 10.0,
    damping_ratio: float = 2.0,
    action_scale_factor: float = 0.25,
) -> PDGains:
    """PD gains and action scales from reflected inertia (kg·m²) and torque limits (N·m), per joint.

    kp = J·ω², kd = 2·ζ·J·ω with ω = 2π·natural_freq_hz; action_scale = factor·effort_limit/kp.
    """
    j = np.asarray(armature, dtype=np.float64)
    tau = np.asarray(effort_limit, dtype=np.float64)
    if j.shape != tau.shape:
        raise ValueError(f"armature {j.shape} and effort_limit {tau.shape} must have the same shape")
    if np.any(j <= 0.0):
        raise ValueError(f"armature must be positive for every joint, got {j.tolist()}")
    if np.any(tau <= 0.0):
        raise ValueError(f"effort_limit must be positive for every joint, got {tau.tolist()}")
    omega = 2.0 * np.pi * natural_freq_hz
    kp = j * omega**2
    kd = 2.0 * damping_ratio * j * omega
    return PDGains(kp=kp, kd=kd, action_scale=action_scale_factor * tau / kp)


def joint_armature_and_effort(
    model: mujoco.MjModel, joint_names: Sequence[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Armature (kg·m²) and torque limit (N·m) of each named hinge joint in a compiled model.

    The torque limit is the joint's `actuatorfrcrange` when it has one, else the force range of the
    actuator driving the joint; a joint with neither raises ValueError.
    """
    armature, effort = [], []
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ValueError(f"joint '{name}' is not in the model")
        armature.append(float(model.dof_armature[model.jnt_dofadr[jid]]))
        if model.jnt_actfrclimited[jid]:
            effort.append(float(max(abs(model.jnt_actfrcrange[jid, 0]), abs(model.jnt_actfrcrange[jid, 1]))))
            continue
        on_joint = np.flatnonzero(
            (model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT) & (model.actuator_trnid[:, 0] == jid)
        )
        limited = [i for i in on_joint if model.actuator_forcelimited[i]]
        if not limited:
            raise ValueError(f"joint '{name}' has no actuatorfrcrange and no force-limited actuator")
        effort.append(float(np.abs(model.actuator_forcerange[limited[0]]).max()))
    return np.array(armature), np.array(effort)
