"""Torch networks beyond rsl-rl-lib's MLP: each is an rsl-rl `MLPModel` its runners can train."""
