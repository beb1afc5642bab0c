defaults:
  - train_schema
  - task: velocity_flat_tiny_quad
  - robot: tiny_quad
  - algo: ppo
  - backend: native
  - _self_
