"""Attention-based map encoding: proprioception attends over the elevation map's points.

He et al., "Attention-based map encoding for learning generalized legged locomotion", Science
Robotics 2025 (arXiv 2506.09588). Every map point is a token: features of a small shape-preserving
CNN over the map (its height and mask channels, padded so each output cell stays over its point)
beside the point's own coordinates (x, y in the base's yaw frame, and the height it reads). A
proprioception embedding is the query; multi-head attention (64-dim, 16 heads in the paper, which
reports that fewer heads fail) gives one attended feature, and the policy head reads it beside the
proprioception. The weights (averaged over heads, one per point, summing to 1) say where the policy
looks.

The actor reads the flat policy group, whose last `channels × H × W` values are the map terms
(`height_map`, then `height_map_mask`, each H × W row by row: `legged_rl/terms/height_map.py`); the
rest is proprioception. The observation normaliser runs over all of it first, as for an MLP.
"""

from __future__ import annotations

import copy

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, HiddenState
from tensordict import TensorDict


class SingleQueryAttention(nn.Module):
    """Multi-head attention of one query over P tokens, with `nn.MultiheadAttention`'s parameters
    and result, computed in O(P·E·heads) instead of O(P·E²).

    With one query the keys need not be formed: head h's logits q_h·(W_k,h t_p + b_k,h) are t_p·u_h
    plus a constant, u_h = W_k,hᵀ q_h (the constant cancels in the softmax); and its output
    Σ_p a_hp (W_v,h t_p + b_v,h) is W_v,h (Σ_p a_hp t_p) + b_v,h, since the weights sum to 1. With the
    stock module and a last 3 x 3 layer, the map encoder was 3.0x slower than with this one and the
    1 x 1 layer (forward and backward over 384 maps of 425 points, timed side by side on the 2-core
    VM: docs/perception.md).
    """

    def __init__(self, embed_dim: int, num_heads: int) -> None:
        super().__init__()
        self.embed_dim, self.num_heads, self.head_dim = embed_dim, num_heads, embed_dim // num_heads
        self.in_proj_weight = nn.Parameter(torch.empty(3 * embed_dim, embed_dim))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * embed_dim))
        self.out_proj = nn.Linear(embed_dim, embed_dim)
        nn.init.xavier_uniform_(self.in_proj_weight)  # nn.MultiheadAttention's initialisation
        nn.init.zeros_(self.out_proj.bias)

    def forward(
        self,
        query: torch.Tensor,
        tokens: torch.Tensor,
        token_map: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """query (N, E), tokens (N, P, E) -> (output (N, E), weights averaged over heads (N, P)).

        With `token_map` (A (E, S), c (E)) the tokens come narrower, (N, P, S), and stand for
        A s + c: the logits are s·(Aᵀ u_h) (c·u_h cancels) and the pooled token A (Σ_p a_hp s_p) + c,
        so the E-wide tokens are never formed (the map encoder's last 1 x 1 layer is such an A).
        """
        e, h, d = self.embed_dim, self.num_heads, self.head_dim
        w_q, w_k, w_v = self.in_proj_weight.split(e)
        b_q, _, b_v = self.in_proj_bias.split(e)
        q = (query @ w_q.T + b_q).reshape(-1, h, d) / d**0.5  # (N, h, d)
        u = torch.einsum("nhd,hde->nhe", q, w_k.reshape(h, d, e))  # (N, h, E)
        if token_map is not None:
            u = u @ token_map[0]  # (N, h, S)
        weights = torch.softmax(torch.einsum("nps,nhs->nhp", tokens, u), dim=-1)  # (N, h, P)
        pooled = torch.einsum("nhp,nps->nhs", weights, tokens)  # (N, h, S)
        if token_map is not None:
            pooled = pooled @ token_map[0].T + token_map[1]  # (N, h, E)
        heads = torch.einsum("nhe,hde->nhd", pooled, w_v.reshape(h, d, e)) + b_v.reshape(h, d)
        return self.out_proj(heads.reshape(-1, e)), weights.mean(dim=1)


class MapAttentionEncoder(nn.Module):
    """(proprioception (N, D), map (N, C·H·W)) -> (attended feature (N, E), weights (N, H·W))."""

    def __init__(
        self,
        proprio_dim: int,
        points_xy: torch.Tensor,
        shape: tuple[int, int],
        channels: int = 2,
        embed_dim: int = 64,
        num_heads: int = 16,
        cnn_channels: tuple[int, ...] | list[int] = (16,),
        query_hidden_dims: tuple[int, ...] | list[int] = (128,),
        activation: str = "elu",
    ) -> None:
        super().__init__()
        if embed_dim % num_heads:
            raise ValueError(f"embed_dim {embed_dim} is not a multiple of num_heads {num_heads}")
        self.shape, self.channels, self.embed_dim = tuple(shape), channels, embed_dim
        self.register_buffer("points_xy", points_xy.to(torch.float32).reshape(-1, 2))
        # 3 x 3 convolutions (padded: each output cell stays over its point), then a 1 x 1 one to the
        # token features: 7x cheaper than a last 3 x 3 layer at 64 features, for a smaller
        # neighbourhood (3 x 3 points with one hidden layer, where two 3 x 3 layers see 5 x 5).
        layers: list[nn.Module] = []
        width = channels
        for out in cnn_channels:
            layers += [nn.Conv2d(width, out, kernel_size=3, padding=1), nn.ELU()]
            width = out
        layers.append(nn.Conv2d(width, embed_dim - 3, kernel_size=1))  # 3: the point's x, y, height
        self.cnn = nn.Sequential(*layers)
        self.query = MLP(proprio_dim, embed_dim, query_hidden_dims, activation)
        self.attention = SingleQueryAttention(embed_dim, num_heads)

    def tokens(self, map_flat: torch.Tensor) -> torch.Tensor:
        """(N, H·W, E) one token per map point: CNN features, then x, y and the point's height."""
        hidden, xyz = self._hidden_and_xyz(map_flat)
        last = self.cnn[-1]
        features = hidden @ last.weight.flatten(1).T + last.bias
        return torch.cat([features, xyz], dim=-1)

    def forward(self, proprio: torch.Tensor, map_flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        # The tokens are a linear map of [last hidden CNN layer, x, y, height] (the 1 x 1 layer, and
        # the identity on x, y, height): attention runs on those narrower vectors, the same result
        # (tested) for about a third of the encoder's update time (docs/perception.md).
        hidden, xyz = self._hidden_and_xyz(map_flat)
        last = self.cnn[-1]
        a = torch.block_diag(last.weight.flatten(1), torch.eye(3, dtype=hidden.dtype, device=hidden.device))
        c = torch.cat([last.bias, last.bias.new_zeros(3)])
        return self.attention(self.query(proprio), torch.cat([hidden, xyz], dim=-1), (a, c))

    def _hidden_and_xyz(self, map_flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(N, P, the last hidden CNN layer's channels), (N, P, 3): each point's x, y and height."""
        n = map_flat.shape[0]
        grid = map_flat.reshape(n, self.channels, *self.shape)
        hidden = self.cnn[:-1](grid).flatten(2).transpose(1, 2)
        xyz = torch.cat([self.points_xy.expand(n, -1, -1), grid[:, 0].reshape(n, -1, 1)], dim=-1)
        return hidden, xyz


class AttentionMapActor(MLPModel):
    """An rsl-rl `MLPModel` whose head reads [proprioception, the map's attended feature]."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        map_points: list[list[float]],
        map_shape: list[int],
        map_channels: int = 2,
        embed_dim: int = 64,
        num_heads: int = 16,
        cnn_channels: tuple[int, ...] | list[int] = (16,),
        query_hidden_dims: tuple[int, ...] | list[int] = (128,),
        **mlp_kwargs,
    ) -> None:
        h, w = map_shape
        self.map_size, self.embed_dim = map_channels * h * w, embed_dim  # read by _get_latent_dim
        super().__init__(obs, obs_groups, obs_set, output_dim, **mlp_kwargs)
        self.proprio_dim = self.obs_dim - self.map_size
        if self.proprio_dim < 1 or len(map_points) != h * w:
            raise ValueError(
                f"an input of {self.obs_dim} holds no {map_channels} x {h} x {w} map after proprioception"
                f" ({len(map_points)} points)"
            )
        self.encoder = MapAttentionEncoder(
            self.proprio_dim,
            torch.tensor(map_points),
            (h, w),
            map_channels,
            embed_dim,
            num_heads,
            cnn_channels,
            query_hidden_dims,
            mlp_kwargs.get("activation", "elu"),
        )
        self.attention_weights: torch.Tensor | None = None
        """(N, H·W) the weights of the last forward pass (for drawing where the policy looks)."""

    def _get_latent_dim(self) -> int:
        return self.obs_dim - self.map_size + self.embed_dim

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        x = super().get_latent(obs, masks, hidden_state)  # normalised
        proprio, map_flat = x[:, : self.proprio_dim], x[:, self.proprio_dim :]
        feature, weights = self.encoder(proprio, map_flat)
        self.attention_weights = weights.detach()  # for drawing, not for the update's graph
        return torch.cat([proprio, feature], dim=-1)

    def as_onnx(self, verbose: bool) -> nn.Module:
        return _OnnxAttentionMap(self)


class _OnnxAttentionMap(nn.Module):
    """The flat observation in; the mean action out, and the weights over the map points (the
    contract's `diagnostics`: the eval video draws them)."""

    is_recurrent = False
    input_names = ["obs"]
    output_names = ["actions", "map_attention"]
    diagnostics = {"map_attention": "map_attention"}

    def __init__(self, model: AttentionMapActor) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.encoder = copy.deepcopy(model.encoder)
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = model.distribution.as_deterministic_output_module()
        self.proprio_dim, self.input_size = model.proprio_dim, model.obs_dim

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.obs_normalizer(x)
        proprio = x[:, : self.proprio_dim]
        feature, weights = self.encoder(proprio, x[:, self.proprio_dim :])
        return self.deterministic_output(self.mlp(torch.cat([proprio, feature], dim=-1))), weights

    def get_dummy_inputs(self) -> tuple[torch.Tensor]:
        return (torch.zeros(1, self.input_size),)
