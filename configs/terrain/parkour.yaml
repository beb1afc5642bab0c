# PIE's terrain for a small quadruped (issue 25): the sparse grid's transverse gaps (5 cm to 40 cm),
# hurdles (2 cm to 20 cm) and high steps (a plateau 5 cm to 30 cm up), with a flat tile; the
# stepping stones and beams are the attention task's. Everything else as sparse.yaml.
defaults:
  - sparse
  - _self_
name: parkour
proportions:
  flat: 0.1
  stepping_stones: 0.0
  balance_beams: 0.0
  gaps: 0.4
  hurdles: 0.2
  high_steps: 0.3
