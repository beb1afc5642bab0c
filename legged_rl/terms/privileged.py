"""Privileged observation terms (simulator truths for critics, teachers and FB's backward map),
written once as array code that the torch env, the numpy evaluator and the JAX brax adapter run.

Like the deployable terms (`legged_rl.terms.observations`) each is a pure function of a *state*,
here one that also knows the simulator's truth. State attributes a term may read:
  base_quat (..., 4) w x y z;  base_pos (..., 3) world;  base_lin_vel_w (..., 3) world frame;
  ground_height: a function of world points (..., 2) -> terrain heights (...);
  foot_forces (..., F) normal force on each foot body, N;  contact_threshold_n (float);
  scan_points (P, 2) height-scan points in the base's yaw frame;  scan_offset_m (float);
  hand_pos (..., H, 3) world positions of the hand sites (FB's `hand_height`);
  key_body_pos_w (..., K, 3) world positions of an AMP task's key bodies (`key_body_pos_b`).

A privileged term is added here with `@privileged_term`; the env finds it through `TERMS`.
"""

from __future__ import annotations

from collections.abc import Callable

from array_api_compat import array_namespace

from legged_rl.terms.observations import ObservationTerm
from legged_rl.terms.quat import quat_to_matrix, rotate_inverse, yaw_angle, yaw_only

TERMS: dict[str, ObservationTerm] = {}
"""Every shared privileged term by name."""


def privileged_term(fn: Callable) -> Callable:
    """Register the decorated function as the privileged term of its name."""
    TERMS[fn.__name__] = ObservationTerm(fn.__name__, fn, "privileged")
    return fn


@privileged_term
def base_lin_vel(s):
    """(..., 3) the base's linear velocity in its own frame (what a state estimator is trained on)."""
    return rotate_inverse(s.base_quat, s.base_lin_vel_w)


@privileged_term
def base_height(s):
    """(..., 1) the base frame origin's height above the terrain under it, m."""
    xp = array_namespace(s.base_pos)
    pos = s.base_pos
    return pos[..., 2:3] - xp.asarray(s.ground_height(pos[..., :2]))[..., None]


@privileged_term
def foot_contact(s):
    """(..., F) 1 where a foot body presses on something harder than the contact threshold, else 0."""
    xp = array_namespace(s.foot_forces)
    return xp.astype(s.foot_forces > s.contact_threshold_n, xp.float64)


@privileged_term
def height_scan(s):
    """(..., P) base height above the terrain at the scan points around the base (yaw-aligned), minus
    the offset: what a scanner under the robot would give, answered exactly by the height field."""
    xp = array_namespace(s.base_pos)
    pos = s.base_pos
    yaw = yaw_angle(s.base_quat)[..., None]
    cos, sin = xp.cos(yaw), xp.sin(yaw)
    px, py = s.scan_points[..., 0], s.scan_points[..., 1]
    x = pos[..., 0:1] + cos * px - sin * py
    y = pos[..., 1:2] + sin * px + cos * py
    ground = s.ground_height(xp.stack([x, y], axis=-1))
    return pos[..., 2:3] - ground - s.scan_offset_m


@privileged_term
def hand_height(s):
    """(..., H) height of each hand site above the terrain under it, m."""
    pos = s.hand_pos
    return pos[..., 2] - s.ground_height(pos[..., :2])


@privileged_term
def base_tangent_normal(s):
    """(..., 6) the base's orientation with its heading removed: its x axis (tangent) and z axis
    (normal) in the yaw-aligned frame, AMP's rotation code (Peng et al. 2021). Continuous, and blind
    to which way the robot faces, so a walk looks the same in any direction."""
    xp = array_namespace(s.base_quat)
    heading = yaw_only(s.base_quat)
    axes = quat_to_matrix(s.base_quat)  # columns: the base's x, y, z axes in the world
    tangent = rotate_inverse(heading, axes[..., :, 0])
    normal = rotate_inverse(heading, axes[..., :, 2])
    return xp.concat([tangent, normal], axis=-1)


@privileged_term
def key_body_pos_b(s):
    """(..., K * 3) the key bodies' positions (`key_body_pos_w` (..., K, 3), world) relative to the
    base, in the base's frame: AMP's end-effector features (feet and hands)."""
    xp = array_namespace(s.key_body_pos_w)
    rel = s.key_body_pos_w - s.base_pos[..., None, :]
    local = rotate_inverse(s.base_quat[..., None, :], rel)
    return xp.reshape(local, (*local.shape[:-2], local.shape[-2] * 3))
