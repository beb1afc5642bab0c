"""DreamWaq's actor: a context estimator (β-VAE) over a proprioceptive history feeding the policy.

Nahrendra et al., "DreamWaQ", ICRA 2023 (arXiv 2301.10602). The encoder reads the last H frames of
the policy observation and outputs an explicit estimate v̂ (base linear velocity) and a latent z
(mean and log-variance, reparameterised). The policy MLP acts on [o_t, v̂, z]; a decoder
reconstructs o_{t+1} from [z, v̂] (that loss lives in `legged_rl.algos.dreamwaq`).

The estimates enter the policy detached: the encoder learns only from its own loss, PPO only moves
the policy head. The policy reads the latent's mean, not a sample: PPO recomputes log-probabilities
at update time, and a z drawn afresh there would make the importance ratio noise rather than a
policy change. Sampling (the reparameterisation) lives in the VAE loss, where the decoder reads it.
"""

from __future__ import annotations

import copy

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, HiddenState
from tensordict import TensorDict


class DreamWaqActor(MLPModel):
    """An rsl-rl `MLPModel` whose input group is the stacked history (N, H * frame), oldest first."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        history_length: int,
        estimate_group: str = "estimator_target",
        latent_dim: int = 16,
        encoder_hidden_dims: tuple[int, ...] | list[int] = (128, 64),
        decoder_hidden_dims: tuple[int, ...] | list[int] = (64, 128),
        **mlp_kwargs,
    ) -> None:
        # Read by _get_latent_dim while MLPModel builds the policy head.
        self.history_length, self.latent_dim = history_length, latent_dim
        self.estimate_group = estimate_group
        """The observation group the estimate is trained against (the simulator's truth)."""
        self.estimate_dim = obs[estimate_group].shape[-1]
        super().__init__(obs, obs_groups, obs_set, output_dim, **mlp_kwargs)
        if self.obs_dim % history_length:
            raise ValueError(f"input of {self.obs_dim} features is not {history_length} equal frames")
        activation = mlp_kwargs.get("activation", "elu")
        self.encoder = MLP(self.obs_dim, self.estimate_dim + 2 * latent_dim, encoder_hidden_dims, activation)
        self.decoder = MLP(self.estimate_dim + latent_dim, self.frame_dim, decoder_hidden_dims, activation)

    @property
    def history_group(self) -> str:
        return self.obs_groups[0]

    @property
    def frame_dim(self) -> int:
        return self.obs_dim // self.history_length

    def _get_latent_dim(self) -> int:
        return self.obs_dim // self.history_length + self.estimate_dim + self.latent_dim

    def encode(self, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(v̂, μ, log σ²) of the latent for a batch of histories."""
        return self._encode(super().get_latent(obs))

    def _encode(self, history: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        out = self.encoder(history)
        estimate, mean, log_var = torch.split(out, [self.estimate_dim, self.latent_dim, self.latent_dim], -1)
        return estimate, mean, log_var.clamp(-10.0, 10.0)

    def decode(self, estimate: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """The predicted next frame ô_{t+1} from [v̂, z]."""
        return self.decoder(torch.cat([estimate, latent], dim=-1))

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        history = super().get_latent(obs, masks, hidden_state)  # normalised
        estimate, mean, _ = self._encode(history)
        current = history[:, -self.frame_dim :]
        return torch.cat([current, estimate.detach(), mean.detach()], dim=-1)

    def as_onnx(self, verbose: bool) -> nn.Module:
        return _OnnxDreamWaq(self)


class _OnnxDreamWaq(nn.Module):
    """History in; the mean action and the explicit estimate out (the evaluator scores the estimate)."""

    is_recurrent = False
    input_names = ["obs"]
    output_names = ["actions", "estimate"]

    def __init__(self, model: DreamWaqActor) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.encoder = copy.deepcopy(model.encoder)
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = model.distribution.as_deterministic_output_module()
        self.sizes = [model.estimate_dim, model.latent_dim, model.latent_dim]
        self.frame_dim = model.frame_dim
        self.input_size = model.obs_dim

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        history = self.obs_normalizer(x)
        estimate, mean, _ = torch.split(self.encoder(history), self.sizes, -1)
        head_in = torch.cat([history[:, -self.frame_dim :], estimate, mean], dim=-1)
        return self.deterministic_output(self.mlp(head_in)), estimate

    def get_dummy_inputs(self) -> tuple[torch.Tensor]:
        return (torch.zeros(1, self.input_size),)
