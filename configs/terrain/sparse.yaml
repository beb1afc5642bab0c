# Sparse terrain for a small quadruped: a height-field grid of 10 difficulty levels (rows along +x,
# difficulty 0 to 1) x 10 tiles of 6 m (columns along +y) mixing everything a foot must be placed
# on: stepping stones (50 cm stones, 5 cm gaps at difficulty 0 to 12.5 cm stones, 17.5 cm gaps at
# 1), balance beams along x (60 cm to 15 cm wide), transverse gaps (5 cm to 40 cm, 60 cm solid
# strips between), hurdles (bars 2 cm to 20 cm high, 70 cm apart) and high steps (a plateau 5 cm to
# 30 cm up), plus a flat tile. Pits are 1 m deep: a foot that misses is a fall. Gaps, hurdles and
# high steps lie across x, so only walks along x meet them. The 2.5 cm horizontal scale keeps the
# stones' and gaps' few centimetres true (the grid has 2560 x 2560 height samples with a 2 m flat
# border). A 2 m flat spawn platform at every tile centre; the game-style curriculum as in
# rough.yaml, starting on the four easiest levels. Everything else: TerrainConfig's defaults
# (legged_rl/terrain/config.py).
name: sparse
kind: grid
tile_size_m: 6.0
num_levels: 10
num_tiles_per_level: 10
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
  flat: 0.1
  stepping_stones: 0.3
  balance_beams: 0.2
  gaps: 0.2
  hurdles: 0.1
  high_steps: 0.1
curriculum: true
max_init_level: 3
