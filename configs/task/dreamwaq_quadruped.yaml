defaults:
  - velocity_schema
  - velocity_rough_quadruped
  - override /algo@_global_.algo: dreamwaq
  - _self_

# DreamWaq on the rough quadruped task: the policy reads the last 5 frames of its (blind,
# deployable) observation through the context estimator, which learns the base velocity from the
# simulator's truth. The critic is the rough task's privileged one (true velocity, height scan, ...).
name: dreamwaq_quadruped
entry_point: tasks.locomotion.velocity:VelocityTask
description: DreamWaq - blind quadruped over rough terrain with a β-VAE velocity/context estimator on a 5-frame history
observations:
  policy:
    history_length: 5
  estimator_target:
    terms:
      - {name: base_lin_vel, scale: 1.0}
