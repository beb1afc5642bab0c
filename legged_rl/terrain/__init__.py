"""Terrains: height-field tiles (flat, rough, slopes, stairs, blocks) laid out as a grid of
difficulty rows x type columns, sim2sim tracks of rising difficulty, and the game-style curriculum
that moves each env between difficulty rows. numpy + mujoco only (no torch)."""

from legged_rl.terrain.config import TerrainConfig
from legged_rl.terrain.curriculum import TerrainCurriculum
from legged_rl.terrain.grid import TerrainGrid, build_terrain, layout_columns
from legged_rl.terrain.tiles import TILE_FUNCTIONS

__all__ = [
    "TILE_FUNCTIONS",
    "TerrainConfig",
    "TerrainCurriculum",
    "TerrainGrid",
    "build_terrain",
    "layout_columns",
]
