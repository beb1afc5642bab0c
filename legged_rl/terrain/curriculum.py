"""Game-style terrain curriculum: each env has a tile (level = row = difficulty, column = type);
walking far moves it up a level, walking much less than its command asked moves it down.

numpy only (no torch): the env hands it distances as arrays and reads spawn points back.
"""

from __future__ import annotations

import numpy as np

from legged_rl.terrain.config import TerrainConfig
from legged_rl.terrain.grid import TerrainGrid


class TerrainCurriculum:
    """Per-env (level, column) on a terrain grid of `origins.shape[:2]` = (levels, columns) tiles.

    Start: with `cfg.curriculum`, levels are uniform in 0..min(max_init_level, levels - 1); without
    it, uniform over every level, and `update` leaves them alone. Columns are spread evenly: env i
    gets column `i * columns // num_envs`, so envs split among the types as the columns do.

    Update, at an env's reset, from what it did in the episode that ended:
      - promote (level + 1) if it walked further than `promote_fraction * tile_size_m`;
      - else demote (level - 1) if it walked less than `demote_fraction * commanded distance`;
      - a demotion below level 0 stays at 0;
      - a promotion past the top level sends it to a level drawn uniformly from all levels (as in
        legged_gym), so envs that solved everything keep training on the whole range instead of
        piling up on the hardest row.
    """

    def __init__(
        self,
        cfg: TerrainConfig,
        terrain: TerrainGrid | np.ndarray,
        num_envs: int,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        """`terrain`: the `TerrainGrid` (or just its `origins`, (levels, columns, 3)); `rng`: a
        generator or a seed for the start levels and the wrap-around draws (default: `cfg.seed`)."""
        origins = np.asarray(terrain.origins if isinstance(terrain, TerrainGrid) else terrain, dtype=float)
        if origins.ndim != 3 or origins.shape[2] != 3:
            raise ValueError(f"origins must be (levels, columns, 3), got shape {origins.shape}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.cfg = cfg
        self.origins = origins
        self.num_levels, self.num_cols = origins.shape[:2]
        self.num_envs = int(num_envs)
        self.rng = (
            rng
            if isinstance(rng, np.random.Generator)
            else np.random.default_rng(cfg.seed if rng is None else rng)
        )
        top = min(max(cfg.max_init_level, 0), self.num_levels - 1) if cfg.curriculum else self.num_levels - 1
        self.levels = self.rng.integers(0, top + 1, size=self.num_envs)
        self.columns = np.arange(self.num_envs) * self.num_cols // self.num_envs

    def update(
        self, env_ids: np.ndarray, distance_walked_m: np.ndarray, commanded_distance_m: np.ndarray
    ) -> np.ndarray:
        """Move `env_ids` up or down by how far each walked (metres, from its spawn point) against
        how far its commands asked it to go; returns their new levels. A no-op without the
        curriculum."""
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        if not self.cfg.curriculum or env_ids.size == 0:
            return self.levels[env_ids]
        walked = np.broadcast_to(np.asarray(distance_walked_m, dtype=float), env_ids.shape)
        asked = np.broadcast_to(np.asarray(commanded_distance_m, dtype=float), env_ids.shape)
        up = walked > self.cfg.promote_fraction * self.cfg.tile_size_m
        down = (walked < self.cfg.demote_fraction * asked) & ~up
        levels = self.levels[env_ids] + up.astype(int) - down.astype(int)
        past_top = levels >= self.num_levels
        levels[past_top] = self.rng.integers(0, self.num_levels, size=int(past_top.sum()))
        levels = np.maximum(levels, 0)
        self.levels[env_ids] = levels
        return levels

    def origins_for(self, env_ids: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) spawn points (tile centre x, y, ground z) of `env_ids` (default: all envs)."""
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, dtype=int).reshape(-1)
        return self.origins[self.levels[ids], self.columns[ids]]

    def mean_level(self) -> float:
        """Mean level over all envs, for logging."""
        return float(self.levels.mean())
