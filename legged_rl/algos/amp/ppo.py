"""AMP as an extension of rsl-rl-lib's PPO: the style reward mixed into each step, and a
discriminator update after each PPO update.

Each env step pays `task_weight · r_task + style_scale · r_style`, where r_task is the env's
reward, r_style = max(0, 1 - 0.25 (D(s, s') - 1)²) and style_scale = style_weight × control dt
(the env pays its own terms per second the same way). (s, s') is the `amp_history` group: the
env's `amp` state before and after the step; for an env whose episode ended at the step, the pair
comes from the terminal observation, not from the next episode's first state.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from tensordict import TensorDict

from legged_rl.algos.amp.config import DiscriminatorConfig
from legged_rl.algos.amp.discriminator import Discriminator, discriminator_loss, style_reward
from legged_rl.algos.amp.replay import TransitionReplay
from legged_rl.errors import UserError

AMP_PAIRS = "amp_history"
"""The observation group holding (s, s') for every env (tasks.amp.amp_task)."""


def step_pairs(obs: TensorDict, extras: dict) -> torch.Tensor:
    """(N, 2 * width) the (s, s') of the step just taken, terminal observations where episodes ended."""
    pairs = obs[AMP_PAIRS].clone()
    if "final_observation" in extras:
        pairs[extras["final_observation_ids"]] = extras["final_observation"][AMP_PAIRS]
    return pairs


class AMPPPO(PPO):
    """rsl-rl PPO plus AMP's discriminator (`legged_rl.algos.amp.config.DiscriminatorConfig` keys)."""

    def __init__(
        self,
        *args,
        task_weight: float = 1.0,
        style_weight: float = 1.0,
        discriminator: dict | None = None,
        multi_gpu_cfg: dict | None = None,
        **kwargs,
    ) -> None:
        if multi_gpu_cfg is not None:
            raise UserError(
                "algo=amp trains on one process (its discriminator is not synchronised across ranks)"
            )
        super().__init__(*args, multi_gpu_cfg=multi_gpu_cfg, **kwargs)
        if AMP_PAIRS not in self.storage.observations:
            raise UserError(f"algo=amp needs an AMP task: the env gives no '{AMP_PAIRS}' observations")
        d = DiscriminatorConfig(**(discriminator or {}))
        self.task_weight, self.style_weight = task_weight, style_weight
        self.style_scale = style_weight  # × the control dt, set by `attach`
        self.gradient_penalty_weight = d.gradient_penalty
        self.logit_regularization = d.logit_regularization
        self.weight_decay = d.weight_decay
        self.disc_batch_size = d.batch_size
        self.disc_steps = d.steps_per_update or self.num_learning_epochs * self.num_mini_batches
        width = self.storage.observations[AMP_PAIRS].shape[-1]
        self.discriminator = Discriminator(width, list(d.hidden_dims)).to(self.device)
        self.discriminator_optimizer = torch.optim.Adam(self.discriminator.parameters(), lr=d.learning_rate)
        self.replay = TransitionReplay(d.replay_size, width)
        self.expert: torch.Tensor | None = None
        self._rollout = {"style": 0.0, "task": 0.0, "steps": 0}
        self.statistics: dict[str, float] = {}
        """The last update's diagnostics (the runner logs them under AMP/)."""

    def attach(self, expert: torch.Tensor, control_dt_s: float) -> None:
        """The expert transitions (M, 2 * width), and the env's control step (the style reward is
        paid per second)."""
        width = self.replay.rows.shape[-1]
        if expert.shape[-1] != width:
            raise UserError(f"expert transitions are {expert.shape[-1]} wide, the env's {AMP_PAIRS} {width}")
        self.expert = expert.to(self.device)
        self.style_scale = self.style_weight * control_dt_s

    # ----- collection -----
    def process_env_step(
        self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict
    ) -> None:
        pairs = step_pairs(obs, extras)
        style = style_reward(self.discriminator(pairs))
        self.replay.add(pairs)
        self._rollout["style"] += float(style.mean())
        self._rollout["task"] += float(rewards.mean())
        self._rollout["steps"] += 1
        mixed = self.task_weight * rewards + self.style_scale * style
        super().process_env_step(obs, mixed, dones, extras)

    # ----- learning -----
    def update(self) -> dict[str, float]:
        losses = super().update()
        stats = self.update_discriminator()
        steps = max(self._rollout["steps"], 1)
        stats["style_reward"] = self._rollout["style"] / steps
        stats["task_reward"] = self._rollout["task"] / steps
        self._rollout = {"style": 0.0, "task": 0.0, "steps": 0}
        self.statistics = stats
        return {**losses, "discriminator": stats["discriminator_loss"]}

    def update_discriminator(self) -> dict[str, float]:
        """`disc_steps` steps on expert and replayed policy batches; their mean diagnostics."""
        if self.expert is None:
            raise RuntimeError("AMPPPO.attach(expert, control_dt_s) must run before training")
        disc, n = self.discriminator, self.disc_batch_size
        # The standardisation follows both kinds of transition, as they are now.
        disc.normalizer.update(self.replay.sample(n))
        disc.normalizer.update(self.expert_batch(n))
        sums = dict.fromkeys(
            (
                "discriminator_loss",
                "least_squares",
                "gradient_penalty",
                "expert_score",
                "policy_score",
                "expert_accuracy",
                "policy_accuracy",
            ),
            0.0,
        )
        for _ in range(self.disc_steps):
            expert = self.expert_batch(n)
            terms = discriminator_loss(
                disc,
                expert,
                self.replay.sample(n),
                self.gradient_penalty_weight,
                self.logit_regularization,
                self.weight_decay,
            )
            self.discriminator_optimizer.zero_grad()
            terms.total.backward()
            self.discriminator_optimizer.step()
            sums["discriminator_loss"] += terms.total.item()
            sums["least_squares"] += terms.least_squares.item()
            sums["gradient_penalty"] += terms.gradient_penalty.item()
            sums["expert_score"] += terms.expert_scores.mean().item()
            sums["policy_score"] += terms.policy_scores.mean().item()
            sums["expert_accuracy"] += (terms.expert_scores > 0).float().mean().item()
            sums["policy_accuracy"] += (terms.policy_scores < 0).float().mean().item()
        return {k: v / self.disc_steps for k, v in sums.items()}

    def expert_batch(self, count: int) -> torch.Tensor:
        """`count` expert transitions drawn uniformly, with replacement."""
        return self.expert[torch.randint(0, len(self.expert), (count,))]

    # ----- checkpoints -----
    def save(self) -> dict:
        return {
            **super().save(),
            "discriminator_state_dict": self.discriminator.state_dict(),
            "discriminator_optimizer_state_dict": self.discriminator_optimizer.state_dict(),
        }

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        resumed = super().load(loaded_dict, load_cfg, strict)
        if load_cfg is None and "discriminator_state_dict" in loaded_dict:  # a resume, not init_from
            self.discriminator.load_state_dict(loaded_dict["discriminator_state_dict"], strict=strict)
            self.discriminator_optimizer.load_state_dict(loaded_dict["discriminator_optimizer_state_dict"])
        return resumed
