"""Quaternion helpers, finite differences and MuJoCo forward kinematics for motion clips.

Quaternions are **w x y z** (MuJoCo's order), batched over leading axes. Angular velocities are in
the world frame: a rotation that goes from `q0` to `q1` in `dt` seconds has the world-frame angular
velocity `rotvec(q1 * conj(q0)) / dt`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from legged_rl.motion.errors import MotionError
from legged_rl.terms import quat

# --- quaternions (w x y z): the shared array code of `legged_rl.terms.quat` -------------------------

quat_normalize = quat.quat_normalize
"""`q / |q|` over the last axis."""
quat_conj = quat.quat_conjugate
"""Conjugate (the inverse of a unit quaternion)."""
quat_mul = quat.quat_multiply
"""Hamilton product `a * b` (apply `b`, then `a`), broadcast over leading axes."""
quat_to_rotvec = quat.quat_to_axis_angle
"""Rotation vector (axis * angle, rad) of the shortest rotation that `q` or `-q` describes."""
quat_to_mat = quat.quat_to_matrix
"""Rotation matrices `(..., 3, 3)` of unit quaternions `(..., 4)`."""
slerp = quat.slerp
"""Spherical linear interpolation on the shortest path (`alpha = 0` returns `q0` to rounding)."""


# --- finite differences ----------------------------------------------------------------------------


def finite_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """d/dt along axis 0: central differences inside, one-sided at the two ends; zeros for one frame."""
    if x.shape[0] < 2:
        return np.zeros_like(x, dtype=float)
    return np.gradient(x, dt, axis=0)


def angular_velocity(q: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity `(T, ..., 3)` of a quaternion track `(T, ..., 4)` (w x y z), with
    the same stencil as `finite_difference`. A sign flip between frames (q, then -q) is no rotation."""
    if q.shape[0] < 2:
        return np.zeros(q.shape[:-1] + (3,))
    out = np.empty(q.shape[:-1] + (3,))
    out[1:-1] = quat_to_rotvec(quat_mul(q[2:], quat_conj(q[:-2]))) / (2.0 * dt)
    out[0] = quat_to_rotvec(quat_mul(q[1], quat_conj(q[0]))) / dt
    out[-1] = quat_to_rotvec(quat_mul(q[-1], quat_conj(q[-2]))) / dt
    return out


# --- forward kinematics ----------------------------------------------------------------------------


def free_joint_qpos_adr(model: mujoco.MjModel) -> int:
    """qpos address of the model's floating base (its first free joint)."""
    free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    if free.size == 0:
        raise MotionError("the model has no free joint: a motion clip needs a floating base")
    return int(model.jnt_qposadr[free[0]])


def joint_ids(model: mujoco.MjModel, joint_names: Sequence[str]) -> np.ndarray:
    """Ids of the hinge or slide joints named `joint_names`, in that order."""
    unknown, ids = [], []
    for name in joint_names:
        try:
            joint = model.joint(name)
        except KeyError:
            unknown.append(name)
            continue
        if int(joint.type[0]) not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            raise MotionError(f"joint '{name}' is not a hinge or slide joint")
        ids.append(int(joint.id))
    if unknown:
        shown = ", ".join(unknown[:5]) + (" ..." if len(unknown) > 5 else "")
        raise MotionError(f"{len(unknown)} joint name(s) not in the robot model: {shown}")
    return np.asarray(ids, dtype=int)


def free_joint_dof_adr(model: mujoco.MjModel) -> int:
    """qvel address of the floating base (linear velocity, then angular in the body frame)."""
    free_joint_qpos_adr(model)  # raises without a floating base
    return int(model.jnt_dofadr[np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0]])


def default_body_names(model: mujoco.MjModel) -> list[str]:
    """Every body of the model except the world, in model order (for Menagerie's G1: the 30 bodies
    pelvis, left leg 6, right leg 6, waist 3, left arm 7, right arm 7)."""
    return [model.body(i).name for i in range(1, model.nbody)]


def body_ids(model: mujoco.MjModel, body_names: Sequence[str]) -> np.ndarray:
    unknown = [n for n in body_names if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) < 0]
    if unknown:
        raise MotionError(f"body name(s) not in the robot model: {', '.join(unknown[:5])}")
    return np.asarray([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in body_names])


@dataclass
class BodyStates:
    """World-frame body states along a trajectory: pos (T, B, 3) m, quat (T, B, 4) w x y z, and
    lin_vel / ang_vel (T, B, 3) m/s and rad/s (None when no joint velocities were given)."""

    names: list[str]
    pos: np.ndarray
    quat: np.ndarray
    lin_vel: np.ndarray | None = None
    ang_vel: np.ndarray | None = None


def forward_kinematics(
    model: mujoco.MjModel,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos: np.ndarray,
    joint_names: Sequence[str],
    body_names: Sequence[str] | None = None,
    root_lin_vel: np.ndarray | None = None,
    root_ang_vel: np.ndarray | None = None,
    joint_vel: np.ndarray | None = None,
) -> BodyStates:
    """World poses (and velocities) of bodies along a trajectory with MuJoCo, frame by frame.

    root_pos (T, 3) m, root_quat (T, 4) w x y z, joint_pos (T, J) rad in the order of `joint_names`
    (mapped by name onto the model; joints the clip does not name stay at `qpos0`, at rest).
    `body_names` None means `default_body_names`.

    With the three velocities (root_lin_vel (T, 3) and root_ang_vel (T, 3) both in the world frame,
    joint_vel (T, J)), body velocities are MuJoCo's rigid-body velocities of that state
    (`mj_comVel`, the Jacobian times qvel) at each body's origin, in the world frame: consistent with
    the joint velocities, and how the G1 Moves dataset made its own (it matches them to ~1e-4).
    """
    names = default_body_names(model) if body_names is None else list(body_names)
    ids = body_ids(model, names)
    jids = joint_ids(model, joint_names)
    adr, dof_adr = model.jnt_qposadr[jids], model.jnt_dofadr[jids]
    root, root_dof = free_joint_qpos_adr(model), free_joint_dof_adr(model)
    n = root_pos.shape[0]
    qpos = np.tile(model.qpos0, (n, 1))
    qpos[:, root : root + 3] = root_pos
    qpos[:, root + 3 : root + 7] = root_quat
    qpos[:, adr] = joint_pos
    with_vel = root_lin_vel is not None and root_ang_vel is not None and joint_vel is not None
    if with_vel:
        qvel = np.zeros((n, model.nv))
        qvel[:, root_dof : root_dof + 3] = root_lin_vel  # a free joint: linear in the world frame,
        rot = quat_to_mat(quat_normalize(root_quat))  # angular in the body frame
        qvel[:, root_dof + 3 : root_dof + 6] = np.einsum("tji,tj->ti", rot, root_ang_vel)
        qvel[:, dof_adr] = joint_vel
        cvel, com = np.empty((n, len(ids), 6)), np.empty((n, len(ids), 3))
    data = mujoco.MjData(model)
    pos, quat = np.empty((n, len(ids), 3)), np.empty((n, len(ids), 4))
    tree_root = model.body_rootid[ids]
    for t in range(n):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        pos[t] = data.xpos[ids]
        quat[t] = data.xquat[ids]
        if with_vel:
            data.qvel[:] = qvel[t]
            mujoco.mj_comPos(model, data)
            mujoco.mj_comVel(model, data)
            cvel[t] = data.cvel[ids]  # [angular, linear] at the tree's centre of mass, world axes
            com[t] = data.subtree_com[tree_root]
    if not with_vel:
        return BodyStates(names, pos, quat)
    ang = cvel[..., :3]
    lin = cvel[..., 3:] + np.cross(ang, pos - com)  # shift the linear part to each body's origin
    return BodyStates(names, pos, quat, lin, ang)
