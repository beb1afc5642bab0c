"""AMP (adversarial motion priors): velocity locomotion paid for looking like motion clips.

`amp_task.AMPTask` is the env: the velocity task plus key-body sensors and the `amp` observation
group a discriminator reads as (s, s'); `expert` computes the same group from clips. The
discriminator and its training are an algorithm (`legged_rl.algos.amp`).
"""
