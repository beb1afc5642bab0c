"""Terrain settings: which ground the robots stand on, how its tile grid is laid out, the curriculum.

`legged_rl.config.TrainConfig.terrain` holds one of these; `configs/terrain/*.yaml` fills it in.
Imports nothing but the standard library, so the sim2sim evaluator can read it without torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field


def _default_proportions() -> dict[str, float]:
    return {
        "flat": 0.1,
        "rough": 0.2,
        "slope_up": 0.1,
        "slope_down": 0.1,
        "stairs_up": 0.2,
        "stairs_down": 0.15,
        "blocks": 0.15,
    }


@dataclass
class TerrainConfig:
    """Ground for training and evaluation: the scene's plain floor, or a height-field tile grid."""

    name: str = "flat"
    kind: str = "flat"
    """`flat`: keep the scene's floor, add nothing; `grid`: a height-field grid of tiles replaces it."""
    tile_size_m: float = 8.0
    """Side of one square tile; its centre is a flat spawn platform."""
    num_levels: int = 10
    """Rows of tiles along +x; row i has difficulty i / (num_levels - 1), from 0 to 1."""
    num_tiles_per_level: int = 10
    """Columns of tiles along +y, split among the terrain types by `proportions`."""
    proportions: dict[str, float] = field(default_factory=_default_proportions)
    """Terrain type -> share of the columns (normalised; a type with share 0 is left out)."""
    horizontal_scale_m: float = 0.1
    """Spacing of the height samples (the height-field vertices)."""
    vertical_scale_m: float = 0.005
    """Heights are rounded to multiples of this, as a 16-bit height field would store them."""
    border_m: float = 5.0
    """Flat margin at height 0 around the tiles."""
    base_depth_m: float = 1.0
    """Thickness of the height field's solid base below its lowest point."""
    platform_size_m: float = 2.0
    """Side of the flat square at each tile's centre (slopes and stairs lead up or down to it)."""
    rough_min_amplitude_m: float = 0.02
    """Rough ground: peak-to-peak height of the random bumps at difficulty 0."""
    rough_max_amplitude_m: float = 0.1
    """Rough ground: peak-to-peak height of the random bumps at difficulty 1."""
    rough_feature_m: float = 0.2
    """Rough ground: spacing of the random samples, interpolated in between (the bump width)."""
    slope_min_rad: float = 0.0
    """Pyramid slopes: incline at difficulty 0."""
    slope_max_rad: float = 0.4
    """Pyramid slopes: incline at difficulty 1."""
    stair_min_height_m: float = 0.05
    """Pyramid stairs: step height at difficulty 0."""
    stair_max_height_m: float = 0.2
    """Pyramid stairs: step height at difficulty 1."""
    stair_depth_m: float = 0.3
    """Pyramid stairs: tread depth of each step."""
    block_min_height_m: float = 0.02
    """Blocks: largest block height above or below 0 at difficulty 0."""
    block_max_height_m: float = 0.2
    """Blocks: largest block height above or below 0 at difficulty 1."""
    block_size_m: float = 0.4
    """Blocks: side of each square block."""
    gap_depth_m: float = 1.0
    """Stepping stones, balance beams, gaps: depth of the pits below the solid tops (at 0). Over twice
    the Go1-class quadruped's 0.43 m leg: a foot that misses cannot reach a bottom to push off, so a
    miss is a fall (a track counts a body sunk into a pit as a step off, `legged_rl/eval/track.py`)."""
    gap_min_depth_m: float = 0.0
    """Those pits' depth at difficulty 0, deepening linearly to `gap_depth_m` at difficulty 1 (a
    curriculum that starts on cracks a foot can stumble into and climb out of); 0, the default, keeps
    every pit `gap_depth_m` deep. Tracks and courses of `legged-rl eval --track` build their own
    terrain: a training config's value does not reach them."""
    stone_max_side_m: float = 0.5
    """Stepping stones: side of the square stones' flat tops at difficulty 0 (wider than the
    Go1-class quadruped's 0.3 m stance: a stone holds both feet of a side, the gaps are cracks)."""
    stone_min_side_m: float = 0.125
    """Stepping stones: stone side at difficulty 1 (the 12 cm moonshot, a few foot diameters; with
    the gap range below, 20 cm stones and 15 cm gaps come at difficulty 0.8)."""
    stone_min_gap_m: float = 0.05
    """Stepping stones: width of the pits between stones at difficulty 0 (a crack a 4.4 cm foot still
    wedges into)."""
    stone_max_gap_m: float = 0.175
    """Stepping stones: pit width at difficulty 1 (stone + gap = 0.3 m, about one trotting stride)."""
    stone_height_noise_m: float = 0.02
    """Stepping stones: each stone's top is raised or sunk by a height uniform in +-this, whatever the
    difficulty (a policy cannot count on one level; well under a swing's 5-10 cm foot lift)."""
    beam_max_width_m: float = 0.6
    """Balance beams: width of the beams' flat tops at difficulty 0 (wider than the quadruped's
    0.3 m stance: it walks its normal gait)."""
    beam_min_width_m: float = 0.15
    """Balance beams: beam width at difficulty 1 (narrower than the stance: the feet must close in)."""
    beam_spacing_m: float = 1.0
    """Balance beams: distance between neighbouring parallel beams (one runs along the tile's centre
    line, others every this far across it), so a robot that leaves the platform sideways of the
    centre still meets one. Must exceed `beam_max_width_m` (pits between beams)."""
    gap_min_width_m: float = 0.05
    """Gaps: width of the transverse pits at difficulty 0 (a crack to step over)."""
    gap_max_width_m: float = 0.4
    """Gaps: pit width at difficulty 1 (longer than a walking stride: a leap)."""
    gap_spacing_m: float = 0.6
    """Gaps: length of the solid strips between two gaps, longer than the quadruped's 0.38 m from
    front to hind feet so it can land with all four feet on one strip."""
    hurdle_min_height_m: float = 0.02
    """Hurdles: bar height at difficulty 0 (a bump)."""
    hurdle_max_height_m: float = 0.2
    """Hurdles: bar height at difficulty 1 (below the quadruped's trunk underside, about 0.22 m up,
    so the trunk clears a bar that the feet step over)."""
    hurdle_thickness_m: float = 0.05
    """Hurdles: length of each bar's flat top along the walk (a thin bar, not a step to stand on)."""
    hurdle_spacing_m: float = 0.7
    """Hurdles: distance between neighbouring bars, leaving room for all four feet (0.38 m from front
    to hind) between two bars."""
    high_step_min_height_m: float = 0.05
    """High steps: step height at difficulty 0."""
    high_step_max_height_m: float = 0.3
    """High steps: step height at difficulty 1 (above the hardest stair's 0.2 m and the quadruped's
    trunk underside: it must climb, not step)."""
    high_step_depth_m: float = 1.0
    """High steps: length of the plateau's flat top along the walk, room for all four feet before
    the step down (shortened where a tile is too small to hold it)."""
    curriculum: bool = True
    """Move each env up or down the difficulty rows by how far it walked; off: random rows, fixed."""
    max_init_level: int = 5
    """With the curriculum, envs start on a row drawn uniformly from 0..max_init_level."""
    promote_fraction: float = 0.5
    """An env that walked further than this fraction of a tile in an episode moves one row up."""
    demote_fraction: float = 0.5
    """An env that walked less than this fraction of its commanded distance moves one row down."""
    seed: int = 0
    """Seed of the tiles' random content (bumps, blocks) and of the curriculum's draws."""
