"""The egocentric elevation map's geometry, written once for the env (torch), the evaluator (numpy)
and the contract: where its points are, where each ray goes, and what a point reads.

The map is a grid of H x W points in the base's yaw frame (H along the heading, W across it, row by
row: point k = (row k // W, column k % W)), centred `center_x_m` ahead of the base. Each point is
measured by a vertical ray that starts `ray_start_m` above the base and is `max_range_m` long: a ray
that meets the world's geometry reads base height minus the surface height minus `offset_m` (as the
privileged `height_scan`, so flat ground at nominal height reads ~0); one that meets nothing within
its range (a deep gap) leaves its point unknown, read as `fill_m` with a mask of 0. The env meets
its terrain's height field by lookup (a vertical ray's hit on MuJoCo's height-field triangles is the
surface height there); the evaluator casts MuJoCo's rays on its own model; a lockstep test holds
the two equal.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from array_api_compat import array_namespace

from legged_rl.terms.quat import yaw_angle

MAP_TERMS = ("height_map", "height_map_mask")
"""The observation terms that read the map (`legged_rl/terms/observations.py`)."""


def grid_points(size_x_m: float, size_y_m: float, resolution_m: float, center_x_m: float) -> np.ndarray:
    """(H * W, 2) the map's points in the base's yaw frame, row by row (x outer, y inner)."""
    xs = np.arange(-size_x_m / 2, size_x_m / 2 + 1e-9, resolution_m) + center_x_m
    ys = np.arange(-size_y_m / 2, size_y_m / 2 + 1e-9, resolution_m)
    return np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)


def grid_shape(size_x_m: float, size_y_m: float, resolution_m: float) -> tuple[int, int]:
    """(H, W) of `grid_points` with the same arguments."""
    count = [len(np.arange(-s / 2, s / 2 + 1e-9, resolution_m)) for s in (size_x_m, size_y_m)]
    return count[0], count[1]


def ray_xy(base_pos: Any, base_quat: Any, points: Any) -> Any:
    """(..., P, 2) world xy of each point's ray under a base at `base_pos` (..., 3), `base_quat`
    (..., 4), its yaw only."""
    xp = array_namespace(base_pos)
    yaw = yaw_angle(base_quat)[..., None]
    cos, sin = xp.cos(yaw), xp.sin(yaw)
    px, py = points[..., 0], points[..., 1]
    x = base_pos[..., 0:1] + cos * px - sin * py
    y = base_pos[..., 1:2] + sin * px + cos * py
    return xp.stack([x, y], axis=-1)


def ray_hit(base_z: Any, surface_z: Any, ray_start_m: float, max_range_m: float) -> Any:
    """(..., P) whether a ray from `ray_start_m` above `base_z` (...,) meets a surface at `surface_z`
    (..., P) within its range."""
    depth = base_z[..., None] + ray_start_m - surface_z
    return (depth >= 0.0) & (depth <= max_range_m)


def map_heights(base_z: Any, surface_z: Any, hit: Any, offset_m: float, fill_m: float) -> Any:
    """(..., P) what each point reads: base height minus surface minus offset, `fill_m` where unknown."""
    xp = array_namespace(surface_z)
    return xp.where(hit, base_z[..., None] - surface_z - offset_m, xp.asarray(fill_m, dtype=surface_z.dtype))
