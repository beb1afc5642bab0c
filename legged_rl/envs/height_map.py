"""The training env's elevation map: its rays cast on the terrain, and the errors of a real map.

The env reads two things from here, one per observation mode:

- the map as cast (`surface_z`, `hit`): the true terrain under the rays at this step, what the
  noise-free observation (the critic's, a final observation, the lockstep test) and the evaluator
  give;
- the map as a robot would read it (`reading`), for a group with noise on, with what AME-style
  fine-tuning trains against (`task.height_map`): a per-episode offset of the whole map (drift, xy
  and z), a lag of a per-episode number of control steps (latency), points dropped to unknown at
  each step (dropout), and uniform noise on the known points' heights.

Rays are vertical, so a ray's hit on the height field is the terrain's height under it
(`EnvTerrain.height_at`, MuJoCo's height-field triangles); the scene's floor is at 0 without a
terrain. Nothing is computed while no observation group reads the map.
"""

from __future__ import annotations

from typing import Any

import torch

from legged_rl.config import HeightMapConfig
from legged_rl.terms.height_map import grid_points, map_heights, ray_hit, ray_xy


class HeightMapSensor:
    def __init__(self, cfg: HeightMapConfig, env: Any, active: bool) -> None:
        self.cfg, self.env, self.active = cfg, env, active
        points = grid_points(cfg.size_x_m, cfg.size_y_m, cfg.resolution_m, cfg.center_x_m)
        self.points = torch.from_numpy(points)
        """(P, 2) the map's points in the base's yaw frame (`legged_rl/terms/height_map.py`)."""
        n, p, lag = env.num_envs, len(points), cfg.latency_steps[1]
        self._version = -1
        self.surface_z = torch.zeros(n, p, dtype=torch.float64)
        self.hit = torch.zeros(n, p, dtype=torch.bool)
        # Readings of the last `lag` + 1 steps, newest first; each env reads the one its lag picks.
        self.past_heights = torch.zeros(lag + 1, n, p, dtype=torch.float64)
        self.past_mask = torch.zeros(lag + 1, n, p, dtype=torch.float64)
        self.lag = torch.zeros(n, dtype=torch.long)
        self.drift_xy = torch.zeros(n, 2, dtype=torch.float64)
        self.drift_z = torch.zeros(n, dtype=torch.float64)

    def cast(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(surface_z, hit), each (N, P), of the true terrain under the rays now (cached per step)."""
        if self._version != self.env.physics_version:
            self.surface_z, self.hit = self._cast(slice(None), drifted=False)
            self._version = self.env.physics_version
        return self.surface_z, self.hit

    def _cast(self, ids: torch.Tensor | slice, drifted: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """(surface_z, hit) of envs `ids`, with their map's drift or without."""
        base = self.env.base_pos[ids]
        xy = ray_xy(base, self.env.base_quat[ids], self.points)
        surface = self.env.terrain.height_at(xy + self.drift_xy[ids, None, :] if drifted else xy)
        if drifted:
            surface = surface + self.drift_z[ids, None]
        return surface, ray_hit(base[:, 2], surface, self.cfg.ray_start_m, self.cfg.max_range_m)

    def _noisy(self, ids: torch.Tensor | slice) -> tuple[torch.Tensor, torch.Tensor]:
        """This step's map of envs `ids` with the drift, dropout and noise of training (before its lag)."""
        cfg, g = self.cfg, self.env.generator
        surface, hit = self._cast(ids, drifted=True)
        if cfg.dropout > 0:
            hit = hit & (torch.rand(hit.shape, generator=g, dtype=torch.float64) >= cfg.dropout)
        if cfg.noise_m > 0:
            surface = (
                surface + (2 * torch.rand(surface.shape, generator=g, dtype=torch.float64) - 1) * cfg.noise_m
            )
        heights = map_heights(self.env.base_pos[ids, 2], surface, hit, cfg.offset_m, cfg.fill_m)
        return heights, hit.to(torch.float64)

    def reset(self, ids: torch.Tensor) -> None:
        """New episodes: their drift and lag are drawn again and their past is this step's map."""
        if not self.active or len(ids) == 0:
            return
        cfg, g, n = self.cfg, self.env.generator, len(ids)
        self.drift_xy[ids] = (2 * torch.rand(n, 2, generator=g, dtype=torch.float64) - 1) * cfg.drift_xy_m
        self.drift_z[ids] = (2 * torch.rand(n, generator=g, dtype=torch.float64) - 1) * cfg.drift_z_m
        lo, hi = cfg.latency_steps
        self.lag[ids] = torch.randint(lo, hi + 1, (n,), generator=g)
        heights, mask = self._noisy(ids)  # only the new episodes' maps: the others are this step's already
        self.past_heights[:, ids] = heights
        self.past_mask[:, ids] = mask

    def update(self) -> None:
        """A control step was simulated: this step's reading joins the past."""
        if not self.active:
            return
        heights, mask = self._noisy(slice(None))
        self.past_heights = torch.roll(self.past_heights, 1, dims=0)
        self.past_mask = torch.roll(self.past_mask, 1, dims=0)
        self.past_heights[0], self.past_mask[0] = heights, mask

    def reading(self, name: str) -> torch.Tensor:
        """(N, P) term `name` as the robot reads it: lagged, drifted, dropped and noisy."""
        past = self.past_heights if name == "height_map" else self.past_mask
        return past[self.lag, torch.arange(self.env.num_envs)]
