"""Networks of FB and FB-CPR (Touati & Ollivier 2021; Meta Motivo, arXiv 2504.11054).

Every network takes raw observations: a shared `ObsNormalizer` submodule standardises them inside
`forward`, so callers (and an exported ONNX graph) never normalise by hand. Target copies share the
online normaliser (see `target_copy`). Forward passes are plain tensor ops, no Python control flow
on values, so they export to ONNX.
"""

from __future__ import annotations

import copy
import math

import torch
from torch import nn


class ObsNormalizer(nn.Module):
    """Running mean/variance standardisation, clipped to +-clip. Buffers only (no parameters), so
    Polyak averaging and optimisers never touch it."""

    def __init__(self, obs_dim: int, clip: float = 5.0, eps: float = 1.0e-5) -> None:
        super().__init__()
        self.clip, self.eps = clip, eps
        self.register_buffer("mean", torch.zeros(obs_dim))
        self.register_buffer("var", torch.ones(obs_dim))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge a batch (N, obs_dim) into the running statistics (Chan et al.'s parallel update,
        in float64 so long runs do not drift)."""
        n = x.shape[0]
        if n == 0:
            return
        x = x.double()
        batch_mean, batch_var = x.mean(0), x.var(0, unbiased=False)
        count = self.count.item()
        total = count + n
        mean, var = self.mean.double(), self.var.double()
        delta = batch_mean - mean
        m2 = var * count + batch_var * n + delta.pow(2) * (count * n / total)
        self.mean.copy_(mean + delta * (n / total))
        self.var.copy_(m2 / total)
        self.count.fill_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp((x - self.mean) / torch.sqrt(self.var + self.eps), -self.clip, self.clip)


def embedding(in_dim: int, width: int) -> nn.Sequential:
    """Linear -> LayerNorm -> tanh: a normalised, bounded first layer keeps inputs of different scales
    (observations, actions, z of norm sqrt(d)) comparable, as FB implementations do."""
    return nn.Sequential(nn.Linear(in_dim, width), nn.LayerNorm(width), nn.Tanh())


def mlp_tail(in_dim: int, hidden_dims: list[int], out_dim: int) -> nn.Sequential:
    """Linear -> ReLU layers and a linear head."""
    layers: list[nn.Module] = []
    for width in hidden_dims:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def mlp(in_dim: int, hidden_dims: list[int], out_dim: int) -> nn.Sequential:
    """An `embedding` of width hidden_dims[0], then `mlp_tail` over the remaining widths."""
    return nn.Sequential(
        embedding(in_dim, hidden_dims[0]), mlp_tail(hidden_dims[0], hidden_dims[1:], out_dim)
    )


def project_to_sphere(x: torch.Tensor) -> torch.Tensor:
    """Scale the last dimension to norm sqrt(d), the convention for B and z."""
    return math.sqrt(x.shape[-1]) * x / torch.sqrt(x.pow(2).sum(-1, keepdim=True) + 1.0e-12)


class BackwardNet(nn.Module):
    """B(s): observation -> z-space, normalised to norm sqrt(d)."""

    def __init__(self, normalizer: ObsNormalizer, obs_dim: int, z_dim: int, hidden_dims: list[int]) -> None:
        super().__init__()
        self.normalizer = normalizer
        self.net = mlp(obs_dim, hidden_dims, z_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return project_to_sphere(self.net(self.normalizer(obs)))


class _TwoStreamHead(nn.Module):
    """One ensemble member of F or the critic: (s, a) and (s, z) embedded separately, concatenated,
    then an MLP (the FB architecture of Touati & Ollivier: each embedding sees s with one input)."""

    def __init__(self, obs_dim: int, act_dim: int, z_dim: int, hidden_dims: list[int], out_dim: int) -> None:
        super().__init__()
        width = hidden_dims[0]
        self.embed_sa = embedding(obs_dim + act_dim, width)
        self.embed_sz = embedding(obs_dim + z_dim, width)
        self.head = mlp_tail(2 * width, hidden_dims[1:], out_dim)

    def forward(self, obs: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        sa = self.embed_sa(torch.cat([obs, action], -1))
        sz = self.embed_sz(torch.cat([obs, z], -1))
        return self.head(torch.cat([sa, sz], -1))


class _TwoStreamEnsemble(nn.Module):
    """Members of one (s, a, z) -> R^out head shape on the shared normaliser: (E, N, out)."""

    def __init__(
        self,
        normalizer: ObsNormalizer,
        obs_dim: int,
        act_dim: int,
        z_dim: int,
        hidden_dims: list[int],
        num_members: int = 2,
    ) -> None:
        super().__init__()
        self.normalizer = normalizer
        out_dim = self.out_dim(z_dim)
        self.members = nn.ModuleList(
            _TwoStreamHead(obs_dim, act_dim, z_dim, hidden_dims, out_dim) for _ in range(num_members)
        )

    @staticmethod
    def out_dim(z_dim: int) -> int:
        raise NotImplementedError

    def forward(self, obs: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        obs = self.normalizer(obs)
        return torch.stack([member(obs, action, z) for member in self.members])


class ForwardEnsemble(_TwoStreamEnsemble):
    """F(s, a, z) as an ensemble: returns (E, N, d)."""

    @staticmethod
    def out_dim(z_dim: int) -> int:
        return z_dim


class CriticEnsemble(_TwoStreamEnsemble):
    """FB-CPR's discriminator critic Q(s, a, z) as an ensemble: returns (E, N)."""

    @staticmethod
    def out_dim(z_dim: int) -> int:
        return 1

    def forward(self, obs: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return super().forward(obs, action, z).squeeze(-1)


class Actor(nn.Module):
    """pi(s, z): the tanh-bounded mean action in [-1, 1]; the std is fixed (see `sample`)."""

    def __init__(
        self, normalizer: ObsNormalizer, obs_dim: int, z_dim: int, act_dim: int, hidden_dims: list[int]
    ) -> None:
        super().__init__()
        self.normalizer = normalizer
        self.net = mlp(obs_dim + z_dim, hidden_dims, act_dim)

    def forward(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(torch.cat([self.normalizer(obs), z], -1)))


def truncated_normal(
    mean: torch.Tensor, std: float, clip: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """mean + clip(std * eps, +-clip), kept inside [-1, 1]: DrQ-v2's truncated normal. The clamp to
    [-1, 1] passes gradients straight through, so the actor loss still reaches actions at the bound."""
    noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
    action = mean + torch.clamp(std * noise, -clip, clip)
    return action + (torch.clamp(action, -1.0, 1.0) - action).detach()


class Discriminator(nn.Module):
    """FB-CPR's D(s, z), returned as a logit (N,): expert (s, z) pairs against policy ones."""

    def __init__(self, normalizer: ObsNormalizer, obs_dim: int, z_dim: int, hidden_dims: list[int]) -> None:
        super().__init__()
        self.normalizer = normalizer
        self.net = mlp(obs_dim + z_dim, hidden_dims, 1)

    def forward(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return self.logit_normalized(self.normalizer(obs), z)

    def logit_normalized(self, obs_normalized: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """The logit on already-normalised observations: the gradient penalty differentiates here,
        so its size does not depend on the raw observation scales."""
        return self.net(torch.cat([obs_normalized, z], -1)).squeeze(-1)


def target_copy(net: nn.Module) -> nn.Module:
    """A frozen copy of `net` for Polyak targets that shares (not copies) its normaliser."""
    shared = {id(m): m for m in net.modules() if isinstance(m, ObsNormalizer)}
    target = copy.deepcopy(net, memo=shared)
    target.requires_grad_(False)
    return target


@torch.no_grad()
def polyak_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """target <- (1 - tau) target + tau online, over parameters (the normaliser has none)."""
    for t, o in zip(target.parameters(), online.parameters(), strict=True):
        t.lerp_(o, tau)
