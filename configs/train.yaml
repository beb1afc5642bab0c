defaults:
  - train_schema
  - robot: tiny_quad
  - task: velocity_flat_tiny_quad
  - algo: ppo
  - backend: native
  - _self_
