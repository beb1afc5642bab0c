"""One function per terrain type: a tile's height map (metres) at a difficulty in [0, 1].

Every function has the signature `(difficulty, rng, cells, cfg) -> heights`, where `cells` is the
tile's vertex count per side (an int, or `(nx, ny)`), and `heights[ix, iy]` is the height of the
vertex `ix` cells along +x and `iy` cells along +y from the tile's lower corner (x first, like the
grid that holds the tiles). Vertices are `cfg.horizontal_scale_m` apart; heights are rounded to
multiples of `cfg.vertical_scale_m`. The tile's centre vertex `(nx // 2, ny // 2)` is the spawn
point: a flat square platform `cfg.platform_size_m` wide surrounds it on every type.

Pyramid types (slopes, stairs) are 0 at the tile's edge and rise (`*_up`) or sink (`*_down`) toward
the platform, so neighbouring tiles meet at height 0; rough ground and blocks scatter around 0.

numpy only: the sim2sim evaluator builds tracks from these without torch.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from legged_rl.terrain.config import TerrainConfig

TileFn = Callable[[float, np.random.Generator, "int | tuple[int, int]", TerrainConfig], np.ndarray]


def _shape(cells: int | tuple[int, int]) -> tuple[int, int]:
    nx, ny = (cells, cells) if np.isscalar(cells) else tuple(cells)
    nx, ny = int(nx), int(ny)
    if nx < 3 or ny < 3:
        raise ValueError(f"a tile needs at least 3 vertices per side, got {nx} x {ny}")
    return nx, ny


def _check_difficulty(difficulty: float) -> float:
    d = float(difficulty)
    if not 0.0 <= d <= 1.0:
        raise ValueError(f"difficulty must be in [0, 1], got {difficulty}")
    return d


def _lerp(lo: float, hi: float, d: float) -> float:
    return lo + d * (hi - lo)


def _quantise(heights: np.ndarray, cfg: TerrainConfig) -> np.ndarray:
    return np.round(heights / cfg.vertical_scale_m) * cfg.vertical_scale_m


def _cells_of(length_m: float, cfg: TerrainConfig) -> int:
    """A length in whole vertex spacings (at least 1)."""
    return max(1, round(length_m / cfg.horizontal_scale_m))


def _centre_offsets(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """|ix - cx| and |iy - cy| per vertex, broadcast to the tile's shape."""
    nx, ny = shape
    dx = np.abs(np.arange(nx) - nx // 2)[:, None]
    dy = np.abs(np.arange(ny) - ny // 2)[None, :]
    return np.broadcast_to(dx, shape), np.broadcast_to(dy, shape)


def platform_half_cells(shape: tuple[int, int], cfg: TerrainConfig) -> int:
    """Half-width of the centre platform in cells: vertices within it (Chebyshev) are flat."""
    nx, ny = shape
    half = round(cfg.platform_size_m / 2.0 / cfg.horizontal_scale_m)
    return int(min(max(half, 0), min(nx // 2, ny // 2) - 1))


def platform_mask(cells: int | tuple[int, int], cfg: TerrainConfig) -> np.ndarray:
    """True on the vertices of the flat spawn platform around the tile's centre."""
    shape = _shape(cells)
    dx, dy = _centre_offsets(shape)
    half = platform_half_cells(shape, cfg)
    return (dx <= half) & (dy <= half)


def _ring_capped(shape: tuple[int, int], cfg: TerrainConfig) -> np.ndarray:
    """Cells from the tile's edge inward, capped where the platform starts (so it is flat)."""
    nx, ny = shape
    cx, cy = nx // 2, ny // 2
    dx, dy = _centre_offsets(shape)
    ring = np.minimum(cx - dx, cy - dy)
    top = min(cx, cy) - platform_half_cells(shape, cfg)
    return np.clip(ring, 0, top)


def slope_angle_rad(difficulty: float, cfg: TerrainConfig) -> float:
    return _lerp(cfg.slope_min_rad, cfg.slope_max_rad, _check_difficulty(difficulty))


def stair_height_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Step height, rounded to the vertical scale (so every tread is exactly level)."""
    h = _lerp(cfg.stair_min_height_m, cfg.stair_max_height_m, _check_difficulty(difficulty))
    return float(_quantise(np.asarray(h), cfg))


def rough_amplitude_m(difficulty: float, cfg: TerrainConfig) -> float:
    return _lerp(cfg.rough_min_amplitude_m, cfg.rough_max_amplitude_m, _check_difficulty(difficulty))


def block_height_m(difficulty: float, cfg: TerrainConfig) -> float:
    return _lerp(cfg.block_min_height_m, cfg.block_max_height_m, _check_difficulty(difficulty))


def flat(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Level ground at height 0, whatever the difficulty."""
    _check_difficulty(difficulty)
    return np.zeros(_shape(cells))


def rough(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Random uniform bumps: samples every `rough_feature_m`, uniform in [-a/2, a/2], interpolated
    bilinearly in between; the peak-to-peak amplitude `a` grows linearly with difficulty.

    The unit noise is drawn before it is scaled, so one rng state gives the same bumps, taller with
    difficulty.
    """
    shape = _shape(cells)
    amp = rough_amplitude_m(difficulty, cfg)
    k = _cells_of(cfg.rough_feature_m, cfg)
    nx, ny = shape
    coarse = rng.uniform(-0.5, 0.5, size=((nx - 1) // k + 2, (ny - 1) // k + 2))
    fx, fy = np.arange(nx) / k, np.arange(ny) / k
    i0, j0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    tx, ty = (fx - i0)[:, None], (fy - j0)[None, :]
    c00 = coarse[i0][:, j0]
    c10 = coarse[i0 + 1][:, j0]
    c01 = coarse[i0][:, j0 + 1]
    c11 = coarse[i0 + 1][:, j0 + 1]
    unit = (1 - tx) * (1 - ty) * c00 + tx * (1 - ty) * c10 + (1 - tx) * ty * c01 + tx * ty * c11
    heights = _quantise(amp * unit, cfg)
    heights[platform_mask(shape, cfg)] = 0.0
    return heights


def _pyramid_slope(difficulty: float, cells: int | tuple[int, int], cfg: TerrainConfig) -> np.ndarray:
    shape = _shape(cells)
    rise_per_cell = np.tan(slope_angle_rad(difficulty, cfg)) * cfg.horizontal_scale_m
    return _quantise(rise_per_cell * _ring_capped(shape, cfg), cfg)


def slope_up(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """A pyramid: four planar faces climbing at the difficulty's incline from the tile's edge (0) up
    to the flat platform on top, at the centre."""
    return _pyramid_slope(difficulty, cells, cfg)


def slope_down(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """An inverted pyramid: faces descending from the tile's edge (0) down to the platform at the
    bottom, at the centre."""
    return 0.0 - _pyramid_slope(difficulty, cells, cfg)  # 0.0 - x: no -0.0 on a flat tile


def _pyramid_stairs(difficulty: float, cells: int | tuple[int, int], cfg: TerrainConfig) -> np.ndarray:
    shape = _shape(cells)
    step = stair_height_m(difficulty, cfg)
    steps = _ring_capped(shape, cfg) // _cells_of(cfg.stair_depth_m, cfg)
    return steps * step


def stairs_up(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Square rings of steps, `stair_depth_m` deep, climbing from the tile's edge (0) to the centre
    platform; the step height grows linearly with difficulty."""
    return _pyramid_stairs(difficulty, cells, cfg)


def stairs_down(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Square rings of steps descending from the tile's edge (0) to the centre platform (a pit)."""
    return 0.0 - _pyramid_stairs(difficulty, cells, cfg)


def blocks(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """A checkerboard of square blocks `block_size_m` wide, each raised or sunk by a height uniform
    in [-h, h]; `h` grows linearly with difficulty (same rng state: same blocks, taller)."""
    shape = _shape(cells)
    nx, ny = shape
    k = _cells_of(cfg.block_size_m, cfg)
    unit = rng.uniform(-1.0, 1.0, size=(-(-nx // k), -(-ny // k)))
    ix, iy = np.arange(nx) // k, np.arange(ny) // k
    heights = _quantise(block_height_m(difficulty, cfg) * unit[ix][:, iy], cfg)
    heights[platform_mask(shape, cfg)] = 0.0
    return heights


TILE_FUNCTIONS: dict[str, TileFn] = {
    "flat": flat,
    "rough": rough,
    "slope_up": slope_up,
    "slope_down": slope_down,
    "stairs_up": stairs_up,
    "stairs_down": stairs_down,
    "blocks": blocks,
}
"""Terrain type name -> its tile function."""
