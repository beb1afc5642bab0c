"""DreamWaq's estimator loss as an extension of rsl-rl-lib's PPO.

Total objective: PPO + λ_v·MSE(v̂, v) + λ_r·MSE(ô_{t+1}, o_{t+1}) + β·KL(q(z | o^H) ‖ N(0, I)).
The actor feeds v̂ and z to its policy head detached (`legged_rl.models.dreamwaq`), so the PPO terms
and the estimator terms touch disjoint parameters: minimising their sum is the same as one pass of
rsl-rl's unchanged PPO update plus one pass of the estimator loss over the same rollout, which is
what `update` does. The estimator pass has its own Adam on the encoder and decoder.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from tensordict import TensorDict

from legged_rl.models.dreamwaq import DreamWaqActor


def gaussian_kl(mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """KL(N(mean, exp(log_var)) ‖ N(0, I)) per sample, summed over the latent dimensions."""
    return 0.5 * torch.sum(mean.pow(2) + log_var.exp() - 1.0 - log_var, dim=-1)


def estimator_losses(
    actor: DreamWaqActor, obs: TensorDict, next_frame: torch.Tensor, next_valid: torch.Tensor
) -> dict[str, torch.Tensor]:
    """The three estimator terms on a batch. `next_valid` masks steps whose next frame belongs to a
    new episode (the step ended in a reset)."""
    estimate, mean, log_var = actor.encode(obs)
    latent = mean + torch.randn_like(mean) * torch.exp(0.5 * log_var)
    predicted = actor.decode(estimate, latent)
    per_sample = (predicted - next_frame).pow(2).mean(dim=-1)
    valid = next_valid.float()
    return {
        "velocity": (estimate - obs[actor.estimate_group]).pow(2).mean(),
        "reconstruction": (per_sample * valid).sum() / valid.sum().clamp(min=1.0),
        "kl": gaussian_kl(mean, log_var).mean(),
    }


class EstimatorCheckpoint:
    """Keeps an algorithm's `estimator_optimizer` in its checkpoints beside rsl-rl's own state
    (DreamWaq's, PIE's), restored where rsl-rl restores its optimizer."""

    estimator_optimizer: torch.optim.Optimizer

    def save(self) -> dict:
        return {**super().save(), "estimator_optimizer_state_dict": self.estimator_optimizer.state_dict()}

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        resumed = super().load(loaded_dict, load_cfg, strict)
        if (
            load_cfg is None or load_cfg.get("optimizer")
        ) and "estimator_optimizer_state_dict" in loaded_dict:
            self.estimator_optimizer.load_state_dict(loaded_dict["estimator_optimizer_state_dict"])
        return resumed


class DreamWaqPPO(EstimatorCheckpoint, PPO):
    """rsl-rl PPO plus the estimator loss (weights from the algo config, each term logged)."""

    actor: DreamWaqActor

    def __init__(
        self,
        *args,
        velocity_loss_weight: float = 1.0,
        reconstruction_loss_weight: float = 1.0,
        kl_weight: float = 0.1,
        estimator_learning_rate: float = 1.0e-3,
        **kwargs,
    ) -> None:
        super().__init__(*args, **kwargs)
        if not isinstance(self.actor, DreamWaqActor):
            raise ValueError("DreamWaqPPO needs a DreamWaqActor")
        self.weights = {
            "velocity": velocity_loss_weight,
            "reconstruction": reconstruction_loss_weight,
            "kl": kl_weight,
        }
        estimator = [*self.actor.encoder.parameters(), *self.actor.decoder.parameters()]
        self.estimator_optimizer = torch.optim.Adam(estimator, lr=estimator_learning_rate)
        self._last_frame: torch.Tensor | None = None

    def compute_returns(self, obs: TensorDict) -> None:
        # The frame after the rollout's last step: the reconstruction target of that step.
        self._last_frame = obs[self.actor.history_group][:, -self.actor.frame_dim :].clone()
        super().compute_returns(obs)

    def update(self) -> dict[str, float]:
        estimator = self.update_estimator()
        losses = super().update()
        return {**losses, **{f"estimator_{k}": v for k, v in estimator.items()}}

    def next_frames(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(T, N, frame) o_{t+1} for every stored step and (T, N) whether it is the same episode's."""
        frames = self.storage.observations[self.actor.history_group][..., -self.actor.frame_dim :]
        if self._last_frame is None:
            raise RuntimeError("compute_returns must run before the update")
        following = torch.cat([frames[1:], self._last_frame.unsqueeze(0)], dim=0)
        return following, self.storage.dones.squeeze(-1) == 0

    def update_estimator(self) -> dict[str, float]:
        next_frame, next_valid = self.next_frames()
        obs = self.storage.observations.flatten(0, 1)
        next_frame, next_valid = next_frame.flatten(0, 1), next_valid.flatten(0, 1)
        size = obs.batch_size[0] // self.num_mini_batches
        sums = dict.fromkeys(self.weights, 0.0)
        for _ in range(self.num_learning_epochs):
            order = torch.randperm(size * self.num_mini_batches)
            for i in range(self.num_mini_batches):
                idx = order[i * size : (i + 1) * size]
                terms = estimator_losses(self.actor, obs[idx], next_frame[idx], next_valid[idx])
                loss = sum(self.weights[k] * v for k, v in terms.items())
                self.estimator_optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(
                    self.estimator_optimizer.param_groups[0]["params"], self.max_grad_norm
                )
                self.estimator_optimizer.step()
                for k, v in terms.items():
                    sums[k] += v.item()
        n = self.num_learning_epochs * self.num_mini_batches
        return {k: v / n for k, v in sums.items()}
