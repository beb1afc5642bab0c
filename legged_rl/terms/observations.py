"""Deployable observation terms, written once for the torch env and the numpy evaluator.

Each term is a pure function of a *state*: an object with the attributes below, as torch tensors
with a leading env dimension (the env itself) or as numpy arrays of one robot (the evaluator's
`RobotState`). Terms index with `[..., i]` and take their array functions from the arguments'
own namespace (`array_api_compat`), so the same line runs on both; a test holds the two equal.

State attributes a term may read:
  base_quat (..., 4) w x y z, world;  base_ang_vel (..., 3) body frame (what a base gyro reads);
  joint_pos, joint_vel, default_joint_pos, last_action (..., J);  episode_time_s (...,);
  gait_period_s (float);  velocity_command (..., 3) for velocity tasks;
  motion: the motion reference for trackers, with ref_joint_pos, ref_joint_vel (..., J),
  ref_anchor_pos_w (..., 3), ref_anchor_quat_w (..., 4), robot_anchor_pos_w, robot_anchor_quat_w;
  base_pos (..., 3) world, map_surface_z and map_hit (..., P), map_offset_m, map_fill_m: the
  elevation map's rays (`legged_rl/terms/height_map.py`).

A task family adds a deployable term here with `@observation_term(kind)`: the env, the exporter,
the evaluator and the lockstep test all find it through `TERMS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from array_api_compat import array_namespace

from legged_rl.terms.height_map import map_heights
from legged_rl.terms.quat import (  # noqa: F401  (re-exported: the evaluator's motion terms use them)
    gravity_in_body,
    quat_conjugate,
    quat_multiply,
    rotate_inverse,
    rotation_matrix_first_two_columns,
)

KINDS = ("proprioceptive", "exteroceptive", "command", "privileged")
"""What a term measures: the robot's own sensors, its view of the world, the operator's or the
reference's command, or simulator truth (critic and teachers only)."""


@dataclass(frozen=True)
class ObservationTerm:
    name: str
    fn: Callable[[Any], Any]
    kind: str
    command: str | None = None
    """The command kind whose state the term reads ("velocity", "motion"), or None for any."""

    def __call__(self, state: Any) -> Any:
        return self.fn(state)

    @property
    def deployable(self) -> bool:
        return self.kind != "privileged"


TERMS: dict[str, ObservationTerm] = {}
"""Every deployable term by name."""


def observation_term(kind: str, command: str | None = None) -> Callable:
    """Register the decorated function as the deployable term of its name."""
    if kind not in KINDS:
        raise ValueError(f"unknown observation kind '{kind}' (known: {KINDS})")

    def register(fn: Callable) -> Callable:
        TERMS[fn.__name__] = ObservationTerm(fn.__name__, fn, kind, command)
        return fn

    return register


# ----- proprioceptive -----
@observation_term("proprioceptive")
def base_ang_vel(s):
    # A free joint's angular velocity is already in the body frame: what a base-mounted gyro reads.
    return s.base_ang_vel


@observation_term("proprioceptive")
def projected_gravity(s):
    return gravity_in_body(s.base_quat)


@observation_term("proprioceptive")
def joint_pos_rel(s):
    return s.joint_pos - s.default_joint_pos


@observation_term("proprioceptive")
def joint_vel(s):
    return s.joint_vel


@observation_term("proprioceptive")
def last_action(s):
    # The raw network output of the previous control step, before clipping and latency.
    return s.last_action


@observation_term("proprioceptive")
def gait_phase(s):
    # The stride clock as (sin, cos), counted from the episode's start: a humanoid times its steps
    # by it, and the robot keeps the same clock from its own control-step count.
    xp = array_namespace(s.episode_time_s)
    angle = 2.0 * xp.pi * ((s.episode_time_s / s.gait_period_s) % 1.0)
    return xp.stack([xp.sin(angle), xp.cos(angle)], axis=-1)


# ----- commands -----
@observation_term("command", command="velocity")
def velocity_command(s):
    return s.velocity_command


@observation_term("command", command="motion")
def motion_command(s):
    """The reference's joint positions then joint velocities at the current time (BeyondMimic)."""
    m = s.motion
    xp = array_namespace(m.ref_joint_pos)
    return xp.concat([m.ref_joint_pos, m.ref_joint_vel], axis=-1)


@observation_term("command", command="motion")
def motion_anchor_pos_b(s):
    """Where the reference's anchor body is, in the robot anchor's frame (needs a position estimate)."""
    m = s.motion
    return rotate_inverse(m.robot_anchor_quat_w, m.ref_anchor_pos_w - m.robot_anchor_pos_w)


@observation_term("command", command="motion")
def motion_anchor_ori_b(s):
    """The reference anchor's orientation in the robot anchor's frame, as two rotation-matrix columns."""
    m = s.motion
    relative = quat_multiply(quat_conjugate(m.robot_anchor_quat_w), m.ref_anchor_quat_w)
    return rotation_matrix_first_two_columns(relative)


# ----- the reference window (the `motion_window` kind: legged_rl/contract/motion_window.py) -----
# The command state holds the window's K frames (..., K, ...): window_joint_pos (..., K, J),
# window_anchor_pos_w (..., K, 3), window_anchor_quat_w, window_root_quat_w (..., K, 4),
# window_root_lin_vel_w, window_root_ang_vel_w (..., K, 3), world frame; and the robot's anchor now.


def _frames_flat(frames):
    """(..., K, F) -> (..., K * F), frame by frame (all of frame 0's numbers first)."""
    xp = array_namespace(frames)
    return xp.reshape(frames, (*frames.shape[:-2], frames.shape[-2] * frames.shape[-1]))


@observation_term("command", command="motion_window")
def motion_window(s):
    """The next K reference frames relative to the robot: per frame the joint positions, the anchor's
    orientation in the robot anchor's frame (6-D) and the root's velocities in its own frame."""
    m = s.motion
    xp = array_namespace(m.window_joint_pos)
    robot_quat = m.robot_anchor_quat_w[..., None, :]  # one robot anchor for all K frames
    relative = quat_multiply(quat_conjugate(robot_quat), m.window_anchor_quat_w)
    lin_vel = rotate_inverse(m.window_root_quat_w, m.window_root_lin_vel_w)
    ang_vel = rotate_inverse(m.window_root_quat_w, m.window_root_ang_vel_w)
    frames = xp.concat(
        [m.window_joint_pos, rotation_matrix_first_two_columns(relative), lin_vel, ang_vel], axis=-1
    )
    return _frames_flat(frames)


@observation_term("command", command="motion_window")
def motion_window_anchor_pos_b(s):
    """Each window frame's reference anchor position relative to the robot's anchor, in the robot
    anchor's frame (needs a global position estimate: a critic term)."""
    m = s.motion
    offset = m.window_anchor_pos_w - m.robot_anchor_pos_w[..., None, :]
    return _frames_flat(rotate_inverse(m.robot_anchor_quat_w[..., None, :], offset))


# ----- exteroceptive: the elevation map (legged_rl/terms/height_map.py says what it measures) -----
# The state gives the map's rays as cast: map_surface_z and map_hit (..., P), base_pos (..., 3),
# map_offset_m and map_fill_m (floats).


@observation_term("exteroceptive")
def height_map(s):
    """(..., P) the elevation map: base height minus the surface under each point minus the offset;
    an unknown point (no surface within the ray's range, or dropped) reads the fill value."""
    return map_heights(s.base_pos[..., 2], s.map_surface_z, s.map_hit, s.map_offset_m, s.map_fill_m)


@observation_term("exteroceptive")
def height_map_mask(s):
    """(..., P) 1 where the elevation map knows the point, 0 where it is unknown."""
    xp = array_namespace(s.map_surface_z)
    return xp.astype(s.map_hit, s.map_surface_z.dtype)
