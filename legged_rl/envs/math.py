"""Quaternion helpers over batched torch tensors (MuJoCo order: w, x, y, z)."""

from __future__ import annotations

import torch


def rotate_inverse(quat: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """Express world-frame vectors `vec` (N, 3) in the frame of unit quaternions `quat` (N, 4)."""
    w, u = quat[:, :1], quat[:, 1:]
    return (
        vec * (2.0 * w * w - 1.0) - 2.0 * w * torch.cross(u, vec, dim=-1) + 2.0 * u * (u * vec).sum(-1, True)
    )


def yaw_quat(yaw: torch.Tensor) -> torch.Tensor:
    """Quaternions (N, 4) of rotations by `yaw` (N,) about the world z axis."""
    zeros = torch.zeros_like(yaw)
    return torch.stack([torch.cos(yaw / 2), zeros, zeros, torch.sin(yaw / 2)], dim=-1)


def yaw_angle(quat: torch.Tensor) -> torch.Tensor:
    """Heading (N,) of unit quaternions (N, 4): the rotation about world z of the body's x axis."""
    w, x, y, z = quat.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
