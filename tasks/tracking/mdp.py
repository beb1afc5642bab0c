"""BeyondMimic-style tracking terms: rewards, terminations and observations as pure functions.

Every function works on batched torch tensors (any float dtype; the env uses float64) and returns a
new tensor. Shapes: N envs, B tracked bodies, E end-effector bodies; positions (..., 3) in metres in
the world frame (z up), quaternions (..., 4) in MuJoCo order **w x y z**, body to world.

The terms follow BeyondMimic (Liao et al., "BeyondMimic: From Motion Tracking to Versatile Humanoid
Control via Guided Diffusion", arXiv 2508.08241) and its public training code
(HybridRobotics/whole_body_tracking, `tasks/tracking/mdp/`; re-used in mujocolab/mjlab), checked
against both and written anew here. Where the two disagree the docstring says which one we follow.

The "anchor" is one tracked body (the G1's torso_link in BeyondMimic) whose global pose is tracked
on its own; all other bodies are tracked relative to it (`relative_body_targets`), so that a drift of
the robot's global position or heading is penalised once, by the anchor terms, and not again by
every body term.
"""

from __future__ import annotations

import torch

from legged_rl.terms.quat import (
    quat_conjugate,
    quat_error_angle,
    quat_multiply,
    quat_to_axis_angle,  # noqa: F401  (re-exported for the tracking tests)
    quat_to_matrix,  # noqa: F401
    rotate,
    rotate_inverse,
    rotation_matrix_first_two_columns,
    yaw_only,
)

# --------------------------------------------------------------------------------------------------
# Quaternion helpers (w x y z, broadcasting over leading dimensions): the shared array code of
# `legged_rl.terms.quat`, under the names these terms use.
# --------------------------------------------------------------------------------------------------

quat_mul = quat_multiply
quat_conj = quat_conjugate
quat_rotate = rotate
quat_rotate_inverse = rotate_inverse


def projected_gravity_z(quat: torch.Tensor) -> torch.Tensor:
    """z component (...,) of the unit gravity vector (0, 0, -1) in the body frame of quat (..., 4):
    -1 upright, 0 lying on the side, +1 upside down."""
    x, y = quat[..., 1], quat[..., 2]
    return -(1.0 - 2.0 * (x * x + y * y))


# --------------------------------------------------------------------------------------------------
# Reference bodies relative to the robot's anchor
# --------------------------------------------------------------------------------------------------


def yaw_alignment(ref_anchor_quat: torch.Tensor, robot_anchor_quat: torch.Tensor) -> torch.Tensor:
    """The heading rotation (N, 4) that turns the reference anchor toward the robot's anchor:
    the yaw part of q_robot ⊗ q_ref⁻¹ (BeyondMimic's code, `commands.py`: `delta_ori_w`).

    For anchors that differ only in heading this is exactly that heading difference; when their
    tilts differ it is the yaw of the relative rotation, not yaw(robot) - yaw(ref). Rotate the
    reference's world-frame velocities by it if they should follow the robot's heading too
    (BeyondMimic does not: its velocity terms compare world-frame velocities as they are).
    """
    return yaw_only(quat_mul(robot_anchor_quat, quat_conj(ref_anchor_quat)))


def relative_body_targets(
    ref_anchor_pos: torch.Tensor,
    ref_anchor_quat: torch.Tensor,
    ref_body_pos: torch.Tensor,
    ref_body_quat: torch.Tensor,
    robot_anchor_pos: torch.Tensor,
    robot_anchor_quat: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Reference body poses re-anchored at the robot: targets (N, B, 3) and (N, B, 4) for the body
    position and orientation terms.

    Inputs: reference anchor pose (N, 3), (N, 4); reference bodies (N, B, 3), (N, B, 4); the
    robot's anchor pose (N, 3), (N, 4), all in the world frame.

    BeyondMimic (paper Sec. "Tracking objective"; code `commands.py: _update_command`) moves the
    reference by the transform T_Δ whose rotation is the yaw of q_robot_anchor ⊗ q_ref_anchor⁻¹
    (`yaw_alignment`) and whose translation puts the reference anchor at the robot anchor's xy and
    the reference anchor's own height:

        p̂_b = [p_robot_anchor.xy, p_ref_anchor.z] + R_Δ (p_ref_b - p_ref_anchor)
        q̂_b = q_Δ ⊗ q_ref_b

    So a global xy offset or heading drift of the whole robot does not show in body errors, while
    height, tilt and the pose of each body relative to the anchor do. Since R_Δ is a pure yaw, the
    targets' heights equal the reference bodies' own heights.
    """
    delta_q = yaw_alignment(ref_anchor_quat, robot_anchor_quat)  # (N, 4)
    anchor_at = torch.cat([robot_anchor_pos[..., :2], ref_anchor_pos[..., 2:]], dim=-1)  # (N, 3)
    offsets = ref_body_pos - ref_anchor_pos.unsqueeze(-2)  # (N, B, 3)
    delta_b = delta_q.unsqueeze(-2).expand(*ref_body_quat.shape)
    pos = anchor_at.unsqueeze(-2) + quat_rotate(delta_b, offsets)
    quat = quat_mul(delta_b, ref_body_quat)
    return pos, quat


# --------------------------------------------------------------------------------------------------
# Rewards: exp(-err / sigma^2), sigmas from BeyondMimic's public config (docs/ALGORITHMS.md)
# --------------------------------------------------------------------------------------------------


def anchor_pos_error_exp(
    ref_anchor_pos: torch.Tensor, robot_anchor_pos: torch.Tensor, sigma: float = 0.3
) -> torch.Tensor:
    """Global anchor position: exp(-|p_ref - p|² / σ²), (N, 3) x2 -> (N,)."""
    err = (ref_anchor_pos - robot_anchor_pos).square().sum(-1)
    return torch.exp(-err / sigma**2)


def anchor_ori_error_exp(
    ref_anchor_quat: torch.Tensor, robot_anchor_quat: torch.Tensor, sigma: float = 0.4
) -> torch.Tensor:
    """Global anchor orientation: exp(-θ² / σ²) with θ the rotation angle between them, (N, 4) x2 -> (N,)."""
    err = quat_error_angle(ref_anchor_quat, robot_anchor_quat).square()
    return torch.exp(-err / sigma**2)


def body_pos_error_exp(
    target_body_pos: torch.Tensor, robot_body_pos: torch.Tensor, sigma: float = 0.3
) -> torch.Tensor:
    """Body positions against `relative_body_targets`: exp(-mean_b |p̂_b - p_b|² / σ²),
    (N, B, 3) x2 -> (N,)."""
    err = (target_body_pos - robot_body_pos).square().sum(-1).mean(-1)
    return torch.exp(-err / sigma**2)


def body_ori_error_exp(
    target_body_quat: torch.Tensor, robot_body_quat: torch.Tensor, sigma: float = 0.4
) -> torch.Tensor:
    """Body orientations against `relative_body_targets`: exp(-mean_b θ_b² / σ²), (N, B, 4) x2 -> (N,)."""
    err = quat_error_angle(target_body_quat, robot_body_quat).square().mean(-1)
    return torch.exp(-err / sigma**2)


def body_lin_vel_error_exp(
    ref_body_lin_vel: torch.Tensor, robot_body_lin_vel: torch.Tensor, sigma: float = 1.0
) -> torch.Tensor:
    """Body linear velocities: exp(-mean_b |v_ref - v|² / σ²), (N, B, 3) x2 -> (N,).

    BeyondMimic passes world-frame velocities as they are (not turned by `yaw_alignment`)."""
    err = (ref_body_lin_vel - robot_body_lin_vel).square().sum(-1).mean(-1)
    return torch.exp(-err / sigma**2)


def body_ang_vel_error_exp(
    ref_body_ang_vel: torch.Tensor, robot_body_ang_vel: torch.Tensor, sigma: float = 3.14
) -> torch.Tensor:
    """Body angular velocities: exp(-mean_b |ω_ref - ω|² / σ²), (N, B, 3) x2 -> (N,)."""
    err = (ref_body_ang_vel - robot_body_ang_vel).square().sum(-1).mean(-1)
    return torch.exp(-err / sigma**2)


# --------------------------------------------------------------------------------------------------
# Terminations (bool (N,)): tracking failures; strict ">" as in BeyondMimic's code
# --------------------------------------------------------------------------------------------------


def anchor_height_deviates(
    ref_anchor_pos: torch.Tensor, robot_anchor_pos: torch.Tensor, threshold_m: float = 0.25
) -> torch.Tensor:
    """|z_ref - z| of the anchor above the threshold, (N, 3) x2 -> (N,) bool."""
    return (ref_anchor_pos[..., 2] - robot_anchor_pos[..., 2]).abs() > threshold_m


def anchor_ori_deviates(
    ref_anchor_quat: torch.Tensor, robot_anchor_quat: torch.Tensor, threshold: float = 0.8
) -> torch.Tensor:
    """Anchor tilted too far from the reference's tilt, (N, 4) x2 -> (N,) bool.

    The paper's "anchor orientation error > 0.8" is, in its code (`terminations.py: bad_anchor_ori`),
    the difference of the z components of projected gravity, |g_ref,z - g_z| > 0.8 (dimensionless,
    = |cos(tilt_ref) - cos(tilt)|), not an angle: it ignores heading and is blind to tilts that
    keep the same angle from vertical. From upright it fires at a tilt of acos(0.2) ≈ 78°.
    """
    diff = projected_gravity_z(ref_anchor_quat) - projected_gravity_z(robot_anchor_quat)
    return diff.abs() > threshold


def end_effector_height_deviates(
    target_body_pos: torch.Tensor, robot_body_pos: torch.Tensor, threshold_m: float = 0.25
) -> torch.Tensor:
    """Any end-effector's |z_target - z| above the threshold, (N, E, 3) x2 -> (N,) bool.

    BeyondMimic compares heights only (`bad_motion_body_pos_z_only`, the G1's ankle-roll and
    wrist-yaw links). Targets from `relative_body_targets` or the raw reference give the same
    heights (the re-anchoring is a yaw turn and an xy shift)."""
    return ((target_body_pos[..., 2] - robot_body_pos[..., 2]).abs() > threshold_m).any(-1)


# --------------------------------------------------------------------------------------------------
# Observations (BeyondMimic's critic terms; the policy's are `legged_rl.terms.observations`)
# --------------------------------------------------------------------------------------------------


def rotation_6d(quat: torch.Tensor) -> torch.Tensor:
    """First two columns of the rotation matrix, flattened row by row: (..., 4) -> (..., 6) as
    [R00, R01, R10, R11, R20, R21] (the layout of BeyondMimic's `matrix[..., :2].reshape`)."""
    return rotation_matrix_first_two_columns(quat)


def body_pos_in_robot_anchor_frame(
    robot_anchor_pos: torch.Tensor, robot_anchor_quat: torch.Tensor, body_pos: torch.Tensor
) -> torch.Tensor:
    """Body positions (N, B, 3) in the robot anchor's frame, flattened to (N, 3B) (critic
    `robot_body_pos_b`)."""
    rel = body_pos - robot_anchor_pos.unsqueeze(-2)
    anchor = robot_anchor_quat.unsqueeze(-2).expand(*body_pos.shape[:-1], 4)
    return quat_rotate_inverse(anchor, rel).flatten(-2)


def body_ori_in_robot_anchor_frame(robot_anchor_quat: torch.Tensor, body_quat: torch.Tensor) -> torch.Tensor:
    """Body orientations (N, B, 4) in the robot anchor's frame as `rotation_6d`, flattened to
    (N, 6B) (critic `robot_body_ori_b`)."""
    anchor = robot_anchor_quat.unsqueeze(-2).expand(*body_quat.shape)
    return rotation_6d(quat_mul(quat_conj(anchor), body_quat)).flatten(-2)
