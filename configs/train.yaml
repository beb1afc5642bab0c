defaults:
  - train_schema
  # Groups a task may override (its robot, its terrain) must come before the task.
  - robot: tiny_quad
  - terrain: flat
  - task: velocity_flat_tiny_quad
  - algo: ppo
  - backend: native
  - _self_
