"""Motion tracking (DeepMimic / BeyondMimic): follow one reference clip on the G1.

The reference is a command term (`MotionCommand`): it steps through the clip at the control rate,
starts episodes on the reference (reference-state initialisation, with start phases drawn where
the policy fails most: `AdaptiveStartSampler`), and says when the clip has run out. Rewards and
terminations are BeyondMimic's, registered terms the config chooses (`tasks/tracking/rewards.py`,
`tasks/tracking/terminations.py`, their math in `tasks.tracking.mdp`); the observation terms the
policy reads are the shared motion terms (`legged_rl.terms.observations`), so the evaluator computes
the same ones.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from legged_rl.config import REPO_ROOT, MotionConfig, TrainConfig
from legged_rl.contract.motion import REFERENCE_FIELDS
from legged_rl.envs.commands import CommandTerm
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.errors import UserError
from legged_rl.motion.cli import load_robot_clip
from legged_rl.motion.clip import MotionClip
from legged_rl.motion.lookup import resample
from legged_rl.sim.model import SensorRequest
from legged_rl.terms.quat import rotate_inverse
from tasks.tracking import mdp
from tasks.tracking.sampling import AdaptiveStartSampler


def load_reference(path: str) -> MotionClip:
    """A robot clip in any format the project reads (our NPZ, a G1 Moves CSV or the dataset's NPZ).
    Relative paths are tried against the repository, then the motion data folder."""
    p = Path(path)
    if not p.is_absolute() and (REPO_ROOT / p).exists():
        p = REPO_ROOT / p
    return load_robot_clip(p)[0]


class RobotReference:
    """A control-rate clip's root and joint trajectories as (T, .) float64 tensors (writable copies):
    root_pos, root_quat (w x y z), root_lin_vel, root_ang_vel (world frame), and joint_pos, joint_vel
    in the policy's joint order. What `reference_state` puts a robot in."""

    def __init__(self, clip: MotionClip, joint_names: list[str], source: str) -> None:
        missing = sorted(set(joint_names) - set(clip.joint_names))
        if missing:
            raise UserError(f"motion clip {source} lacks the policy joints {missing}")
        joints = [clip.joint_names.index(j) for j in joint_names]
        self.num_frames = clip.num_frames
        self.joint_pos = _tensor(clip.joint_pos[:, joints])
        self.joint_vel = _tensor(clip.joint_vel[:, joints])
        self.root_pos, self.root_quat = _tensor(clip.root_pos), _tensor(clip.root_quat)
        self.root_lin_vel, self.root_ang_vel = _tensor(clip.root_lin_vel), _tensor(clip.root_ang_vel)

    @classmethod
    def load(cls, env: LeggedEnv, path: str) -> RobotReference:
        """The clip at `path` (any `load_reference` format) resampled to env's control rate."""
        return cls(resample(load_reference(path), 1.0 / env.control_dt_s), env.robot_cfg.joint_names, path)


def _tensor(array: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.array(array, dtype=np.float64))  # a writable copy


def reference_state(
    env: LeggedEnv, qpos: torch.Tensor, ref: RobotReference, frames: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(qpos, qvel) of env's robot at `frames` of a reference (a `RobotReference`, or anything with
    its tensors). `qpos` (n, nq) gives everything else (joints outside the policy); it is written in
    place."""
    root, dof = env.root_qpos, env.root_dof
    qpos[:, root : root + 3] = ref.root_pos[frames]
    qpos[:, root + 3 : root + 7] = ref.root_quat[frames]
    qpos[:, env.qpos_idx] = ref.joint_pos[frames]
    qvel = torch.zeros(len(frames), env.model.nv, dtype=torch.float64)
    qvel[:, dof : dof + 3] = ref.root_lin_vel[frames]
    # A free joint's angular velocity is in the body frame; the clip's is in the world frame.
    qvel[:, dof + 3 : dof + 6] = rotate_inverse(ref.root_quat[frames], ref.root_ang_vel[frames])
    qvel[:, env.dof_idx] = ref.joint_vel[frames]
    return qpos, qvel


class MotionCommand(CommandTerm):
    """The reference at each env's current frame, on the control-rate grid of the clip.

    Attributes the shared motion observation terms read: ref_joint_pos, ref_joint_vel (N, J) in the
    policy's joint order; ref_anchor_pos_w (N, 3), ref_anchor_quat_w (N, 4); robot_anchor_pos_w,
    robot_anchor_quat_w (the robot's anchor body now)."""

    kind = "motion"

    def __init__(self, env: TrackingTask, cfg: MotionConfig) -> None:
        self.env, self.cfg = env, cfg
        self.num_envs = env.num_envs
        clip = resample(load_reference(cfg.clip), 1.0 / env.control_dt_s)
        if clip.num_frames < 2:
            raise UserError(f"motion clip {cfg.clip} is shorter than two control steps")
        self.clip = clip
        ref = RobotReference(clip, env.robot_cfg.joint_names, cfg.clip)
        bodies = env.tracked_bodies
        unknown = sorted(set(bodies) - set(clip.body_names))
        if unknown:
            raise UserError(f"motion clip {cfg.clip} has no bodies {unknown}")
        body_idx = [clip.body_names.index(b) for b in bodies]
        self.joint_pos, self.joint_vel = ref.joint_pos, ref.joint_vel
        self.root_pos, self.root_quat = ref.root_pos, ref.root_quat
        self.root_lin_vel, self.root_ang_vel = ref.root_lin_vel, ref.root_ang_vel
        self.body_pos = _tensor(clip.body_pos[:, body_idx])  # (T, B, 3), B = env.tracked_bodies
        self.body_quat = _tensor(clip.body_quat[:, body_idx])
        self.body_lin_vel = _tensor(clip.body_lin_vel[:, body_idx])
        self.body_ang_vel = _tensor(clip.body_ang_vel[:, body_idx])
        self.num_frames = clip.num_frames
        self.frame = torch.zeros(self.num_envs, dtype=torch.long)
        self.start_bin = torch.zeros(self.num_envs, dtype=torch.long)
        self.started = torch.zeros(self.num_envs, dtype=torch.bool)
        self.span_s = (self.num_frames - 1) * env.control_dt_s
        bins = AdaptiveStartSampler.bins_for_duration(self.span_s, cfg.bin_s)
        self.sampler = AdaptiveStartSampler(
            bins,
            alpha=cfg.sampler_alpha,
            uniform_share=cfg.sampler_uniform_share,
            kernel_lambda=cfg.sampler_kernel_lambda,
            kernel_size=cfg.sampler_kernel_size,
            generator=env.generator,
            mode=cfg.start,
        )

    # ----- the reference now (what observations and rewards read) -----
    @property
    def ref_joint_pos(self) -> torch.Tensor:
        return self.joint_pos[self.frame]

    @property
    def ref_joint_vel(self) -> torch.Tensor:
        return self.joint_vel[self.frame]

    @property
    def ref_body_pos_w(self) -> torch.Tensor:
        return self.body_pos[self.frame]

    @property
    def ref_body_quat_w(self) -> torch.Tensor:
        return self.body_quat[self.frame]

    @property
    def ref_anchor_pos_w(self) -> torch.Tensor:
        return self.body_pos[self.frame, 0]

    @property
    def ref_anchor_quat_w(self) -> torch.Tensor:
        return self.body_quat[self.frame, 0]

    @property
    def robot_anchor_pos_w(self) -> torch.Tensor:
        return self.env.body_pos_w[:, 0]

    @property
    def robot_anchor_quat_w(self) -> torch.Tensor:
        return self.env.body_quat_w[:, 0]

    # ----- CommandTerm -----
    def step(self) -> None:
        self.frame = torch.clamp(self.frame + 1, max=self.num_frames - 1)

    def finished(self) -> torch.Tensor:
        return self.frame >= self.num_frames - 1

    def planar_velocity(self, ids: torch.Tensor) -> torch.Tensor:
        return rotate_inverse(self.root_quat[self.frame[ids]], self.root_lin_vel[self.frame[ids]])[:, :2]

    def reset_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reference-state initialisation: the clip's state at a sampled start, with small noise."""
        ended = ids[self.started[ids]]
        if len(ended) > 0:  # the episodes that ended here tell the sampler where the policy fails
            self.sampler.update(self.start_bin[ended], self.env.terminations[ended])
        n, cfg = len(ids), self.cfg
        times = self.sampler.sample_times(n, self.span_s)
        frames = torch.clamp(torch.round(times / self.env.control_dt_s).long(), 0, self.num_frames - 2)
        self.frame[ids] = frames
        self.start_bin[ids] = torch.clamp((times / cfg.bin_s).long(), max=self.sampler.num_bins - 1)
        return self.noisy_reference_state(ids, frames)

    def noisy_reference_state(
        self, ids: torch.Tensor, frames: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(qpos, qvel) of envs `ids` on reference `frames`, with the config's joint and base-velocity
        noise."""
        env, cfg, g, n = self.env, self.cfg, self.env.generator, len(ids)
        qpos, qvel = reference_state(env, env.default_reset_state(ids)[0], self, frames)
        qpos[:, env.qpos_idx] += (
            torch.rand(n, env.num_actions, generator=g, dtype=torch.float64) * 2 - 1
        ) * cfg.init_joint_noise_rad
        base_noise = (torch.rand(n, 6, generator=g, dtype=torch.float64) * 2 - 1) * cfg.init_base_vel_noise
        qvel[:, env.root_dof : env.root_dof + 6] += base_noise
        return qpos, qvel

    def reset(self, ids: torch.Tensor) -> None:
        self.started[ids] = True

    def contract(self) -> dict:
        """The reference travels inside the exported policy: every frame the evaluator needs."""
        env = self.env
        return {
            "kind": self.kind,
            "params": {
                "fps": 1.0 / env.control_dt_s,
                "anchor_body": env.tracked_bodies[0],
                "body_names": list(env.tracked_bodies),
                "end_effector_bodies": list(self.cfg.end_effector_bodies),
                "anchor_height_limit_m": env.task_cfg.anchor_height_limit_m,
                "anchor_gravity_limit": env.task_cfg.anchor_gravity_limit,
                "end_effector_height_limit_m": env.task_cfg.end_effector_height_limit_m,
                "clip": {
                    k: self.clip.header.get(k, "") for k in ("source", "licence", "attribution", "made_by")
                },
                "reference": {k: v.tolist() for k, v in self.embedded_reference().items()},
            },
        }

    def embedded_reference(self) -> dict:
        """The arrays (T, ...) the exported contract carries, by `REFERENCE_FIELDS` name: the clip."""
        return {name: getattr(self, name) for name in REFERENCE_FIELDS}

    def episode_log(self, ids: torch.Tensor, terminated: torch.Tensor) -> dict:
        """The start sampler's spread (entropy 1: uniform) and its most drawn bin."""
        return {f"Sampling/{key.removeprefix('sampling_')}": v for key, v in self.sampler.metrics().items()}

    def state_dict(self) -> dict:
        return {"sampler": self.sampler.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.sampler.load_state_dict(state["sampler"])


class TrackingTask(LeggedEnv):
    """Track one clip with the whole body; the anchor body is `task.motion.anchor_body`."""

    def __init__(self, cfg: TrainConfig, num_envs: int | None = None) -> None:
        motion = cfg.task.motion
        rest = [b for b in motion.body_names if b != motion.anchor_body]
        self.tracked_bodies = [motion.anchor_body, *rest]
        """Anchor first, then the other tracked bodies: the B axis of every body tensor."""
        unknown = sorted(set(motion.end_effector_bodies) - set(self.tracked_bodies))
        if unknown:
            raise UserError(f"task.motion.end_effector_bodies {unknown} are not in task.motion.body_names")
        self.end_effector_idx = torch.as_tensor(
            [self.tracked_bodies.index(b) for b in motion.end_effector_bodies]
        )
        super().__init__(cfg, num_envs)

    def make_command(self) -> MotionCommand:
        return MotionCommand(self, self.task_cfg.motion)

    def sensors(self) -> list[SensorRequest]:
        kinds = ("body_pos", "body_quat", "body_linvel", "body_angvel")
        extra = [SensorRequest(k, b, f"{b}_{k}") for b in self.tracked_bodies for k in kinds]
        return [*super().sensors(), *extra]

    def _body_columns(self, kind: str, dim: int) -> torch.Tensor:
        if not hasattr(self, "_body_cols"):
            self._body_cols = {}
        if kind not in self._body_cols:
            self._body_cols[kind] = self._sensor_adr([f"{b}_{kind}" for b in self.tracked_bodies], dim)
        return self._body_cols[kind]

    # ----- the robot's tracked bodies, world frame, (num_envs, B, ...) -----
    @property
    def body_pos_w(self) -> torch.Tensor:
        return self.sensordata[:, self._body_columns("body_pos", 3)]

    @property
    def body_quat_w(self) -> torch.Tensor:
        return self.sensordata[:, self._body_columns("body_quat", 4)]

    @property
    def body_lin_vel_w(self) -> torch.Tensor:
        return self.sensordata[:, self._body_columns("body_linvel", 3)]

    @property
    def body_ang_vel_w(self) -> torch.Tensor:
        return self.sensordata[:, self._body_columns("body_angvel", 3)]

    def body_targets(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The reference bodies re-anchored at the robot's anchor (BeyondMimic's relative targets)."""
        m = self.commands
        return mdp.relative_body_targets(
            m.ref_anchor_pos_w,
            m.ref_anchor_quat_w,
            m.ref_body_pos_w,
            m.ref_body_quat_w,
            self.body_pos_w[:, 0],
            self.body_quat_w[:, 0],
        )


# ----- privileged observation terms (critic) -----
def robot_body_pos_b(env: TrackingTask) -> torch.Tensor:
    return mdp.body_pos_in_robot_anchor_frame(env.body_pos_w[:, 0], env.body_quat_w[:, 0], env.body_pos_w)


def robot_body_ori_b(env: TrackingTask) -> torch.Tensor:
    return mdp.body_ori_in_robot_anchor_frame(env.body_quat_w[:, 0], env.body_quat_w)


TrackingTask.observation_functions = {f.__name__: f for f in (robot_body_pos_b, robot_body_ori_b)}
