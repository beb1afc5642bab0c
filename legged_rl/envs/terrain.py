"""The env's view of the terrain: the spec edit, spawn points, heights as torch, the curriculum.

`legged_rl.terrain` (numpy + MuJoCo, shared with the sim2sim evaluator) builds the height field;
this adapter turns its lookups into batched torch calls and moves envs between tiles on reset.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from legged_rl.config import HeightScanConfig
from legged_rl.terrain import TerrainConfig, TerrainCurriculum, build_terrain


def scan_grid(cfg: HeightScanConfig) -> torch.Tensor:
    """(P, 2) height-scan sample points in the base's yaw frame, centred on the base."""
    half_x, half_y, step = cfg.size_x_m / 2, cfg.size_y_m / 2, cfg.resolution_m
    xs = torch.arange(-half_x, half_x + 1e-9, step, dtype=torch.float64)
    ys = torch.arange(-half_y, half_y + 1e-9, step, dtype=torch.float64)
    return torch.cartesian_prod(xs, ys)


class EnvTerrain:
    """Flat ground (`kind: flat`: the model's own floor, height 0) or a tile grid with a curriculum."""

    def __init__(self, cfg: TerrainConfig, num_envs: int, generator: torch.Generator) -> None:
        self.cfg = cfg
        self.grid = build_terrain(cfg)
        seed = int(torch.randint(0, 2**31 - 1, (1,), generator=generator))
        # Without `cfg.curriculum` it assigns random levels once and never moves them.
        self.curriculum = (
            TerrainCurriculum(cfg, self.grid, num_envs, np.random.default_rng(seed))
            if self.grid is not None
            else None
        )
        self.num_envs = num_envs
        self.origin = torch.zeros(num_envs, 3, dtype=torch.float64)
        self.spawned = torch.zeros(num_envs, dtype=torch.bool)

    def edit_spec(self, spec: mujoco.MjSpec) -> None:
        if self.grid is not None:
            self.grid.add_to_spec(spec)

    def height_at(self, xy: torch.Tensor) -> torch.Tensor:
        """Terrain height under world points `xy` (..., 2)."""
        if self.grid is None:
            return torch.zeros(xy.shape[:-1], dtype=torch.float64)
        return torch.from_numpy(self.grid.height_at(xy.numpy()))

    def update_curriculum(
        self, ids: torch.Tensor, base_xy: torch.Tensor, command_xy: torch.Tensor, episode_s: float
    ) -> None:
        """Promote/demote the envs about to reset by how far they walked from where they spawned."""
        if self.curriculum is None or not self.cfg.curriculum:
            return
        done = ids[self.spawned[ids]]
        if len(done) == 0:
            return
        walked = (base_xy[self.spawned[ids]] - self.origin[done, :2]).norm(dim=-1)
        commanded = command_xy[self.spawned[ids]].norm(dim=-1) * episode_s
        self.curriculum.update(done.numpy(), walked.numpy(), commanded.numpy())

    def spawn_points(self, ids: torch.Tensor) -> torch.Tensor:
        """(len(ids), 3) spawn positions on the ground (tile centres; the origin on flat ground)."""
        if self.curriculum is not None:
            self.origin[ids] = torch.from_numpy(self.curriculum.origins_for(ids.numpy()).astype(np.float64))
        self.spawned[ids] = True
        return self.origin[ids].clone()
