"""AMP (Peng et al. 2021; Escontrela et al. 2022 for legged robots): rsl-rl-lib's PPO plus a
discriminator on state transitions (s, s') whose score pays a style reward next to the task's.

`config` holds the settings, `discriminator` the network and its losses, `replay` the recent policy
transitions, `ppo` the PPO extension that trains the discriminator and mixes the rewards; its runner
(which hands it the task's expert rows) is `legged_rl.train.AMPRunner`, beside PPO's.
"""
