"""Settings of AMP: PPO's (`AlgoConfig`) plus the discriminator's.

The losses' weights follow AMP (Peng et al. 2021, arXiv 2104.02180: least-squares loss, gradient
penalty 10 on expert samples, logit regularisation 0.05, weight decay 5e-4) and the learning rate a
public G1 AMP recipe uses (legged_lab: 1e-4). The sizes are ours, for 2 CPU cores: legged_lab's
[1024, 512] discriminator with 4096-sample batches would cost about 10 s per iteration there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from legged_rl.config import AlgoConfig


@dataclass
class DiscriminatorConfig:
    hidden_dims: list[int] = field(default_factory=lambda: [512, 256])
    learning_rate: float = 1.0e-4
    weight_decay: float = 5.0e-4
    """Weight of the hidden layers' squared weights in the loss (AMP's weight decay)."""
    logit_regularization: float = 0.05
    """Weight of the squared weights of the output layer."""
    gradient_penalty: float = 10.0
    """w_gp of (w_gp / 2) E_expert ||∇ D||² on the normalised input."""
    batch_size: int = 1024
    """Expert and policy transitions per discriminator step (each)."""
    steps_per_update: int = 0
    """Discriminator steps per PPO update; 0: one per PPO minibatch step (epochs × minibatches)."""
    replay_size: int = 200_000
    """Policy transitions kept (the latest); a step's policy batch is drawn from them."""


@dataclass
class AMPAlgoConfig(AlgoConfig):
    """PPO with a style reward: r = task_weight · r_task + style_weight · dt · r_style, with
    r_style = max(0, 1 - 0.25 (D - 1)²) in [0, 1] (AMP's least-squares reward)."""

    name: str = "amp"
    actor_hidden_dims: list[int] = field(default_factory=lambda: [128, 64, 32])
    critic_hidden_dims: list[int] = field(default_factory=lambda: [128, 64, 32])
    task_weight: float = 1.0
    style_weight: float = 2.0
    """Per second, like the task's reward weights (the env pays each term times the control dt)."""
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
