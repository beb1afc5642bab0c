"""The batched env core: PD targets, decimation, resets, timeouts, observation groups, noise.

Implements rsl-rl-lib's `VecEnv`, so its own OnPolicyRunner and PPO train it unmodified. A task
subclasses `LeggedEnv` and supplies reward terms (and optionally sensors and terminations); it never
touches a backend, only the batched torch tensors below.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from legged_rl.compose import UserError
from legged_rl.config import ObsTerm, TrainConfig
from legged_rl.envs import observations as obs_terms
from legged_rl.envs.backends import BackendViews, make_backend
from legged_rl.envs.commands import VelocityCommand
from legged_rl.envs.math import rotate_inverse, yaw_quat
from legged_rl.sim.model import (
    SensorRequest,
    apply_pd_gains,
    build_model,
    map_joints,
    resolve_asset,
    root_joint_adr,
)

RewardFn = Callable[["LeggedEnv"], torch.Tensor]


class LeggedEnv(VecEnv):
    """N legged robots on one backend. Tensors are (num_envs, ...); physics state is float64."""

    reward_functions: dict[str, RewardFn] = {}
    """Task-defined reward terms by name; the config's `rewards` picks and weights them."""

    def __init__(self, cfg: TrainConfig, num_envs: int | None = None) -> None:
        self.cfg = cfg
        self.robot_cfg, self.task_cfg = cfg.robot, cfg.task
        self.num_envs = num_envs or cfg.num_envs
        self.device = "cpu"
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.add_noise = True

        robot = self.robot_cfg
        self.model = build_model(resolve_asset(robot.mjcf), self.sensors())
        self.model.opt.timestep = robot.sim_dt_s
        self.joints = map_joints(self.model, robot.joint_names)
        n = len(robot.joint_names)
        for key in ("default_joint_pos", "kp", "kd", "torque_limit"):
            if len(getattr(robot, key)) != n:
                raise UserError(f"robot.{key} has {len(getattr(robot, key))} entries for {n} joints")
        apply_pd_gains(
            self.model, self.joints, np.array(robot.kp), np.array(robot.kd), np.array(robot.torque_limit)
        )
        self.root_qpos, self.root_dof = root_joint_adr(self.model)
        # MuJoCo would silently reset an unstable sim to its rest pose; keep the bad state visible
        # instead, so the env resets it itself and counts it.
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.backend = make_backend(cfg.backend, self.model, self.num_envs)

        self.views = BackendViews(self.backend)
        self.ctrl = torch.zeros(self.num_envs, self.model.nu, dtype=torch.float64)

        self.num_actions = n
        self.control_dt_s = robot.sim_dt_s * robot.decimation
        self.max_episode_length = int(round(self.task_cfg.episode_length_s / self.control_dt_s))
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.qpos_idx = torch.as_tensor(self.joints.qpos_adr)
        self.dof_idx = torch.as_tensor(self.joints.dof_adr)
        self.act_idx = torch.as_tensor(self.joints.actuator_ids)
        self.default_joint_pos = torch.tensor(robot.default_joint_pos, dtype=torch.float64)
        self.action_scale = robot.action_scale
        self.action = torch.zeros(self.num_envs, n, dtype=torch.float64)
        self.last_action = torch.zeros_like(self.action)
        self.prev_joint_vel = torch.zeros_like(self.action)
        self.commands = VelocityCommand(
            self.task_cfg.commands, self.num_envs, self.control_dt_s, self.generator
        )
        self.foot_sensor_idx = torch.as_tensor(
            [self.model.sensor(f"{s}_touch").adr[0] for s in robot.foot_sites], dtype=torch.long
        )
        self.feet_air_time = torch.zeros(self.num_envs, len(robot.foot_sites), dtype=torch.float64)

        self._check_obs_terms()
        self.reward_weights = dict(self.task_cfg.rewards)
        unknown = sorted(set(self.reward_weights) - set(self.reward_functions))
        if unknown:
            raise UserError(f"unknown reward terms {unknown} (known: {sorted(self.reward_functions)})")
        self.episode_sums = {k: torch.zeros(self.num_envs, dtype=torch.float64) for k in self.reward_weights}
        self.exploded_total = 0
        self.reset_all()

    # ----- what a task may override -----
    def sensors(self) -> list[SensorRequest]:
        """Sensors added to the model at build time: foot touch sensors for contacts and air time."""
        return [SensorRequest("touch", site, f"{site}_touch") for site in self.robot_cfg.foot_sites]

    def terminated(self) -> torch.Tensor:
        """A fall: base too low or tilted too far (both at once catch a robot sinking while upright)."""
        height = self.qpos[:, self.root_qpos + 2]
        tilt = torch.acos(torch.clamp(-self.projected_gravity[:, 2], -1.0, 1.0))
        return (height < self.robot_cfg.min_base_height_m) | (tilt > self.robot_cfg.max_tilt_rad)

    # ----- simulator state (torch views over the backend) -----
    @property
    def qpos(self) -> torch.Tensor:
        return self.views.qpos

    @property
    def qvel(self) -> torch.Tensor:
        return self.views.qvel

    @property
    def actuator_force(self) -> torch.Tensor:
        return self.views.actuator_force

    @property
    def sensordata(self) -> torch.Tensor:
        return self.views.sensordata

    # ----- derived state -----
    @property
    def base_quat(self) -> torch.Tensor:
        return self.qpos[:, self.root_qpos + 3 : self.root_qpos + 7]

    @property
    def projected_gravity(self) -> torch.Tensor:
        down = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(self.num_envs, 3)
        return rotate_inverse(self.base_quat, down)

    @property
    def joint_pos(self) -> torch.Tensor:
        return self.qpos[:, self.qpos_idx]

    @property
    def joint_vel(self) -> torch.Tensor:
        return self.qvel[:, self.dof_idx]

    @property
    def joint_torque(self) -> torch.Tensor:
        return self.actuator_force[:, self.act_idx]

    @property
    def foot_contact(self) -> torch.Tensor:
        return self.sensordata[:, self.foot_sensor_idx] > 1e-3

    # ----- VecEnv -----
    def get_observations(self) -> TensorDict:
        return TensorDict(
            {
                "policy": self._observe(self.task_cfg.policy_obs, noise=self.add_noise),
                "critic": self._observe(self.task_cfg.critic_obs, noise=False),
            },
            batch_size=[self.num_envs],
        )

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        self.action = actions.to(torch.float64)
        self.prev_joint_vel = self.joint_vel.clone()
        self.ctrl[:, self.act_idx] = self.default_joint_pos + self.action_scale * self.action
        self.backend.set_ctrl(self.ctrl.numpy())
        self.backend.step(self.robot_cfg.decimation)
        self.views.refresh()
        self.episode_length_buf += 1

        exploded = self._exploded()
        terminated = self.terminated() | exploded
        time_outs = (self.episode_length_buf >= self.max_episode_length) & ~terminated
        reward = self._reward(terminated & ~exploded, exploded)
        self.last_action = self.action.clone()
        self.commands.step()

        done = terminated | time_outs
        extras: dict = {"time_outs": time_outs.float(), "log": {}}
        done_ids = done.nonzero().squeeze(-1)
        if len(done_ids) > 0:
            extras["log"] = self._episode_log(done_ids, terminated, exploded)
            self._reset(done_ids)
        compile_s = getattr(self.backend, "compile_time_s", None)
        if compile_s is not None:  # MJX: the one-off jit compile time, reported in the run's log
            extras["log"]["Perf/mjx_compile_s"] = compile_s
        return self.get_observations(), reward.float(), done.float(), extras

    # ----- internals -----
    def _check_obs_terms(self) -> None:
        for term in self.task_cfg.policy_obs:
            if term.name not in obs_terms.DEPLOYABLE:
                raise UserError(f"policy observation '{term.name}' is not deployable on a real robot")
        for term in self.task_cfg.critic_obs:
            if term.name not in obs_terms.ALL_TERMS:
                raise UserError(f"unknown observation term '{term.name}'")

    def _observe(self, terms: list[ObsTerm], noise: bool) -> torch.Tensor:
        parts = []
        for term in terms:
            value = obs_terms.ALL_TERMS[term.name](self)
            if noise and term.noise > 0:
                u = torch.rand(value.shape, generator=self.generator, dtype=torch.float64)
                value = value + (2.0 * u - 1.0) * term.noise
            parts.append(torch.clamp(value * term.scale, -term.clip, term.clip))
        return torch.cat(parts, dim=-1).float()

    def _reward(self, fell: torch.Tensor, exploded: torch.Tensor) -> torch.Tensor:
        self._fell = fell
        total = torch.zeros(self.num_envs, dtype=torch.float64)
        for name, weight in self.reward_weights.items():
            term = self.reward_functions[name](self) * weight * self.control_dt_s
            term = torch.where(exploded, 0.0, term)  # an exploded state's terms are garbage, not signal
            self.episode_sums[name] += term
            total += term
        return total

    def _exploded(self) -> torch.Tensor:
        """Envs MuJoCo warned about this step, or whose state is not finite or absurdly fast."""
        bad = torch.from_numpy(self.backend.unstable())
        bad |= ~torch.isfinite(self.qpos).all(dim=1) | ~torch.isfinite(self.qvel).all(dim=1)
        bad |= (self.qvel.abs() > self.task_cfg.max_qvel).any(dim=1)
        return bad

    def _episode_log(self, ids: torch.Tensor, terminated: torch.Tensor, exploded: torch.Tensor) -> dict:
        log = {
            f"Episode_Reward/{name}": (sums[ids] / self.task_cfg.episode_length_s).mean().item()
            for name, sums in self.episode_sums.items()
        }
        log["Episode_Termination/fall"] = terminated[ids].float().mean().item()
        n_exploded = int(exploded.sum())
        self.exploded_total += n_exploded
        log["Env/exploded_resets_total"] = float(self.exploded_total)
        for sums in self.episode_sums.values():
            sums[ids] = 0.0
        return log

    def reset_all(self) -> None:
        self._reset(torch.arange(self.num_envs))

    def _reset(self, ids: torch.Tensor) -> None:
        """Reset envs to the default pose at a random heading, with small joint and velocity noise."""
        n = len(ids)
        robot, task = self.robot_cfg, self.task_cfg
        g = self.generator
        qpos = torch.from_numpy(self.model.qpos0).repeat(n, 1)
        qpos[:, self.root_qpos : self.root_qpos + 3] = torch.tensor(
            [0.0, 0.0, robot.init_base_height_m], dtype=torch.float64
        )
        yaw = (torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1) * torch.pi
        qpos[:, self.root_qpos + 3 : self.root_qpos + 7] = yaw_quat(yaw)
        noise = (
            torch.rand(n, self.num_actions, generator=g, dtype=torch.float64) * 2 - 1
        ) * task.reset_joint_noise_rad
        qpos[:, self.qpos_idx] = self.default_joint_pos + noise
        qvel = torch.zeros(n, self.model.nv, dtype=torch.float64)
        base_noise = (torch.rand(n, 6, generator=g, dtype=torch.float64) * 2 - 1) * task.reset_base_vel_noise
        qvel[:, self.root_dof : self.root_dof + 6] = base_noise
        self.backend.reset_to(ids.numpy(), qpos.numpy(), qvel.numpy())
        self.views.refresh()
        self.ctrl[ids.unsqueeze(1), self.act_idx] = self.default_joint_pos
        self.action[ids] = 0.0
        self.last_action[ids] = 0.0
        self.prev_joint_vel[ids] = 0.0
        self.feet_air_time[ids] = 0.0
        self.episode_length_buf[ids] = 0
        self.commands.resample(ids)
