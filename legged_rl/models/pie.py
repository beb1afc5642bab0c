"""PIE's actor: one stage, a map encoder and a GRU, explicit and implicit estimates feeding the policy.

Luo et al., "PIE: Parkour with Implicit-Explicit Learning Framework for Legged Robots", RA-L 2024
(arXiv 2408.13740). Each control step:
- the elevation map goes through a small CNN (in place of the paper's depth image: the map is
  already measured by one ray per point, and rendering depth for hundreds of envs does not fit two
  cores);
- its feature and the proprioceptive frame go into a GRU, whose state carries the history;
- an estimator head on the GRU's output gives the explicit estimate, trained against the
  simulator's truth (the `estimator_target` group: the base velocity), and an implicit latent (a
  VAE's mean and log-variance), whose sample a decoder turns into the noise-free map (the
  `map_target` group) and the next proprioceptive frame (the successor state);
- the policy head reads [proprioception, explicit estimate, latent mean].

The policy group is flat: proprioception first, then the map terms (`height_map`, then
`height_map_mask`, each H x W row by row), as `models/attention_map.py` reads it. The explicit
estimate enters the head detached, as DreamWaq's (`models/dreamwaq.py`); the latent does not: the
policy sees the terrain only through it, so PPO's gradient reaches the GRU and the map encoder too,
while the estimator loss (`algos/pie.py`) shapes the same parameters with its own optimizer.
"""

from __future__ import annotations

import copy

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, RNN, HiddenState
from rsl_rl.utils import unpad_trajectories
from tensordict import TensorDict

STATE_INPUT, STATE_OUTPUT = "h_in", "h_out"
"""The exported graph's recurrent state tensors (the contract's `recurrent_state`)."""


class MapCNN(nn.Module):
    """(..., C·H·W) map -> (..., feature): 3 x 3 convolutions, the later ones with stride 2, then a
    linear layer over the flattened grid."""

    def __init__(
        self,
        channels: int,
        shape: tuple[int, int],
        cnn_channels: tuple[int, ...] | list[int],
        feature_dim: int,
    ) -> None:
        super().__init__()
        self.channels, self.shape = channels, tuple(shape)
        layers: list[nn.Module] = []
        width = channels
        for i, out in enumerate(cnn_channels):
            layers += [nn.Conv2d(width, out, kernel_size=3, stride=1 if i == 0 else 2, padding=1), nn.ELU()]
            width = out
        self.cnn = nn.Sequential(*layers, nn.Flatten())
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, channels, *self.shape)).shape[-1]
        self.out = nn.Sequential(nn.Linear(flat, feature_dim), nn.ELU())

    def forward(self, map_flat: torch.Tensor) -> torch.Tensor:
        lead = map_flat.shape[:-1]
        grid = map_flat.reshape(-1, self.channels, *self.shape)
        return self.out(self.cnn(grid)).reshape(*lead, -1)


class PieActor(MLPModel):
    """A recurrent rsl-rl model: [proprioception, map] -> CNN + GRU -> estimates -> policy head."""

    is_recurrent = True

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        map_shape: list[int],
        map_channels: int = 2,
        estimate_group: str = "estimator_target",
        map_target_group: str = "map_target",
        latent_dim: int = 16,
        gru_hidden_dim: int = 128,
        map_cnn_channels: tuple[int, ...] | list[int] = (16, 32),
        map_feature_dim: int = 64,
        estimator_hidden_dims: tuple[int, ...] | list[int] = (128,),
        decoder_hidden_dims: tuple[int, ...] | list[int] = (128,),
        **mlp_kwargs,
    ) -> None:
        h, w = map_shape
        # Read by _get_latent_dim while MLPModel builds the policy head.
        self.map_size, self.latent_dim = map_channels * h * w, latent_dim
        self.estimate_group, self.map_target_group = estimate_group, map_target_group
        self.estimate_dim = obs[estimate_group].shape[-1]
        super().__init__(obs, obs_groups, obs_set, output_dim, **mlp_kwargs)
        self.proprio_dim = self.obs_dim - self.map_size
        if self.proprio_dim < 1:
            raise ValueError(
                f"an input of {self.obs_dim} holds no {map_channels} x {h} x {w} map after proprioception"
            )
        activation = mlp_kwargs.get("activation", "elu")
        self.map_encoder = MapCNN(map_channels, (h, w), map_cnn_channels, map_feature_dim)
        self.rnn = RNN(self.proprio_dim + map_feature_dim, gru_hidden_dim, num_layers=1, type="gru")
        self.estimator = MLP(
            gru_hidden_dim, self.estimate_dim + 2 * latent_dim, estimator_hidden_dims, activation
        )
        decoded = obs[map_target_group].shape[-1] + self.proprio_dim
        self.decoder = MLP(self.estimate_dim + latent_dim, decoded, decoder_hidden_dims, activation)

    def _get_latent_dim(self) -> int:
        return self.obs_dim - self.map_size + self.estimate_dim + self.latent_dim

    @property
    def gru(self) -> nn.GRU:
        return self.rnn.rnn

    def gru_input(self, x: torch.Tensor) -> torch.Tensor:
        """(..., obs) normalised -> (..., proprioception + map feature)."""
        return torch.cat([x[..., : self.proprio_dim], self.map_encoder(x[..., self.proprio_dim :])], dim=-1)

    def estimates(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(explicit estimate, latent mean, latent log-variance) from the GRU's output."""
        sizes = [self.estimate_dim, self.latent_dim, self.latent_dim]
        estimate, mean, log_var = torch.split(self.estimator(out), sizes, dim=-1)
        return estimate, mean, log_var.clamp(-10.0, 10.0)

    def decode(self, estimate: torch.Tensor, latent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(the noise-free map, the next proprioceptive frame, normalised) from [estimate, latent]."""
        out = self.decoder(torch.cat([estimate, latent], dim=-1))
        return out[..., : -self.proprio_dim], out[..., -self.proprio_dim :]

    def normalised(self, obs: TensorDict) -> torch.Tensor:
        return super().get_latent(obs)

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        x = self.normalised(obs)  # (N, D) in a rollout, padded trajectories (T, B, D) in an update
        out = self.rnn(self.gru_input(x), masks, hidden_state).squeeze(0)
        proprio = x[..., : self.proprio_dim]
        if masks is not None:
            proprio = unpad_trajectories(proprio, masks)
        estimate, mean, _ = self.estimates(out)
        # The explicit estimate is the estimator's alone (as DreamWaq's): what the evaluator scores as
        # a velocity must not be bent by PPO toward whatever helps the policy. The latent is PPO's too.
        return torch.cat([proprio, estimate.detach(), mean], dim=-1)

    def reset(self, dones: torch.Tensor | None = None, hidden_state: HiddenState = None) -> None:
        self.rnn.reset(dones, hidden_state)

    def get_hidden_state(self) -> HiddenState:
        return self.rnn.hidden_state

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        self.rnn.detach_hidden_state(dones)

    def as_onnx(self, verbose: bool) -> nn.Module:
        return _OnnxPie(self)


class _OnnxPie(nn.Module):
    """(observation, state) in; the mean action, the explicit estimate and the next state out. The
    state is the GRU's, flat (1 layer): the contract's `recurrent_state`, zeros at an episode start."""

    input_names = ["obs", STATE_INPUT]
    output_names = ["actions", "estimate", STATE_OUTPUT]

    def __init__(self, model: PieActor) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.map_encoder = copy.deepcopy(model.map_encoder)
        self.gru = copy.deepcopy(model.gru)
        self.estimator = copy.deepcopy(model.estimator)
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = model.distribution.as_deterministic_output_module()
        self.sizes = [model.estimate_dim, model.latent_dim, model.latent_dim]
        self.proprio_dim, self.input_size = model.proprio_dim, model.obs_dim
        self.recurrent_state = {"input": STATE_INPUT, "output": STATE_OUTPUT, "size": self.gru.hidden_size}

    def forward(
        self, obs: torch.Tensor, h_in: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        x = self.obs_normalizer(obs)
        proprio = x[:, : self.proprio_dim]
        gru_in = torch.cat([proprio, self.map_encoder(x[:, self.proprio_dim :])], dim=-1)
        out, h = self.gru(gru_in.unsqueeze(0), h_in.unsqueeze(0))
        estimate, mean, _ = torch.split(self.estimator(out[0]), self.sizes, dim=-1)
        actions = self.deterministic_output(self.mlp(torch.cat([proprio, estimate, mean], dim=-1)))
        return actions, estimate, h[0]

    def get_dummy_inputs(self) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.zeros(1, self.input_size), torch.zeros(1, self.gru.hidden_size)
