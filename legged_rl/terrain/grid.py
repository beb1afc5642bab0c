"""A grid of terrain tiles (rows = difficulty along +x, columns = types along +y) as one height field.

Coordinates. `heights[ix, iy]` is the ground height (metres) at the vertex at world
`corner_xy + (ix, iy) * horizontal_scale_m`; the ground between vertices is the triangulation
MuJoCo collides with (each cell split along its diagonal from (ix, iy) to (ix + 1, iy + 1)). Tile
(row, col) covers vertices `border + row * n ... border + (row + 1) * n - 1` along x (and likewise
along y with col), n = tile_size / horizontal_scale; its centre vertex is the spawn point.

MuJoCo's height field stores elevations row-major with rows along y (row 0 at -y) and columns along
x, normalises them to [0, 1] and scales them by size[2]; `add_to_spec` therefore hands it
`(heights.T - min) / (max - min)`, size = (half x extent, half y extent, max - min, base depth) and
puts the geom's centre at the vertices' centre, at z = min. `tests/test_terrain.py` checks that a
sphere or box dropped on the terrain rests where `height_at` says, on native MuJoCo and on MJX.

numpy + mujoco only (no torch): the sim2sim evaluator builds its tracks with this module.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from legged_rl.terrain.config import TerrainConfig
from legged_rl.terrain.tiles import TILE_FUNCTIONS


def layout_columns(cfg: TerrainConfig) -> list[str]:
    """The terrain type of each of `cfg.num_tiles_per_level` columns: contiguous runs in the order of
    `cfg.proportions`, sized by largest remainder so the counts sum to the column count."""
    num_cols = cfg.num_tiles_per_level
    if num_cols < 1:
        raise ValueError(f"num_tiles_per_level must be >= 1, got {num_cols}")
    unknown = sorted(set(cfg.proportions) - set(TILE_FUNCTIONS))
    if unknown:
        raise ValueError(f"unknown terrain types {unknown} in proportions (known: {sorted(TILE_FUNCTIONS)})")
    names = list(cfg.proportions)
    shares = np.array([float(cfg.proportions[n]) for n in names])
    if (shares < 0).any() or shares.sum() <= 0:
        raise ValueError(f"terrain proportions must be >= 0 with a positive sum, got {dict(cfg.proportions)}")
    quota = shares / shares.sum() * num_cols
    counts = np.floor(quota).astype(int)
    # Largest remainder first; ties go to the type listed first (a stable sort keeps listing order).
    for i in np.argsort(-(quota - counts), kind="stable")[: num_cols - counts.sum()]:
        counts[i] += 1
    return [name for name, count in zip(names, counts, strict=True) for _ in range(count)]


def _mesh_interp(h: np.ndarray, fx: np.ndarray, fy: np.ndarray, bilinear: bool) -> np.ndarray:
    nx, ny = h.shape
    fx = np.clip(fx, 0.0, nx - 1)
    fy = np.clip(fy, 0.0, ny - 1)
    i0 = np.minimum(np.floor(fx).astype(int), nx - 2)
    j0 = np.minimum(np.floor(fy).astype(int), ny - 2)
    tx, ty = fx - i0, fy - j0
    h00, h10 = h[i0, j0], h[i0 + 1, j0]
    h01, h11 = h[i0, j0 + 1], h[i0 + 1, j0 + 1]
    if bilinear:
        return (1 - tx) * (1 - ty) * h00 + tx * (1 - ty) * h10 + (1 - tx) * ty * h01 + tx * ty * h11
    # MuJoCo's two triangles per cell: (00, 10, 11) below the diagonal, (00, 11, 01) above it.
    lower = h00 + tx * (h10 - h00) + ty * (h11 - h10)
    upper = h00 + ty * (h01 - h00) + tx * (h11 - h01)
    return np.where(tx >= ty, lower, upper)


class TerrainGrid:
    """Height map of a grid of tiles, their types, difficulties and spawn points, in world metres.

    Args:
        cfg: tile size, scales, border, per-type difficulty ranges and the seed.
        tile_types: (rows, cols) type names; default: `cfg.num_levels` rows of the columns that
            `layout_columns(cfg)` gives.
        tile_difficulty: (rows, cols) difficulties in [0, 1] (or anything broadcasting to that);
            default: row i has i / (rows - 1).
        offset_xy: world xy of the lower corner of tile (0, 0); default: the tiles centred on 0.

    Attributes:
        heights: (nx, ny) vertex heights, metres, x first (see the module docstring).
        corner_xy: world xy of vertex (0, 0).
        tile_types, tile_difficulty: (rows, cols).
        origins: (rows, cols, 3) spawn point of each tile: its centre and the ground height there.
    """

    def __init__(
        self,
        cfg: TerrainConfig,
        tile_types: Sequence[Sequence[str]] | np.ndarray | None = None,
        tile_difficulty: Sequence[Sequence[float]] | np.ndarray | None = None,
        offset_xy: Sequence[float] | None = None,
    ) -> None:
        self.cfg = cfg
        hs = float(cfg.horizontal_scale_m)
        if hs <= 0 or cfg.vertical_scale_m <= 0:
            raise ValueError("horizontal_scale_m and vertical_scale_m must be > 0")
        n = round(cfg.tile_size_m / hs)
        if n < 3 or abs(n * hs - cfg.tile_size_m) > 1e-6 * cfg.tile_size_m:
            raise ValueError(
                f"tile_size_m ({cfg.tile_size_m}) must be a whole number (>= 3) of horizontal_scale_m ({hs})"
            )
        if cfg.platform_size_m >= cfg.tile_size_m:
            raise ValueError(f"platform_size_m ({cfg.platform_size_m}) must be < tile_size_m")
        if cfg.base_depth_m <= 0:
            raise ValueError(f"base_depth_m must be > 0, got {cfg.base_depth_m}")
        if tile_types is None:
            if cfg.num_levels < 1:
                raise ValueError(f"num_levels must be >= 1, got {cfg.num_levels}")
            tile_types = [layout_columns(cfg)] * cfg.num_levels
        types = np.array(tile_types, dtype=object)
        if types.ndim != 2 or types.size == 0:
            raise ValueError(f"tile_types must be a non-empty (rows, cols) layout, got shape {types.shape}")
        unknown = sorted({str(t) for t in types.flat} - set(TILE_FUNCTIONS))
        if unknown:
            raise ValueError(f"unknown terrain types {unknown} (known: {sorted(TILE_FUNCTIONS)})")
        rows, cols = types.shape
        if tile_difficulty is None:
            level = np.linspace(0.0, 1.0, rows) if rows > 1 else np.zeros(1)
            tile_difficulty = level[:, None]
        difficulty = np.broadcast_to(np.asarray(tile_difficulty, dtype=float), (rows, cols)).copy()
        if not ((difficulty >= 0) & (difficulty <= 1)).all():
            raise ValueError("tile difficulties must lie in [0, 1]")

        self.tile_types = types.astype(str)
        self.tile_difficulty = difficulty
        self.horizontal_scale = hs
        self.tile_cells = n
        self.border_cells = max(0, round(cfg.border_m / hs))
        b = self.border_cells
        if offset_xy is None:
            offset_xy = (-rows * cfg.tile_size_m / 2.0, -cols * cfg.tile_size_m / 2.0)
        self.offset_xy = np.asarray(offset_xy, dtype=float).reshape(2)
        self.corner_xy = self.offset_xy - b * hs

        heights = np.zeros((rows * n + 2 * b, cols * n + 2 * b))
        for r in range(rows):
            for c in range(cols):
                rng = np.random.default_rng([cfg.seed, r, c])
                tile = TILE_FUNCTIONS[self.tile_types[r, c]](float(difficulty[r, c]), rng, n, cfg)
                heights[b + r * n : b + (r + 1) * n, b + c * n : b + (c + 1) * n] = tile
        self.heights = heights

        centre_ix = b + np.arange(rows) * n + n // 2
        centre_iy = b + np.arange(cols) * n + n // 2
        self.origins = np.zeros((rows, cols, 3))
        self.origins[..., 0] = (self.corner_xy[0] + centre_ix * hs)[:, None]
        self.origins[..., 1] = (self.corner_xy[1] + centre_iy * hs)[None, :]
        self.origins[..., 2] = heights[np.ix_(centre_ix, centre_iy)]

    @classmethod
    def track(
        cls,
        cfg: TerrainConfig,
        types: str | Sequence[str],
        num_tiles: int | None = None,
        difficulty_range: tuple[float, float] = (0.0, 1.0),
    ) -> TerrainGrid:
        """One row of tiles along +x at linearly rising difficulty, for a sim2sim evaluation.

        `types` is one type for every tile or a list cycled over the tiles; `num_tiles` defaults to
        the list's length (a single type: `cfg.num_levels`). Tile 0's centre, its spawn point
        `origins[0, 0]`, is at world (0, 0); tile i spans x in `tile_bounds_x[i : i + 2]`.
        """
        names = [types] if isinstance(types, str) else list(types)
        if not names:
            raise ValueError("a track needs at least one terrain type")
        if num_tiles is None:
            num_tiles = cfg.num_levels if isinstance(types, str) else len(names)
        if num_tiles < 1:
            raise ValueError(f"num_tiles must be >= 1, got {num_tiles}")
        lo, hi = difficulty_range
        difficulty = np.linspace(lo, hi, num_tiles) if num_tiles > 1 else np.array([float(lo)])
        layout = [[names[i % len(names)]] for i in range(num_tiles)]
        half = cfg.tile_size_m / 2.0
        return cls(cfg, tile_types=layout, tile_difficulty=difficulty[:, None], offset_xy=(-half, -half))

    # ----- geometry ---------------------------------------------------------------------------

    @property
    def num_rows(self) -> int:
        return self.tile_types.shape[0]

    @property
    def num_cols(self) -> int:
        return self.tile_types.shape[1]

    @property
    def tile_bounds_x(self) -> np.ndarray:
        """(rows + 1,) world x of the edges between rows of tiles."""
        return self.offset_xy[0] + np.arange(self.num_rows + 1) * self.cfg.tile_size_m

    @property
    def tile_bounds_y(self) -> np.ndarray:
        """(cols + 1,) world y of the edges between columns of tiles."""
        return self.offset_xy[1] + np.arange(self.num_cols + 1) * self.cfg.tile_size_m

    @property
    def extent_xy(self) -> np.ndarray:
        """World size of the height field, border included: (nx - 1, ny - 1) * horizontal scale."""
        return (np.array(self.heights.shape) - 1) * self.horizontal_scale

    def height_at(self, xy: np.ndarray, method: str = "mesh") -> np.ndarray:
        """Ground height (metres) under world points `xy[..., 2]`, shape `xy.shape[:-1]`.

        `method="mesh"` (default) interpolates linearly on MuJoCo's triangles, exactly the surface
        it collides with; `"bilinear"` blends the cell's four corners (equal at vertices and along
        cell edges, differing inside a non-planar cell by up to a quarter of its corners' twist).
        Points outside the height field get the height of its nearest edge (the flat border).
        """
        if method not in ("mesh", "bilinear"):
            raise ValueError(f"method must be 'mesh' or 'bilinear', got {method!r}")
        xy = np.asarray(xy, dtype=float)
        fx = (xy[..., 0] - self.corner_xy[0]) / self.horizontal_scale
        fy = (xy[..., 1] - self.corner_xy[1]) / self.horizontal_scale
        return _mesh_interp(self.heights, fx, fy, bilinear=method == "bilinear")

    def tile_index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of the tile under world points `xy[..., 2]`; -1 for both off the tiles."""
        xy = np.asarray(xy, dtype=float)
        rc = np.floor((xy - self.offset_xy) / self.cfg.tile_size_m).astype(int)
        row, col = rc[..., 0], rc[..., 1]
        inside = (row >= 0) & (row < self.num_rows) & (col >= 0) & (col < self.num_cols)
        return np.where(inside, row, -1), np.where(inside, col, -1)

    def row_at(self, x: np.ndarray | float) -> np.ndarray:
        """Row of tiles at world x: -1 before the first, `num_rows` past the last."""
        row = np.floor((np.asarray(x, dtype=float) - self.offset_xy[0]) / self.cfg.tile_size_m)
        return np.clip(row, -1, self.num_rows).astype(int)

    def difficulty_at(self, x: np.ndarray | float, column: int = 0) -> np.ndarray:
        """Difficulty of the tile at world x in `column` (a track has one); NaN off the tiles."""
        row = self.row_at(x)
        inside = (row >= 0) & (row < self.num_rows)
        return np.where(inside, self.tile_difficulty[np.clip(row, 0, self.num_rows - 1), column], np.nan)

    def difficulty_passed(self, x: np.ndarray | float, column: int = 0) -> np.ndarray:
        """Highest difficulty among the tiles fully crossed by a walk along +x from tile 0 that got to
        world x; NaN if it has not left tile 0."""
        crossed = np.clip(self.row_at(x), 0, self.num_rows)
        best = np.concatenate([[np.nan], np.maximum.accumulate(self.tile_difficulty[:, column])])
        return best[crossed]

    # ----- MuJoCo -----------------------------------------------------------------------------

    def hfield_size(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(size, geom pos, normalised elevation (nrow = ny, ncol = nx)) of the MuJoCo height field."""
        lo, hi = float(self.heights.min()), float(self.heights.max())
        span = hi - lo
        half = self.extent_xy / 2.0
        # MuJoCo rescales the elevations to [0, 1] itself; a flat map stays all 0 and any top works.
        size = np.array([half[0], half[1], span if span > 1e-9 else 1e-3, self.cfg.base_depth_m])
        pos = np.array([self.corner_xy[0] + half[0], self.corner_xy[1] + half[1], lo])
        data = (self.heights.T - lo) / span if span > 1e-9 else np.zeros(self.heights.T.shape)
        return size, pos, data

    def add_to_spec(self, spec: mujoco.MjSpec, name: str = "terrain") -> None:
        """Add the terrain to `spec` as an hfield asset and a worldbody geom, both named `name`, and
        remove the worldbody's plane geoms (the floor).

        The terrain geom takes the first plane's contact parameters (contype, conaffinity, condim,
        friction, solref, solimp, priority, margin, gap; MuJoCo 4 has no solmix) and its look
        (material, rgba, group); without a plane, MuJoCo's defaults. Explicit contact pairs and geom
        sensors that named a removed plane name the terrain instead.
        """
        if any(g.name == name for g in spec.geoms) or any(h.name == name for h in spec.hfields):
            raise ValueError(f"the model already has a geom or hfield named '{name}'")
        planes = [g for g in spec.worldbody.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE]
        size, pos, data = self.hfield_size()
        nrow, ncol = data.shape
        hfield = spec.add_hfield(name=name, nrow=nrow, ncol=ncol, size=size.tolist())
        hfield.userdata = data.ravel().tolist()
        geom = spec.worldbody.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=name, pos=pos.tolist()
        )
        if planes:
            floor = planes[0]
            for attr in (
                "contype",
                "conaffinity",
                "condim",
                "friction",
                "solref",
                "solimp",
                "priority",
                "margin",
                "gap",
                "material",
                "rgba",
                "group",
            ):
                setattr(geom, attr, getattr(floor, attr))
        removed = {g.name for g in planes if g.name}
        for pair in spec.pairs:
            if pair.geomname1 in removed:
                pair.geomname1 = name
            if pair.geomname2 in removed:
                pair.geomname2 = name
        for sensor in spec.sensors:
            if sensor.objtype == mujoco.mjtObj.mjOBJ_GEOM and sensor.objname in removed:
                sensor.objname = name
            if sensor.reftype == mujoco.mjtObj.mjOBJ_GEOM and sensor.refname in removed:
                sensor.refname = name
        for plane in planes:
            spec.delete(plane)


def build_terrain(cfg: TerrainConfig) -> TerrainGrid | None:
    """The terrain `cfg` asks for: None for `kind="flat"` (keep the scene's floor), else its grid."""
    if cfg.kind == "flat":
        return None
    if cfg.kind == "grid":
        return TerrainGrid(cfg)
    raise ValueError(f"unknown terrain kind '{cfg.kind}' (known: 'flat', 'grid')")
