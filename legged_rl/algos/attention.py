"""algo=ppo_attention: PPO whose actor encodes the elevation map by attention
(`legged_rl/models/attention_map.py`; He et al., Science Robotics 2025). The critic is PPO's MLP on
its own group, so it can read privileged terms (an asymmetric critic)."""

from __future__ import annotations

from dataclasses import dataclass, field

from legged_rl.config import AlgoConfig


@dataclass
class AttentionAlgoConfig(AlgoConfig):
    """PPO's settings plus the map encoder's."""

    name: str = "ppo_attention"
    embed_dim: int = 64
    """Width of each map token and of the attended feature (the paper's 64)."""
    num_heads: int = 16
    """Attention heads (the paper's 16; it reports that fewer fail)."""
    cnn_channels: list[int] = field(default_factory=lambda: [16])
    """Hidden channels of the shape-preserving CNN (3 x 3, padded) before the token features."""
    query_hidden_dims: list[int] = field(default_factory=lambda: [128])
    """Hidden layers of the MLP that embeds proprioception as the query."""

    def __post_init__(self) -> None:
        if self.embed_dim <= 3 or self.num_heads < 1 or self.embed_dim % self.num_heads:
            raise ValueError(
                f"algo.embed_dim ({self.embed_dim}) must exceed 3 and be a multiple of algo.num_heads"
                f" ({self.num_heads})"
            )
