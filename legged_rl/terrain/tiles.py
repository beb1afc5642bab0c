"""One function per terrain type: a tile's height map (metres) at a difficulty in [0, 1].

Every function has the signature `(difficulty, rng, cells, cfg) -> heights`, where `cells` is the
tile's vertex count per side (an int, or `(nx, ny)`), and `heights[ix, iy]` is the height of the
vertex `ix` cells along +x and `iy` cells along +y from the tile's lower corner (x first, like the
grid that holds the tiles). Vertices are `cfg.horizontal_scale_m` apart; heights are rounded to
multiples of `cfg.vertical_scale_m`. The tile's centre vertex `(nx // 2, ny // 2)` is the spawn
point: a flat square platform `cfg.platform_size_m` wide surrounds it on every type.

Pyramid types (slopes, stairs) are 0 at the tile's edge and rise (`*_up`) or sink (`*_down`) toward
the platform, so neighbouring tiles meet at height 0; rough ground and blocks scatter around 0.

Sparse types (stepping stones, balance beams, gaps, hurdles, high steps) stand on solid ground at 0;
stones, beams and gaps sink everything else into pits `pit_depth_m` deep (by default 1 m, too deep to
stand in: a foot in one is a step off; a curriculum may start them shallow). Their features repeat
outward from the platform in whole periods; a period that the tile's edge would cut is solid ground
at 0, and so is the edge vertex, so tiles meet on solid ground and no gap is wider than its
difficulty's (beams instead run to the tile's edge, where the next tile's beam goes on). Gaps,
hurdles and high steps vary along x only (transverse to a track's walk along +x), mirrored about the
platform; beams run along x.

Sizes are of what a foot meets, rounded to whole vertex spacings h = `cfg.horizontal_scale_m`: a
solid top L long spans round(L / h) spacings, so it has round(L / h) + 1 vertices; a pit opening G
wide runs round(G / h) spacings from the last solid vertex to the next, so it has one vertex fewer
than that (at least 1: an opening of at least 2 h). A pit's wall slopes over one spacing, so a fine
scale (0.025 m) keeps stones and gaps of a few centimetres true to size.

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


def _quantised_m(height: float, cfg: TerrainConfig) -> float:
    """One height as built: rounded to the vertical scale, then to the nanometre (so a report says
    0.175, not 0.17500000000000002)."""
    return round(float(_quantise(np.asarray(height), cfg)), 9)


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


# ----- sparse types --------------------------------------------------------------------------------


def _top_vertices(length_m: float, cfg: TerrainConfig) -> int:
    """Vertices of a solid feature whose flat top is `length_m` long: round(length / h) spacings, so
    one vertex more (a top that rounds to 0 is one vertex: a ridge)."""
    return round(length_m / cfg.horizontal_scale_m) + 1


def _opening_vertices(length_m: float, cfg: TerrainConfig) -> int:
    """Pit vertices of a gap `length_m` wide where a foot meets it: the opening runs from the last solid
    vertex to the next, round(length / h) spacings, so one vertex fewer (at least 1)."""
    return max(1, round(length_m / cfg.horizontal_scale_m) - 1)


def _spacings_m(count: int, cfg: TerrainConfig) -> float:
    """`count` vertex spacings in metres, to the nanometre (a report says 0.6, not 0.6000000000000001)."""
    return round(count * cfg.horizontal_scale_m, 9)


def _check_positive(cfg: TerrainConfig, *names: str) -> None:
    for name in names:
        value = getattr(cfg, name)
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value}")


def _check_range(cfg: TerrainConfig, low: str, high: str, zero_ok: bool = False) -> None:
    """`low <= high`, both finite and > 0 (>= 0 with `zero_ok`): difficulty then only makes it harder."""
    lo, hi = getattr(cfg, low), getattr(cfg, high)
    if not (np.isfinite(lo) and np.isfinite(hi) and (lo >= 0 if zero_ok else lo > 0) and lo <= hi):
        bound = "0 <=" if zero_ok else "0 <"
        raise ValueError(f"{low} ({lo}) and {high} ({hi}) must be finite with {bound} {low} <= {high}")


def _sides(n: int, half: int) -> tuple[np.ndarray, np.ndarray]:
    """Each of `n` vertices along x: how many vertices it lies past the platform's edge on its side
    (negative under the platform, half-width `half` around vertex n // 2), and how many before the
    tile's edge vertex on that side (0 at the edge)."""
    i = np.arange(n)
    c = n // 2
    return np.abs(i - c) - half - 1, np.where(i >= c, n - 1 - i, i)


def _mirrored(n: int, half: int, period: int) -> tuple[np.ndarray, np.ndarray]:
    """(phase, whole) of `n` vertices in a pattern repeating every `period` vertices outward from both
    edges of the platform, so +x and -x mirror: the vertex's place in its period (0 first, next to
    the platform side), and whether that period ends before the tile's edge vertex (False under the
    platform)."""
    past, to_edge = _sides(n, half)
    phase = np.maximum(past, 0) % period
    return phase, (past >= 0) & (phase + to_edge >= period)


def _lattice(n: int, first: int, period: int) -> tuple[np.ndarray, np.ndarray]:
    """(phase, whole) of `n` vertices in a pattern repeating every `period` vertices from vertex `first`,
    both ways: the vertex's place in its period, and whether that period lies whole inside vertices
    1 .. n - 2 (short of the tile's edge vertices)."""
    i = np.arange(n)
    phase = (i - first) % period
    start = i - phase
    return phase, (start >= 1) & (start + period <= n - 1)


def stone_side_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Side of the stepping stones' flat tops as built: the difficulty's side (shrinking linearly from
    `stone_max_side_m` to `stone_min_side_m`), rounded to whole vertex spacings."""
    side = _lerp(cfg.stone_max_side_m, cfg.stone_min_side_m, _check_difficulty(difficulty))
    return _spacings_m(_top_vertices(side, cfg) - 1, cfg)


def stone_gap_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Width of the pits between stepping stones as built (growing from `stone_min_gap_m` to
    `stone_max_gap_m`), rounded to whole vertex spacings, at least 2."""
    gap = _lerp(cfg.stone_min_gap_m, cfg.stone_max_gap_m, _check_difficulty(difficulty))
    return _spacings_m(_opening_vertices(gap, cfg) + 1, cfg)


def beam_width_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Width of the balance beams' flat tops as built (shrinking from `beam_max_width_m` to
    `beam_min_width_m`), rounded to whole vertex spacings."""
    width = _lerp(cfg.beam_max_width_m, cfg.beam_min_width_m, _check_difficulty(difficulty))
    return _spacings_m(_top_vertices(width, cfg) - 1, cfg)


def gap_width_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Width of the transverse gaps as built (growing from `gap_min_width_m` to `gap_max_width_m`),
    rounded to whole vertex spacings, at least 2."""
    width = _lerp(cfg.gap_min_width_m, cfg.gap_max_width_m, _check_difficulty(difficulty))
    return _spacings_m(_opening_vertices(width, cfg) + 1, cfg)


def hurdle_height_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Bar height, rounded to the vertical scale (every bar's top exactly level)."""
    h = _lerp(cfg.hurdle_min_height_m, cfg.hurdle_max_height_m, _check_difficulty(difficulty))
    return _quantised_m(h, cfg)


def high_step_height_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Height of the step up onto the plateau, rounded to the vertical scale."""
    h = _lerp(cfg.high_step_min_height_m, cfg.high_step_max_height_m, _check_difficulty(difficulty))
    return _quantised_m(h, cfg)


def pit_depth_m(difficulty: float, cfg: TerrainConfig) -> float:
    """Depth of the pits below the solid tops at a difficulty: `gap_depth_m`, or rising to it from
    `gap_min_depth_m` when that is set (> 0), rounded to the vertical scale."""
    _check_positive(cfg, "gap_depth_m")
    depth = cfg.gap_depth_m
    if cfg.gap_min_depth_m != 0.0:
        _check_range(cfg, "gap_min_depth_m", "gap_depth_m")
        depth = _lerp(cfg.gap_min_depth_m, cfg.gap_depth_m, _check_difficulty(difficulty))
    return _quantised_m(depth, cfg)


def stepping_stones(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Square stones on a regular grid over pits: stone side `stone_side_m` and gap `stone_gap_m` (the
    stones shrink and the gaps widen with difficulty), each stone's top raised or sunk by a height
    uniform in +-`stone_height_noise_m`.

    The grid is fixed by the tile's shape and the difficulty, the noise by the rng. Along x a gap
    starts right past the platform's +x edge (a walk along +x meets gap, stone, gap, ...; the grid
    goes on under and past the platform, so a walk along -x may meet a part stone or a part gap
    first, never a wider gap). Along y a gap runs on the centre line, so a robot walking it has a row
    of stones under each side's feet. Stones that the tile's edge would cut merge into the solid
    ground at 0 along the edge.
    """
    shape = _shape(cells)
    nx, ny = shape
    _check_range(cfg, "stone_min_side_m", "stone_max_side_m")
    _check_range(cfg, "stone_min_gap_m", "stone_max_gap_m")
    depth = -pit_depth_m(difficulty, cfg)
    noise = cfg.stone_height_noise_m
    shallowest = cfg.gap_min_depth_m or cfg.gap_depth_m
    if not (np.isfinite(noise) and 0 <= noise < shallowest):
        raise ValueError(
            f"stone_height_noise_m must be in [0, the shallowest pit's {shallowest:g} m), got {noise}"
        )
    gap = _opening_vertices(stone_gap_m(difficulty, cfg), cfg)
    period = _top_vertices(stone_side_m(difficulty, cfg), cfg) + gap
    x0 = nx // 2 + platform_half_cells(shape, cfg) + 1
    y0 = ny // 2 - gap // 2
    phase_x, whole_x = _lattice(nx, x0, period)
    phase_y, whole_y = _lattice(ny, y0, period)
    inside = whole_x[:, None] & whole_y[None, :]
    pit = inside & ((phase_x < gap)[:, None] | (phase_y < gap)[None, :])
    stone_x = (np.arange(nx) - x0) // period
    stone_y = (np.arange(ny) - y0) // period
    stone_x, stone_y = stone_x - stone_x.min(), stone_y - stone_y.min()
    unit = rng.uniform(-1.0, 1.0, size=(stone_x.max() + 1, stone_y.max() + 1))
    tops = np.where(inside, noise * unit[stone_x][:, stone_y], 0.0)
    heights = _quantise(np.where(pit, depth, tops), cfg)
    heights[platform_mask(shape, cfg)] = 0.0
    return heights


def balance_beams(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Beams along x, `beam_width_m` wide (narrowing with difficulty), over pits: one on the tile's
    centre line (off it by half a spacing when its vertex count is even), more every
    `beam_spacing_m` across, as many as fit whole. They run the tile's whole length, so on a track
    each joins the next tile's beam (which may be narrower)."""
    shape = _shape(cells)
    _, ny = shape
    _check_range(cfg, "beam_min_width_m", "beam_max_width_m")
    _check_positive(cfg, "beam_spacing_m")
    if cfg.beam_spacing_m <= cfg.beam_max_width_m:
        raise ValueError(
            f"beam_spacing_m ({cfg.beam_spacing_m}) must exceed beam_max_width_m ({cfg.beam_max_width_m})"
        )
    depth = -pit_depth_m(difficulty, cfg)
    width = _top_vertices(beam_width_m(difficulty, cfg), cfg)
    spacing = _cells_of(cfg.beam_spacing_m, cfg)
    iy = np.arange(ny)
    phase = (iy - (ny // 2 - width // 2)) % spacing
    start = iy - phase
    beam = (phase < width) & (start >= 0) & (start + width <= ny)
    heights = np.broadcast_to(np.where(beam, 0.0, depth)[None, :], shape).copy()
    heights[platform_mask(shape, cfg)] = 0.0
    return heights


def gaps(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Solid ground crossed by pits along y, `gap_width_m` wide (widening with difficulty), with solid
    strips `gap_spacing_m` long between them: outward from each edge of the platform, gap, strip,
    gap, strip, ... (a walk along +x or -x lands on a strip after every gap)."""
    shape = _shape(cells)
    nx, _ = shape
    _check_range(cfg, "gap_min_width_m", "gap_max_width_m")
    _check_positive(cfg, "gap_spacing_m")
    depth = -pit_depth_m(difficulty, cfg)
    gap = _opening_vertices(gap_width_m(difficulty, cfg), cfg)
    phase, whole = _mirrored(nx, platform_half_cells(shape, cfg), gap + _top_vertices(cfg.gap_spacing_m, cfg))
    pit = whole & (phase < gap)
    return np.broadcast_to(np.where(pit, depth, 0.0)[:, None], shape).copy()


def hurdles(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """Flat ground with bars along y, `hurdle_height_m` high (rising with difficulty) with a flat top
    `hurdle_thickness_m` long: outward from each edge of the platform a run-up, then a bar, every
    `hurdle_spacing_m` (bar to bar)."""
    shape = _shape(cells)
    nx, _ = shape
    _check_range(cfg, "hurdle_min_height_m", "hurdle_max_height_m", zero_ok=True)
    _check_positive(cfg, "hurdle_spacing_m")
    if not (np.isfinite(cfg.hurdle_thickness_m) and cfg.hurdle_thickness_m >= 0):
        raise ValueError(f"hurdle_thickness_m must be a finite number >= 0, got {cfg.hurdle_thickness_m}")
    bar = _top_vertices(cfg.hurdle_thickness_m, cfg)
    period = _cells_of(cfg.hurdle_spacing_m, cfg)
    if bar >= period:
        raise ValueError(
            f"hurdle_spacing_m ({cfg.hurdle_spacing_m}) must leave room for a run-up between bars "
            f"{cfg.hurdle_thickness_m} m thick"
        )
    phase, whole = _mirrored(nx, platform_half_cells(shape, cfg), period)
    on_bar = whole & (phase >= period - bar)
    return np.broadcast_to(np.where(on_bar, hurdle_height_m(difficulty, cfg), 0.0)[:, None], shape).copy()


def high_steps(
    difficulty: float, rng: np.random.Generator, cells: int | tuple[int, int], cfg: TerrainConfig
) -> np.ndarray:
    """A plateau along y on each side of the platform, `high_step_height_m` high (rising with
    difficulty) with a flat top `high_step_depth_m` long: a walk along +x or -x steps up onto it and
    down off it, like one large stair each way. It is centred between the platform and the tile's
    edge, shortened where that leaves less than one flat vertex on either side of it."""
    shape = _shape(cells)
    nx, _ = shape
    _check_range(cfg, "high_step_min_height_m", "high_step_max_height_m", zero_ok=True)
    _check_positive(cfg, "high_step_depth_m")
    past, to_edge = _sides(nx, platform_half_cells(shape, cfg))
    room = past + to_edge  # vertices from the platform's edge to the tile's edge vertex (excluded)
    depth = np.minimum(_top_vertices(cfg.high_step_depth_m, cfg), room - 2)
    start = (room - depth) // 2
    plateau = (depth >= 1) & (past >= start) & (past < start + depth)
    return np.broadcast_to(np.where(plateau, high_step_height_m(difficulty, cfg), 0.0)[:, None], shape).copy()


PIT_TYPES = frozenset({"stepping_stones", "balance_beams", "gaps"})
"""The types with pits `pit_depth_m` deep: their solid ground is at 0 (stone tops within
+-`stone_height_noise_m`), nothing else of them lower."""

TILE_FUNCTIONS: dict[str, TileFn] = {
    "flat": flat,
    "rough": rough,
    "slope_up": slope_up,
    "slope_down": slope_down,
    "stairs_up": stairs_up,
    "stairs_down": stairs_down,
    "blocks": blocks,
    "stepping_stones": stepping_stones,
    "balance_beams": balance_beams,
    "gaps": gaps,
    "hurdles": hurdles,
    "high_steps": high_steps,
}
"""Terrain type name -> its tile function."""
