"""The AMP env: velocity commands and task rewards, and the `amp` group of state transitions.

The discriminator reads `amp_history`: the `amp` group's last two frames (s, s'), oldest first.
Everything in the group is a registered term that a clip frame can give as well
(`tasks.amp.expert.MOTION_TERMS`), so the expert rows come from the same functions.
"""

from __future__ import annotations

import torch

from legged_rl.config import TrainConfig
from legged_rl.envs import observations as obs
from legged_rl.envs.commands import VelocityCommand
from legged_rl.errors import UserError
from legged_rl.motion.data import expand_clips
from legged_rl.sim.model import SensorRequest
from tasks.amp.expert import ExpertTransitions, check_motion_terms, load_expert
from tasks.clip_starts import StartFrames, clip_start_state
from tasks.locomotion.velocity import VelocityTask
from tasks.tracking.tracking import RobotReference

AMP_GROUP = "amp"
"""The observation group of one AMP state; its history (length 2) is what the discriminator reads."""


class ClipStartVelocityCommand(VelocityCommand):
    """Velocity commands, with a share of episodes starting at a random frame of the clips
    (reference-state initialisation: the policy sees the states it is to imitate from the start)."""

    def __init__(self, env: AMPTask, starts: StartFrames, share: float) -> None:
        super().__init__(env.task_cfg.commands, env.num_envs, env.control_dt_s, env.generator)
        self.env, self.starts, self.share = env, starts, share

    def reset_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return clip_start_state(self.env, ids, self.starts, self.share)


class AMPTask(VelocityTask):
    """A velocity task whose `amp` group (history_length 2) describes the motion for a discriminator."""

    def __init__(self, cfg: TrainConfig, num_envs: int | None = None) -> None:
        group = cfg.task.observations.get(AMP_GROUP)
        if group is None or group.history_length != 2:
            raise UserError(
                f"an AMP task needs task.observations.{AMP_GROUP} with history_length 2 (its (s, s') pairs)"
            )
        check_motion_terms(group.terms, f"task.observations.{AMP_GROUP}")
        if group.noise:
            raise UserError(f"task.observations.{AMP_GROUP}.noise must be false: the expert rows have none")
        if not cfg.task.amp_clips:
            raise UserError("an AMP task needs task.amp_clips (the motion clips whose style it learns)")
        super().__init__(cfg, num_envs)

    def make_command(self) -> VelocityCommand:
        share = self.task_cfg.reset_from_clips
        if not 0.0 <= share <= 1.0:
            raise UserError(f"task.reset_from_clips must lie in [0, 1], not {share}")
        if share == 0.0:
            return super().make_command()
        paths = expand_clips(self.task_cfg.amp_clips, setting="task.amp_clips")
        starts = StartFrames([RobotReference.load(self, str(p)) for p in paths])
        return ClipStartVelocityCommand(self, starts, share)

    def sensors(self) -> list[SensorRequest]:
        bodies = self.task_cfg.key_bodies
        return [*super().sensors(), *(SensorRequest("body_pos", b, f"{b}_key_pos") for b in bodies)]

    @property
    def key_body_pos_w(self) -> torch.Tensor:
        """(num_envs, K, 3) world positions of `task.key_bodies`."""
        if not hasattr(self, "_key_cols"):
            self._key_cols = self._sensor_adr([f"{b}_key_pos" for b in self.task_cfg.key_bodies], 3)
        return self.sensordata[:, self._key_cols]

    def expert_transitions(self) -> ExpertTransitions:
        """(s, s') rows of every clip of `task.amp_clips`, in the layout of `amp_history`."""
        task = self.task_cfg
        return load_expert(
            expand_clips(task.amp_clips, setting="task.amp_clips"),
            task.observations[AMP_GROUP].terms,
            self.control_dt_s,
            list(self.robot_cfg.joint_names),
            self.default_joint_pos,
            list(task.key_bodies),
        )


AMPTask.observation_functions = {"key_body_pos_b": obs.key_body_pos_b}
