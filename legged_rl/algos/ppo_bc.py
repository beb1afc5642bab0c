"""PPO fine-tuning of a distilled student with a behaviour-cloning term toward its teacher, as an
extension of rsl-rl-lib's PPO (the last stage of teacher-student: privileged teacher by PPO,
deployable student by DAgger, then the student by PPO on its own observations).

Objective: PPO + w_k · E ||μ_student(o) − μ_teacher(o_teacher)||² (mean over actions), with the
weight annealed linearly, w_k = bc_weight · max(0, 1 − k / bc_anneal_iterations) at update k, so
the fine-tune starts next to the teacher and is left to PPO alone once the critic has caught up.
rsl-rl's PPO update is kept unchanged: after it, as many steps on the weighted BC loss as PPO
took (its epochs over the same rollout's minibatches) are taken with PPO's own optimiser. Sharing
the optimiser (its second-moment estimate) keeps the weight meaningful: a step of its own Adam would
be the same size at any weight.
The teacher is frozen; its labels come from the rollout's `teacher` observation group (the
teacher's noise-free terms, as for distillation).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from rsl_rl.algorithms import PPO
from torch import nn

from legged_rl.config import AlgoConfig

TEACHER_GROUP = "teacher"
"""The observation group the teacher reads (added by `legged_rl.train.prepare_distillation`)."""


@dataclass
class PPOBCAlgoConfig(AlgoConfig):
    """algo=ppo_bc: PPO's settings plus the behaviour-cloning term's weight and its annealing."""

    name: str = "ppo_bc"
    bc_weight: float = 1.0
    """w_0, the BC term's weight at the first update."""
    bc_anneal_iterations: int = 500
    """Updates over which the weight falls linearly to 0 (0: it stays at w_0)."""


def bc_weight_at(update: int, weight: float, anneal_iterations: int) -> float:
    """w_k = weight · max(0, 1 − k / anneal_iterations); constant when anneal_iterations is 0."""
    if anneal_iterations <= 0:
        return weight
    return weight * max(0.0, 1.0 - update / anneal_iterations)


def bc_loss(student_mean: torch.Tensor, teacher_mean: torch.Tensor) -> torch.Tensor:
    """Mean squared difference of the two policies' mean actions."""
    return (student_mean - teacher_mean).pow(2).mean()


class BCPPO(PPO):
    """rsl-rl PPO plus the annealed BC pass; `attach_teacher` gives it the frozen teacher."""

    def __init__(self, *args, bc_weight: float = 1.0, bc_anneal_iterations: int = 500, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if TEACHER_GROUP not in self.storage.observations:
            raise ValueError(f"BCPPO needs the teacher's '{TEACHER_GROUP}' observation group")
        self.bc_weight, self.bc_anneal_iterations = bc_weight, bc_anneal_iterations
        self.bc_updates = 0
        """Updates done, saved with the checkpoint so a resumed run keeps its place on the schedule."""
        self.teacher: nn.Module | None = None
        self.statistics: dict[str, float] = {}
        """The last update's BC weight (the runner logs it under BC/)."""

    def attach_teacher(self, teacher: nn.Module) -> None:
        self.teacher = teacher.to(self.device).eval()
        for p in self.teacher.parameters():
            p.requires_grad_(False)

    def update(self) -> dict[str, float]:
        weight = bc_weight_at(self.bc_updates, self.bc_weight, self.bc_anneal_iterations)
        losses = super().update()  # the storage keeps the rollout until the next one overwrites it
        losses["behaviour_cloning"] = self.behaviour_cloning_pass(weight)
        self.bc_updates += 1
        self.statistics = {"weight": weight}
        return losses

    def behaviour_cloning_pass(self, weight: float) -> float:
        """PPO's epochs of `weight` · BC steps over the rollout's minibatches; the mean unweighted loss."""
        if self.teacher is None:
            raise RuntimeError("BCPPO.attach_teacher(teacher) must run before training")
        total, count = 0.0, 0
        # As many steps as PPO's, on the same minibatches: the term weighs on every sample as often.
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            with torch.no_grad():
                target = self.teacher(batch.observations)
            loss = bc_loss(self.actor(batch.observations), target)
            if weight > 0.0:
                self.optimizer.zero_grad()
                (weight * loss).backward()
                nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
                self.optimizer.step()
            total, count = total + loss.item(), count + 1
        return total / max(count, 1)

    def save(self) -> dict:
        saved = super().save()
        saved["teacher_state_dict"] = self.teacher.state_dict() if self.teacher is not None else {}
        saved["bc_updates"] = self.bc_updates
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        iteration = super().load(loaded_dict, load_cfg, strict)
        if load_cfg is None:  # a resumed run: its teacher and its place on the schedule
            if self.teacher is not None:
                self.teacher.load_state_dict(loaded_dict["teacher_state_dict"], strict=strict)
            self.bc_updates = int(loaded_dict.get("bc_updates", 0))
        return iteration
