"""The evaluator's elevation map: the contract's `height_map` rays cast with MuJoCo's ray functions on
the evaluator's own model, so it needs no training terrain grid (a track, a scene's floor, any
static geometry will do).

Each point's ray starts `ray_start_m` above the base and goes straight down; it meets the world's
collision geoms only (the geoms of the world body: the floor, a terrain height field, boxes placed
in the scene), never the robot, as an elevation map filters out the robot's own body. A ray meets a
height field through `mj_rayHfield` and any other geom through `mju_rayGeom`; the nearest hit
within `max_range_m` is the surface, and a ray that meets none leaves its point unknown
(`legged_rl/terms/height_map.py`). numpy and MuJoCo only.
"""

from __future__ import annotations

import mujoco
import numpy as np

from legged_rl.terms.height_map import ray_xy

DOWN = np.array([0.0, 0.0, -1.0])


class MapCaster:
    def __init__(self, model: mujoco.MjModel, block: dict) -> None:
        self.model = model
        self.points = np.asarray(block["points"], dtype=np.float64)
        self.ray_start_m, self.max_range_m = float(block["ray_start_m"]), float(block["max_range_m"])
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        self.geoms = np.flatnonzero((model.geom_bodyid == 0) & collides)
        self.is_hfield = model.geom_type[self.geoms] == mujoco.mjtGeom.mjGEOM_HFIELD

    def cast(
        self, data: mujoco.MjData, base_pos: np.ndarray, base_quat: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(surface_z, hit), each (P,): the surface under each ray and whether it is within range."""
        m = self.model
        start_z = base_pos[2] + self.ray_start_m
        nearest = np.full(len(self.points), np.inf)
        for k, (x, y) in enumerate(ray_xy(base_pos, base_quat, self.points)):
            origin = np.array([x, y, start_z])
            for geom, hfield in zip(self.geoms, self.is_hfield, strict=True):
                if hfield:
                    dist = mujoco.mj_rayHfield(m, data, int(geom), origin, DOWN)
                else:
                    dist = mujoco.mju_rayGeom(
                        data.geom_xpos[geom],
                        data.geom_xmat[geom],
                        m.geom_size[geom],
                        origin,
                        DOWN,
                        int(m.geom_type[geom]),
                    )
                if 0.0 <= dist < nearest[k]:
                    nearest[k] = dist
        hit = nearest <= self.max_range_m
        return np.where(hit, start_z - nearest, 0.0), hit
