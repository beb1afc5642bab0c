"""AMP's discriminator D(s, s') and its losses (Peng et al. 2021, arXiv 2104.02180, eqs. 7-8).

D regresses expert transitions to +1 and policy ones to -1 (least squares), so its score stays
bounded and the style reward max(0, 1 - 0.25 (D - 1)²) has a gradient everywhere the policy is.
Inputs are standardised by running statistics of both kinds of transition, and the gradient
penalty is taken on the standardised input, so its size does not depend on the features' units.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from legged_rl.algos.fb.losses import gradient_penalty
from legged_rl.algos.fb.networks import ObsNormalizer


class Discriminator(nn.Module):
    """(N, input_dim) transitions -> (N,) scores: ReLU layers, a linear head."""

    def __init__(self, input_dim: int, hidden_dims: list[int]) -> None:
        super().__init__()
        self.normalizer = ObsNormalizer(input_dim)
        layers: list[nn.Module] = []
        width = input_dim
        for hidden in hidden_dims:
            layers += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        self.trunk = nn.Sequential(*layers)
        self.head = nn.Linear(width, 1)

    def forward(self, transitions: torch.Tensor) -> torch.Tensor:
        return self.score_normalized(self.normalizer(transitions))

    def score_normalized(self, normalized: torch.Tensor) -> torch.Tensor:
        return self.head(self.trunk(normalized)).squeeze(-1)

    def hidden_weights(self) -> list[torch.Tensor]:
        return [m.weight for m in self.trunk if isinstance(m, nn.Linear)]


def least_squares_loss(expert_scores: torch.Tensor, policy_scores: torch.Tensor) -> torch.Tensor:
    """½ E_expert (D - 1)² + ½ E_policy (D + 1)²."""
    return 0.5 * (expert_scores - 1.0).pow(2).mean() + 0.5 * (policy_scores + 1.0).pow(2).mean()


def style_reward(scores: torch.Tensor) -> torch.Tensor:
    """max(0, 1 - 0.25 (D - 1)²): 1 at an expert-like score (+1), 0 at and below a policy-like one (-1)."""
    return torch.clamp(1.0 - 0.25 * (scores - 1.0).pow(2), min=0.0)


@dataclass
class LossTerms:
    total: torch.Tensor
    least_squares: torch.Tensor
    gradient_penalty: torch.Tensor
    expert_scores: torch.Tensor
    policy_scores: torch.Tensor


def discriminator_loss(
    disc: Discriminator,
    expert: torch.Tensor,
    policy: torch.Tensor,
    gradient_penalty_weight: float,
    logit_regularization: float,
    weight_decay: float,
) -> LossTerms:
    """The discriminator's objective on raw (un-normalised) batches of transitions:
    least squares + (w_gp / 2) E_expert ||∇ D||² + logit_reg ||W_head||² + weight_decay Σ ||W_hidden||²."""
    expert_n, policy_n = disc.normalizer(expert), disc.normalizer(policy)
    expert_scores = disc.score_normalized(expert_n)
    policy_scores = disc.score_normalized(policy_n)
    fit = least_squares_loss(expert_scores, policy_scores)
    penalty = gradient_penalty(disc.score_normalized, expert_n)
    total = (
        fit
        + 0.5 * gradient_penalty_weight * penalty
        + logit_regularization * disc.head.weight.pow(2).sum()
        + weight_decay * sum(w.pow(2).sum() for w in disc.hidden_weights())
    )
    return LossTerms(total, fit, penalty, expert_scores.detach(), policy_scores.detach())
