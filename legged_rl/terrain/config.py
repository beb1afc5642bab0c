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
