# The rough tile grid weighted towards stairs, for a blind biped (velocity_rough_g1_legs): 10
# difficulty levels, pyramid stairs up and down with steps of 5 cm (difficulty 0) to 20 cm
# (difficulty 1), 30 cm treads, plus rough ground and flat tiles; the game-style curriculum as in
# rough.yaml. Everything else: TerrainConfig's defaults (legged_rl/terrain/config.py).
name: stairs
kind: grid
tile_size_m: 8.0
num_levels: 10
num_tiles_per_level: 10
proportions:
  flat: 0.1
  rough: 0.2
  slope_up: 0.0
  slope_down: 0.0
  stairs_up: 0.35
  stairs_down: 0.35
  blocks: 0.0
curriculum: true
max_init_level: 3
