# Stepping stones for a small quadruped: a height-field grid of 10 difficulty levels (rows along +x,
# difficulty 0 to 1) x 8 tiles of 6 m (columns along +y): 6 columns of square stones over 1 m deep
# pits, 2 flat. Stones shrink from 50 cm (difficulty 0) to 12.5 cm (difficulty 1) while the gaps
# between them widen from 5 cm to 17.5 cm; level 7 (difficulty 0.78) has 20 cm stones and 15 cm
# gaps. Each stone's top is raised or sunk by up to 2 cm. Sizes are whole multiples of the 2.5 cm
# horizontal scale (the default 0.1 m could not build a 12.5 cm stone or a 5 cm gap), so the grid
# has 2560 x 2080 height samples: a 2 m flat border instead of 5 m keeps it at that. A 2 m flat
# spawn platform at every tile centre; the game-style curriculum as in rough.yaml, starting on the
# three easiest levels. Everything else: TerrainConfig's defaults (legged_rl/terrain/config.py).
name: stepping_stones
kind: grid
tile_size_m: 6.0
num_levels: 10
num_tiles_per_level: 8
horizontal_scale_m: 0.025
border_m: 2.0
proportions:
  # The default grid's types are off (proportions merge with TerrainConfig's defaults).
  rough: 0.0
  slope_up: 0.0
  slope_down: 0.0
  stairs_up: 0.0
  stairs_down: 0.0
  blocks: 0.0
  flat: 0.25
  stepping_stones: 0.75
curriculum: true
max_init_level: 2
