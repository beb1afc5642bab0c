"""algo=ppo_pie: PPO whose recurrent actor also learns PIE's estimates (`legged_rl/models/pie.py`).

Luo et al., RA-L 2024 (arXiv 2408.13740): one stage, no teacher. The estimator objective, on the
rollout's trajectories (rsl-rl's padded episodes, the GRU run from each one's stored state):
    λ_v·MSE(v̂, v) + λ_m·MSE(map̂, map) + λ_s·MSE(ô_{t+1}, o_{t+1}) + β·KL(q(z) ‖ N(0, I)),
v the true base velocity (`estimator_target`), map the noise-free elevation map (`map_target`),
o_{t+1} the next proprioceptive frame of the same episode (normalised). The weights are the
`estimator` block's (velocity, reconstruction = successor, kl) and `map_loss_weight`.

The latent reaches the policy head undetached, so PPO's pass and the estimator's pass (its own Adam
over the map encoder, GRU, estimator and decoder) share parameters. The estimator's pass runs first:
rsl-rl's update clears the rollout. Its change to the policy then counts inside PPO's clipped ratio
and its KL, as any other change since the rollout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from rsl_rl.algorithms import PPO
from tensordict import TensorDict

from legged_rl.algos.dreamwaq import EstimatorCheckpoint, gaussian_kl
from legged_rl.config import AlgoConfig
from legged_rl.models.pie import PieActor


@dataclass
class PieAlgoConfig(AlgoConfig):
    """PPO's settings (the `estimator` block: latent size, loss weights, estimator head and decoder
    layers, learning rate) plus PIE's map encoder and GRU."""

    name: str = "ppo_pie"
    gru_hidden_dim: int = 128
    """Width of the GRU's state (the exported graph's `h_in` / `h_out`)."""
    map_cnn_channels: list[int] = field(default_factory=lambda: [16, 32])
    """Channels of the map CNN's 3 x 3 layers (the later ones with stride 2)."""
    map_feature_dim: int = 64
    """Width of the map feature fed to the GRU beside proprioception."""
    map_loss_weight: float = 1.0
    """λ_m: weight of the noise-free map's reconstruction."""

    def __post_init__(self) -> None:
        if self.gru_hidden_dim < 1 or self.map_feature_dim < 1 or not self.map_cnn_channels:
            raise ValueError(
                "algo.gru_hidden_dim and algo.map_feature_dim must be >= 1 and algo.map_cnn_channels"
                f" non-empty (got {self.gru_hidden_dim}, {self.map_feature_dim}, {self.map_cnn_channels})"
            )


def masked_mean(per_step: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    return (per_step * valid).sum() / valid.sum().clamp(min=1.0)


def pie_losses(
    actor: PieActor, obs: TensorDict, hidden: torch.Tensor, masks: torch.Tensor
) -> dict[str, torch.Tensor]:
    """The estimator terms on padded trajectories obs (T, B, ...), their first states hidden
    (1, B, H) and masks (T, B) (True on a trajectory's steps)."""
    x = actor.normalised(obs)
    out, _ = actor.gru(actor.gru_input(x), hidden)
    estimate, mean, log_var = actor.estimates(out)
    latent = mean + torch.randn_like(mean) * torch.exp(0.5 * log_var)
    map_pred, next_pred = actor.decode(estimate, latent)
    valid = masks.float()
    following = x[1:, :, : actor.proprio_dim].detach()  # a trajectory is one episode's steps
    return {
        "velocity": masked_mean((estimate - obs[actor.estimate_group]).pow(2).mean(-1), valid),
        "map": masked_mean((map_pred - obs[actor.map_target_group]).pow(2).mean(-1), valid),
        "successor": masked_mean((next_pred[:-1] - following).pow(2).mean(-1), valid[1:]),
        "kl": masked_mean(gaussian_kl(mean, log_var), valid),
        # Not a loss: the velocity term of a predictor that always says zero, logged beside it.
        "velocity_zero": masked_mean(obs[actor.estimate_group].pow(2).mean(-1), valid).detach(),
    }


class PiePPO(EstimatorCheckpoint, PPO):
    """rsl-rl PPO plus PIE's estimator loss (each term logged as estimator_<term>)."""

    actor: PieActor

    def __init__(
        self,
        *args,
        velocity_loss_weight: float = 1.0,
        map_loss_weight: float = 1.0,
        successor_loss_weight: float = 1.0,
        kl_weight: float = 0.1,
        estimator_learning_rate: float = 1.0e-3,
        **kwargs,
    ) -> None:
        super().__init__(*args, **kwargs)
        if not isinstance(self.actor, PieActor):
            raise ValueError("PiePPO needs a PieActor")
        self.weights = {
            "velocity": velocity_loss_weight,
            "map": map_loss_weight,
            "successor": successor_loss_weight,
            "kl": kl_weight,
        }
        a = self.actor
        params = [*a.map_encoder.parameters(), *a.rnn.parameters(), *a.estimator.parameters()]
        self.estimator_params = [*params, *a.decoder.parameters()]
        self.estimator_optimizer = torch.optim.Adam(self.estimator_params, lr=estimator_learning_rate)

    def update(self) -> dict[str, float]:
        estimator = self.update_estimator()  # first: PPO's update clears the rollout
        losses = super().update()
        return {**losses, **{f"estimator_{k}": v for k, v in estimator.items()}}

    def update_estimator(self) -> dict[str, float]:
        sums, n = {}, 0
        batches = self.storage.recurrent_mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        for batch in batches:
            terms = pie_losses(self.actor, batch.observations, batch.hidden_states[0], batch.masks)
            loss = sum(self.weights[k] * terms[k] for k in self.weights)
            self.estimator_optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.estimator_params, self.max_grad_norm)
            self.estimator_optimizer.step()
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + v.item()
            n += 1
        return {k: v / max(n, 1) for k, v in sums.items()}
