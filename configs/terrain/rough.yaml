# A height-field grid replaces the scene's floor: 10 difficulty levels (rows along +x, difficulty 0
# to 1) x 10 tiles of 8 m (columns along +y, split among the types below), 0.1 m x 0.005 m cells, a
# flat spawn platform at every tile centre. The game-style curriculum moves an env one level up
# when it walked more than half a tile in an episode, one down when it walked less than half of
# what its commands asked. Everything else: TerrainConfig's defaults (legged_rl/terrain/config.py).
name: rough
kind: grid
tile_size_m: 8.0
num_levels: 10
num_tiles_per_level: 10
proportions:
  flat: 0.1
  rough: 0.2
  slope_up: 0.1
  slope_down: 0.1
  stairs_up: 0.2
  stairs_down: 0.15
  blocks: 0.15
curriculum: true
max_init_level: 5
