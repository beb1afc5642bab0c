# PPO fine-tuning of a distilled student (legged_rl.algos.ppo_bc): teacher-student's last stage.
#   legged-rl train task=<the student's task> algo=ppo_bc teacher_run=<teacher run> init_from=<student run>
# The actor starts as the student; a behaviour-cloning term toward the frozen teacher, weight 1.0
# annealed linearly to 0 over 500 updates, holds it near the teacher while the fresh critic learns.
defaults:
  - ppo
  - _self_

name: ppo_bc
bc_weight: 1.0
bc_anneal_iterations: 500
# Less exploration than PPO from scratch (1.0): the student already acts well, and a wide noise would
# first undo that. DAgger's student collected with 0.1.
init_noise_std: 0.3
