"""Loss terms of FB (Touati & Ollivier 2021, "Learning one representation to optimize all rewards")
and FB-CPR (Meta Motivo, arXiv 2504.11054; BFM-Zero, arXiv 2511.04131), as pure functions on tensors.

Conventions: ensembles lead with their member dimension E; within a batch of N transitions, row i of
a successor-measure matrix is transition i and column j is the goal s+_j = next_obs_j.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
import torch.nn.functional as F


class FBLossTerms(NamedTuple):
    total: torch.Tensor
    offdiag: torch.Tensor
    """1/2 mean over off-diagonal entries of (M - gamma Mbar)^2, summed over members."""
    diag: torch.Tensor
    """-mean over diagonal entries of (M - gamma Mbar), summed over members."""


def _offdiag_mean(x: torch.Tensor) -> torch.Tensor:
    """Mean of the off-diagonal entries of the last two (square) dimensions, per leading index."""
    n = x.shape[-1]
    return (x.sum((-2, -1)) - torch.diagonal(x, dim1=-2, dim2=-1).sum(-1)) / (n * (n - 1))


def fb_loss(m: torch.Tensor, m_target: torch.Tensor, gamma: float, not_done: torch.Tensor) -> FBLossTerms:
    """The FB temporal-difference loss on M = F(s, a, z) B(s+)^T.

    m: (E, N, N) or (N, N); m_target: Mbar = F_target(s', a', z) B_target(s+)^T, already reduced over
    the target ensemble, (N, N); not_done: (N,) 1 - terminated, which masks a terminated transition's
    bootstrap row. Per member: 1/2 mean_offdiag((M - gamma Mbar)^2) - mean_diag(M - gamma Mbar), summed.

    The measure Bellman equation M = P + gamma P pi M, with P's density on the diagonal (s+ = s'),
    gives this loss up to a constant; the diagonal's -gamma Mbar term carries no gradient (Mbar is a
    target), so the gradients equal Touati & Ollivier's form with -mean_diag(M).
    """
    diff = m - gamma * not_done.unsqueeze(-1) * m_target
    offdiag = 0.5 * _offdiag_mean(diff.pow(2))
    diag = -torch.diagonal(diff, dim1=-2, dim2=-1).mean(-1)
    offdiag, diag = offdiag.sum(), diag.sum()
    return FBLossTerms(offdiag + diag, offdiag, diag)


def orthonormality_loss(b: torch.Tensor) -> torch.Tensor:
    """B's orthonormality loss on Cov = B B^T over a batch b (N, d): 1/2 mean_offdiag(Cov^2) -
    mean_diag(Cov); unweighted. With unit rows it is -1 at orthonormal rows (n <= d) and stationary
    there for norm-preserving moves; B's sqrt(d) normalisation makes the diagonal term a constant."""
    cov = b @ b.T
    return 0.5 * _offdiag_mean(cov.pow(2)) - torch.diagonal(cov).mean()


def pessimism(values: torch.Tensor, mode: str = "mean_std", k: float = 0.5) -> torch.Tensor:
    """Reduce an ensemble (E, ...) over its first dimension: "mean_std" mean - k * std (population
    std: |Q1 - Q2| / 2 for two members), "min", or "mean"."""
    if mode == "mean_std":
        # Two members: |Q1 - Q2| / 2 directly, whose gradient stays finite where they agree.
        spread = (values[0] - values[1]).abs() / 2 if len(values) == 2 else values.std(0, correction=0)
        return values.mean(0) - k * spread
    if mode == "min":
        return values.min(0).values
    if mode == "mean":
        return values.mean(0)
    raise ValueError(f"unknown ensemble pessimism {mode!r}; use mean_std, min or mean")


def actor_q(f: torch.Tensor, z: torch.Tensor, mode: str = "mean_std", k: float = 0.5) -> torch.Tensor:
    """The FB actor's value Q = F(s, a, z) . z per member (f: (E, N, d), z: (N, d)), reduced by
    `pessimism`: (N,)."""
    return pessimism(torch.einsum("end,nd->en", f, z), mode, k)


def discriminator_loss(expert_logits: torch.Tensor, policy_logits: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy of D = sigmoid(logit): -E_expert log D - E_policy log(1 - D)."""
    return F.softplus(-expert_logits).mean() + F.softplus(policy_logits).mean()


def gradient_penalty(logit_fn: Callable[..., torch.Tensor], *inputs: torch.Tensor) -> torch.Tensor:
    """Zero-centred gradient penalty E ||d logit / d inputs||^2 (all inputs together) at the given
    points; differentiable (create_graph) so it trains the discriminator."""
    inputs = tuple(x.detach().requires_grad_(True) for x in inputs)
    logits = logit_fn(*inputs)
    grads = torch.autograd.grad(logits.sum(), inputs, create_graph=True)
    return sum(g.pow(2).sum(-1) for g in grads).mean()


def interpolate(a: torch.Tensor, b: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """a + alpha (b - a) row by row (alpha: (N,)), the points where the gradient penalty is taken."""
    return a + alpha.unsqueeze(-1) * (b - a)


def td_critic_loss(
    q: torch.Tensor, reward: torch.Tensor, next_q: torch.Tensor, not_done: torch.Tensor, gamma: float
) -> torch.Tensor:
    """TD loss of an ensemble critic q (E, N) against r + gamma * not_done * next_q (next_q from the
    target ensemble, already reduced, (N,)): mean squared error per member, summed."""
    target = (reward + gamma * not_done * next_q).detach()
    return (q - target).pow(2).mean(-1).sum()
