defaults:
  - train_schema
  # Groups a task may override (its robot, its terrain, its algorithm) must come before the task.
  - robot: tiny_quad
  - terrain: flat
  - algo: ppo
  - task: velocity_flat_tiny_quad
  - backend: native
  - _self_
