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
    """The rays of one robot's map; with `noise_m`, `dropout` or `drift_m` (a robustness test), the map
    a worse sensor would give: the whole map offset by a per-episode drift (each axis), points
    dropped at random each step, noise on the rest, from a generator seeded per episode."""

    def __init__(
        self,
        model: mujoco.MjModel,
        block: dict,
        noise_m: float = 0.0,
        dropout: float = 0.0,
        drift_m: float = 0.0,
    ) -> None:
        self.model = model
        self.noise_m, self.dropout, self.drift_m = noise_m, dropout, drift_m
        self.reset(0)
        self.points = np.asarray(block["points"], dtype=np.float64)
        self.ray_start_m, self.max_range_m = float(block["ray_start_m"]), float(block["max_range_m"])
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        self.geoms = np.flatnonzero((model.geom_bodyid == 0) & collides)
        self.is_hfield = model.geom_type[self.geoms] == mujoco.mjtGeom.mjGEOM_HFIELD
        self.last_points = np.zeros((len(self.points), 3))
        """(P, 3) the last cast's map as the policy read it: each point's x, y and surface height."""
        self.last_hit = np.zeros(len(self.points), dtype=bool)

    def reset(self, episode: int) -> None:
        """A new episode: its drift, and the generator of its dropout and noise (seeded by `episode`)."""
        self.rng = np.random.default_rng(episode)
        self.drift = self.rng.uniform(-1.0, 1.0, 3) * self.drift_m

    def cast(
        self, data: mujoco.MjData, base_pos: np.ndarray, base_quat: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(surface_z, hit), each (P,): the surface under each ray and whether it is within range
        (with the errors, if any)."""
        xy = ray_xy(base_pos, base_quat, self.points)  # where the map says its points are
        surface, hit = self._cast(data, xy + self.drift[:2], base_pos[2] + self.ray_start_m)
        if self.dropout > 0:
            hit = hit & (self.rng.random(hit.shape) >= self.dropout)
        if self.noise_m > 0:
            surface = surface + self.rng.uniform(-1.0, 1.0, surface.shape) * self.noise_m
        surface = surface + self.drift[2]
        self.last_points = np.column_stack([xy, surface])
        self.last_hit = hit
        return surface, hit

    def _cast(
        self, data: mujoco.MjData, rays_xy: np.ndarray, start_z: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each vertical ray from (x, y, start_z) of `rays_xy` (P, 2): (surface_z, hit)."""
        m = self.model
        nearest = np.full(len(self.points), np.inf)
        for k, (x, y) in enumerate(rays_xy):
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
