"""Reward-free tasks for forward-backward (FB) agents, with named reward prompts.

An FB agent trains on this env without task rewards: it reads the `policy` group (actor and F) and
the `backward` group (B, and what prompt rewards are computed from: `task.observations.backward`,
noise-free), both declared in the task's config like any other group.
Afterwards it is prompted with the rewards of `task.prompts` (`legged_rl.terms.prompts`), computed from
stored backward observations (`FBTask.prompt_reward_of`) or from the env's current step
(`FBTask.prompt_reward`). With `task.reward_prompt` set, the env's reward is that prompt's reward
times the control dt: the same task then trains a PPO baseline of that prompt.

There is no command (the `prompt` command term holds no state). Episodes start in the default pose
at a random heading, or, for a share `task.reset_from_clips` of them, at a random frame of the
expert clips (reference-state initialisation, as the tracker does: the buffer then holds states
near the motions from the start); falls end them, as in the velocity task.
"""

from __future__ import annotations

import torch

from legged_rl.config import TrainConfig, without_clip_starts
from legged_rl.envs.commands import CommandTerm
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.envs.observations import hand_height
from legged_rl.errors import UserError
from legged_rl.motion.data import expand_clips
from legged_rl.sim.model import SensorRequest
from legged_rl.terms.prompts import resolve_prompt, split_features
from legged_rl.terms.registry import reward_weights
from tasks.clip_starts import StartFrames, clip_start_state
from tasks.fb.expert import (
    ENCODE_ENVS,
    ExpertMotions,
    encode_clips,
    encode_reference,
)
from tasks.tracking.tracking import RobotReference

BACKWARD_GROUP = "backward"
"""The observation group B reads."""


class PromptCommand(CommandTerm):
    """No command state: what an FB policy is asked for is its z, chosen outside the env. With
    `starts`, a share `clip_share` of resets start at a random one of its frames."""

    kind = "prompt"

    def __init__(self, env: LeggedEnv, clip_share: float = 0.0, starts: StartFrames | None = None) -> None:
        self.env, self.num_envs = env, env.num_envs
        self.clip_share, self.starts = clip_share, starts

    def reset_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        if self.starts is None:
            return None
        return clip_start_state(self.env, ids, self.starts, self.clip_share)

    def contract(self) -> dict:
        return {"kind": "prompt", "params": {}}


class FBTask(LeggedEnv):
    observation_functions = {"hand_height": hand_height}
    """`hand_height`: the height of each of `task.hand_sites` above the terrain under it (privileged)."""

    def __init__(self, cfg: TrainConfig, num_envs: int | None = None) -> None:
        task = cfg.task
        backward = task.observations.get(BACKWARD_GROUP)
        if backward is None or not backward.terms:
            raise UserError(f"an FB task needs task.observations.{BACKWARD_GROUP} (what B reads)")
        if backward.noise or backward.shape:
            raise UserError(
                f"task.observations.{BACKWARD_GROUP} is flat and noise-free (prompts read it raw)"
            )
        names = {t.name for group in task.observations.values() for t in group.terms}
        if "hand_height" in names and not task.hand_sites:
            raise UserError("observation term 'hand_height' needs task.hand_sites")
        features = [term.name for term in backward.terms]
        self.prompt_functions = {name: resolve_prompt(name, task.prompts, features) for name in task.prompts}
        """Each configured prompt's reward, bound to its parameters: features -> (...,)."""
        if task.reward_prompt:
            resolve_prompt(task.reward_prompt, task.prompts)
            weighted = sorted(reward_weights(task.rewards))
            if weighted:
                raise UserError(
                    f"task.reward_prompt trains on the prompt's reward alone: task.rewards must be"
                    f" empty (it weights {weighted})"
                )
        super().__init__(cfg, num_envs)
        self.backward_terms = task.group_terms(BACKWARD_GROUP)
        self.backward_widths = self.term_widths(self.backward_terms)
        """Width of each term of the backward group, in order (for split_features)."""
        self.prompt_sums = {name: torch.zeros(self.num_envs, dtype=torch.float64) for name in task.prompts}
        self._step_prompt_rewards: dict[str, torch.Tensor] = {}

    # ----- LeggedEnv -----
    def make_command(self) -> PromptCommand:
        task = self.task_cfg
        if not 0.0 <= task.reset_from_clips <= 1.0:
            raise UserError(f"task.reset_from_clips must lie in [0, 1], not {task.reset_from_clips}")
        if task.reset_from_clips == 0.0:
            return PromptCommand(self)
        if not task.expert_clips:
            raise UserError("task.reset_from_clips needs task.expert_clips (the clips episodes start on)")
        starts = StartFrames([ref for _, ref in self.expert_references()])
        return PromptCommand(self, task.reset_from_clips, starts)

    def sensors(self) -> list[SensorRequest]:
        hands = [SensorRequest("framepos", site, f"{site}_pos") for site in self.task_cfg.hand_sites]
        return [*super().sensors(), *hands]

    @property
    def hand_pos(self) -> torch.Tensor:
        """(num_envs, H, 3) world positions of `task.hand_sites` (what `hand_height` reads)."""
        return self.sensordata[:, self.hand_pos_idx]

    @property
    def hand_pos_idx(self) -> torch.Tensor:
        """(H, 3) sensordata columns of the hand sites' world positions."""
        if not hasattr(self, "_hand_pos_idx"):
            self._hand_pos_idx = self._sensor_adr([f"{s}_pos" for s in self.task_cfg.hand_sites], 3)
        return self._hand_pos_idx

    def _reward(self, fell: torch.Tensor, exploded: torch.Tensor) -> torch.Tensor:
        total = super()._reward(fell, exploded)  # the weighted `rewards` (none for FB)
        # Every prompt's reward of the state this step reached (before any reset): what
        # prompt_reward() answers until the next step, and what the episode logs sum.
        features = self.backward_features()
        self._step_prompt_rewards = {
            name: torch.where(exploded, 0.0, fn(features)) for name, fn in self.prompt_functions.items()
        }
        for name, r in self._step_prompt_rewards.items():
            self.prompt_sums[name] += r * self.control_dt_s
        if self.task_cfg.reward_prompt:
            total = total + self._step_prompt_rewards[self.task_cfg.reward_prompt] * self.control_dt_s
        return total

    def _episode_log(self, ids: torch.Tensor, terminated: torch.Tensor, exploded: torch.Tensor) -> dict:
        log = super()._episode_log(ids, terminated, exploded)
        for name, sums in self.prompt_sums.items():
            # Like Episode_Reward/*: the episode's sum of r·dt over the full episode length, in [0, 1].
            log[f"Episode_Prompt/{name}"] = (sums[ids] / self.task_cfg.episode_length_s).mean().item()
            sums[ids] = 0.0
        return log

    # ----- the FB side -----
    def backward_observation(self) -> torch.Tensor:
        """(num_envs, sum(backward_widths)) float32: the `backward` group of the current state."""
        return self.observe_group(BACKWARD_GROUP)

    def backward_features(self, backward_obs: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """{term name: (..., width) float64 raw value} of `backward_obs` (default: the current state's)."""
        obs = self.backward_observation() if backward_obs is None else backward_obs
        return split_features(obs.double(), self.backward_terms, self.backward_widths)

    def prompt_reward(self, name: str) -> torch.Tensor:
        """(num_envs,) float64 reward in [0, 1] of the configured prompt `name` at the state the last
        step reached (for envs whose episode ended there, their final state, before the reset);
        before any step, of the current state. An exploded env's reward is 0."""
        if name not in self.prompt_functions:
            resolve_prompt(name, self.task_cfg.prompts)  # raises the UserError naming the known ones
        if name in self._step_prompt_rewards:
            return self._step_prompt_rewards[name]
        return self.prompt_functions[name](self.backward_features())

    def prompt_reward_of(self, name: str, backward_obs):
        """(...,) reward of the configured prompt `name` for stored backward observations
        (..., sum(backward_widths)), torch or numpy: what a reward prompt weighs B(s') by."""
        if name not in self.prompt_functions:
            resolve_prompt(name, self.task_cfg.prompts)
        obs = (
            backward_obs.double()
            if isinstance(backward_obs, torch.Tensor)
            else backward_obs.astype("float64")
        )
        return self.prompt_functions[name](split_features(obs, self.backward_terms, self.backward_widths))

    def expert_references(self) -> list[tuple[str, RobotReference]]:
        """The expert set, `task.expert_clips` less `task.heldout_clips`, at the control rate, by clip
        name: loaded once, for the clip starts and FB-CPR's expert rows alike."""
        if not hasattr(self, "_expert_references"):
            task = self.task_cfg
            paths = expand_clips(task.expert_clips, task.heldout_clips, "task.expert_clips")
            self._expert_references = [(path.stem, RobotReference.load(self, str(path))) for path in paths]
        return self._expert_references

    def expert_motions(self, window: int) -> ExpertMotions:
        """FB-CPR's expert set as backward rows, encoded in a scratch copy of this env (whose state
        they would otherwise overwrite)."""
        if not self.task_cfg.expert_clips:
            raise UserError("algo.cpr.enabled needs task.expert_clips (the expert motions)")
        scratch = type(self)(without_clip_starts(self.cfg), num_envs=ENCODE_ENVS)
        return ExpertMotions(encode_clips(scratch, self.expert_references()), window)

    def clip_reference(self, clip: str) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """One clip at the control rate: its backward rows (T, goal_dim), encoded in this env (its
        state is overwritten: reset it before stepping on), and its reference {joint_pos (T, J) in
        the policy's order, root_pos (T, 3), root_quat (T, 4) w x y z}, float64."""
        path = expand_clips([clip])[0]
        ref = RobotReference.load(self, str(path))
        rows = encode_reference(self, ref)
        return rows, {"joint_pos": ref.joint_pos, "root_pos": ref.root_pos, "root_quat": ref.root_quat}
