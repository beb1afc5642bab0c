"""The batched env core: PD targets, decimation, resets, timeouts, observation groups, noise.

Implements rsl-rl-lib's `VecEnv`, so its own OnPolicyRunner and PPO train it unmodified. A task
subclasses `LeggedEnv` and supplies its command term (and optionally sensors); its config chooses the
reward and termination terms (`legged_rl.terms.registry`), which the core runs. A task never touches
a backend, only the batched torch tensors below.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import mujoco
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from legged_rl.config import ObsGroup, ObsTerm, RobotConfig, TrainConfig
from legged_rl.envs import observations as obs_terms
from legged_rl.envs.backends import BackendViews, make_backend
from legged_rl.envs.commands import CommandTerm
from legged_rl.envs.height_map import HeightMapSensor
from legged_rl.envs.history import ObservationHistory
from legged_rl.envs.randomization import ActionDelay, ModelRandomizer, Pushes
from legged_rl.envs.terrain import EnvTerrain, scan_grid
from legged_rl.errors import UserError
from legged_rl.sim.model import (
    HeldJoints,
    JointMap,
    SensorRequest,
    build_model,
    held_joints,
    home_qpos,
    lock_joints,
    prepare_model,
    resolve_asset,
    root_joint_adr,
)
from legged_rl.terms.height_map import MAP_TERMS
from legged_rl.terms.quat import rotate_inverse, yaw_quat
from legged_rl.terms.registry import REWARDS, TERMINATIONS, BoundTerm, reward_choices, termination_choices

ObservationFn = Callable[["LeggedEnv"], torch.Tensor]


class LeggedEnv(VecEnv):
    """N legged robots on one backend. Tensors are (num_envs, ...); physics state is float64."""

    observation_functions: dict[str, ObservationFn] = {}
    """Task-defined privileged observation terms (critic, teachers) on top of the shared ones."""

    def __init__(self, cfg: TrainConfig, num_envs: int | None = None) -> None:
        self.cfg = cfg
        self.robot_cfg, self.task_cfg = cfg.robot, cfg.task
        self.num_envs = num_envs or cfg.num_envs
        self.device = "cpu"
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.add_noise = True

        robot = self.robot_cfg
        n = len(robot.joint_names)
        for key in ("default_joint_pos", "kp", "kd", "torque_limit"):
            if len(getattr(robot, key)) != n:
                raise UserError(f"robot.{key} has {len(getattr(robot, key))} entries for {n} joints")
        if robot.foot_bodies and len(robot.foot_bodies) != len(robot.foot_sites):
            raise UserError("robot.foot_bodies must name one body per entry of robot.foot_sites")
        self.terrain = EnvTerrain(cfg.terrain, self.num_envs, self.generator)
        # MuJoCo's subtree contact sensor has no MJX version: self-collisions are counted on native.
        self._senses_self_contact = cfg.backend.name == "native"
        self.model, self.joints, self.held = prepare_robot_model(
            robot, self.sensors(), edit=self.terrain.edit_spec
        )
        self.root_qpos, self.root_dof = root_joint_adr(self.model)
        # MuJoCo would silently reset an unstable sim to its rest pose; keep the bad state visible
        # instead, so the env resets it itself and counts it.
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.backend = make_backend(cfg.backend, self.model, self.num_envs)

        self.views = BackendViews(self.backend)
        # Every actuator starts at its joint's home pose; the policy's joints then follow the policy,
        # the others (e.g. a humanoid's arms in a legs-only config) stay held there.
        home = torch.from_numpy(home_qpos(self.model))
        actuator_qpos = self.model.jnt_qposadr[self.model.actuator_trnid[:, 0]]  # joint actuators
        self.ctrl = home[actuator_qpos].repeat(self.num_envs, 1)
        free = np.flatnonzero(self.model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0]
        self.base_body = int(self.model.jnt_bodyid[free])

        self.num_actions = n
        self.control_dt_s = robot.sim_dt_s * robot.decimation
        self.max_episode_length = int(round(self.task_cfg.episode_length_s / self.control_dt_s))
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.qpos_idx = torch.as_tensor(self.joints.qpos_adr)
        self.dof_idx = torch.as_tensor(self.joints.dof_adr)
        # Joints usually sit in one run of qpos/qvel: a slice is a view, fancy indexing a gather
        # (several ms per call over the backend's strided rows at 1024 envs).
        self._qpos_sel, self._dof_sel = _as_slice(self.qpos_idx), _as_slice(self.dof_idx)
        self.act_idx = torch.as_tensor(self.joints.actuator_ids)
        self.default_joint_pos = torch.tensor(robot.default_joint_pos, dtype=torch.float64)
        self.action_scale = torch.tensor(robot.action_scales(), dtype=torch.float64)
        self.action = torch.zeros(self.num_envs, n, dtype=torch.float64)
        self.last_action = torch.zeros_like(self.action)
        self.prev_joint_vel = torch.zeros_like(self.action)
        self.commands = self.make_command()
        self.foot_contact_idx = self._sensor_adr([f"{b}_contact" for b in robot.foot_bodies], 1)
        self.foot_pos_idx = self._sensor_adr([f"{s}_pos" for s in robot.foot_sites], 3)
        self.foot_vel_idx = self._sensor_adr([f"{s}_linvel" for s in robot.foot_sites], 3)
        self.undesired_idx = self._sensor_adr([f"{b}_contact" for b in robot.undesired_contact_bodies], 1)
        self.self_contact_idx = self._sensor_adr(
            ["robot_self_contact"] if self._senses_self_contact else [], 1
        )
        joint_ids = self.model.dof_jntid[self.joints.dof_adr]
        self.joint_range = torch.from_numpy(self.model.jnt_range[joint_ids].copy())

        rand = self.task_cfg.randomization
        randomizer = ModelRandomizer(rand, self.model, self.joints, self.base_body)
        self.physics_params = randomizer.apply(self.backend, self.num_envs, self.generator)
        self.action_delay = ActionDelay(rand, self.num_envs, n, self.generator)
        self.pushes = Pushes(rand, self.num_envs, self.control_dt_s, self.generator)

        self.height_scan_points = scan_grid(self.task_cfg.height_scan)
        """(P, 2) height-scan sample points in the base's yaw frame."""
        self.physics_version = 0
        """Counts the changes of the physics state (`_refresh_views`)."""
        reads_map = any(t.name in MAP_TERMS for g in self.observation_groups.values() for t in g.terms)
        self.height_map = HeightMapSensor(self.task_cfg.height_map, self, active=reads_map)
        """The elevation map's rays and its training errors (`legged_rl/envs/height_map.py`)."""

        self._check_obs_terms()
        # The config's reward and termination terms (`legged_rl.terms.registry`), built for this env;
        # a weight of 0 switches a reward term off: it is not built or computed at all.
        choices = reward_choices(self.task_cfg.rewards)
        self.reward_weights = {name: choice.weight for name, choice in choices.items()}
        self.reward_terms: dict[str, BoundTerm] = REWARDS.bind(
            self,
            {name: choice.params for name, choice in choices.items()},
            {name: choice.term for name, choice in choices.items()},
        )
        """The weighted reward terms by name, parameters bound: term(env) -> (num_envs,) float64."""
        terminations = self.task_cfg.terminations
        if terminations is None:  # a config that names none (saved before they were config lines)
            terminations = dict.fromkeys(self.task_cfg.default_terminations, {})
        self.termination_terms: dict[str, BoundTerm] = TERMINATIONS.bind(
            self, termination_choices(terminations)
        )
        """The termination terms by name: term(env) -> (num_envs,) bool; any one ends an episode."""
        self.terminations = torch.zeros(self.num_envs, dtype=torch.bool)
        """(num_envs,) bool: envs that terminated (fell or exploded) this step; reward terms read it."""
        self.termination_flags: dict[str, torch.Tensor] = {}
        """Each termination term's (num_envs,) bool flags at the last `terminated()`."""
        self.episode_sums = {k: torch.zeros(self.num_envs, dtype=torch.float64) for k in self.reward_weights}
        self.exploded_total = 0
        self.histories: dict[str, ObservationHistory] = {}
        """The rolling frames of each group with a history (`<name>_history`), by group name."""
        self.reset_all()
        self._check_group_shapes()
        for name, group in self.observation_groups.items():
            if group.history_length > 1:
                frame = self.observe_group(name, noise=self.add_noise)
                self.histories[name] = ObservationHistory(self.num_envs, group.history_length, frame.shape[1])
                self.histories[name].push(frame)

    # ----- what a task may override -----
    def make_command(self) -> CommandTerm:
        """The task's command term (velocity commands, a motion reference, ...)."""
        raise NotImplementedError(f"{type(self).__name__} must say which command term it uses")

    def sensors(self) -> list[SensorRequest]:
        """Sensors added at build time: foot contact, position and velocity; undesired contacts."""
        robot = self.robot_cfg
        return [
            *(SensorRequest("body_touch", body, f"{body}_contact") for body in robot.foot_bodies),
            *(SensorRequest("framepos", site, f"{site}_pos") for site in robot.foot_sites),
            *(SensorRequest("framelinvel", site, f"{site}_linvel") for site in robot.foot_sites),
            *(
                SensorRequest("body_touch", body, f"{body}_contact")
                for body in robot.undesired_contact_bodies
            ),
            *([SensorRequest("self_contact", "", "robot_self_contact")] if self._senses_self_contact else []),
        ]

    def terminated(self) -> torch.Tensor:
        """(num_envs,) bool: where any of `task.terminations` fires (a fall, a tracking failure);
        time-outs are not terminations."""
        # Each term's flags are kept for the episode log, which tells a fall from a step into a gap.
        self.termination_flags = {name: term(self) for name, term in self.termination_terms.items()}
        done = torch.zeros(self.num_envs, dtype=torch.bool)
        for fired in self.termination_flags.values():
            done |= fired
        return done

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
    def base_ang_vel(self) -> torch.Tensor:
        """(num_envs, 3) base angular velocity in the base frame (a free joint's qvel is local)."""
        return self.qvel[:, self.root_dof + 3 : self.root_dof + 6]

    @property
    def episode_time_s(self) -> torch.Tensor:
        """(num_envs,) seconds since each env's episode started."""
        return self.episode_length_buf.double() * self.control_dt_s

    @property
    def gait_period_s(self) -> float:
        return self.task_cfg.gait_period_s

    @property
    def velocity_command(self) -> torch.Tensor:
        """(num_envs, 3) the velocity command (vx, vy, yaw rate), for velocity tasks."""
        return self.commands.command

    @property
    def motion(self):
        """The motion reference at the current step, for trackers (see the shared motion terms)."""
        return self.commands

    @property
    def fell(self) -> torch.Tensor:
        """(num_envs,) bool: envs a termination term ended this step (not exploded)."""
        return self._fell

    @property
    def projected_gravity(self) -> torch.Tensor:
        down = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(self.num_envs, 3)
        return rotate_inverse(self.base_quat, down)

    @property
    def joint_pos(self) -> torch.Tensor:
        return self.qpos[:, self._qpos_sel]

    @property
    def joint_vel(self) -> torch.Tensor:
        return self.qvel[:, self._dof_sel]

    @property
    def joint_torque(self) -> torch.Tensor:
        return self.actuator_force[:, self.act_idx]

    @property
    def base_pos(self) -> torch.Tensor:
        return self.qpos[:, self.root_qpos : self.root_qpos + 3]

    # The elevation map's rays as the shared `height_map` terms read them (noise-free).
    @property
    def map_surface_z(self) -> torch.Tensor:
        return self.height_map.cast()[0]

    @property
    def map_hit(self) -> torch.Tensor:
        return self.height_map.cast()[1]

    @property
    def map_offset_m(self) -> float:
        return self.task_cfg.height_map.offset_m

    @property
    def map_fill_m(self) -> float:
        return self.task_cfg.height_map.fill_m

    @property
    def foot_contact(self) -> torch.Tensor:
        """(num_envs, feet) bool: the foot body presses on something (normal force over the threshold)."""
        return self.sensordata[:, self.foot_contact_idx] > self.robot_cfg.contact_threshold_n

    @property
    def foot_pos(self) -> torch.Tensor:
        """(num_envs, feet, 3) world positions of the foot sites."""
        return self.sensordata[:, self.foot_pos_idx]

    @property
    def foot_vel(self) -> torch.Tensor:
        """(num_envs, feet, 3) world linear velocities of the foot sites."""
        return self.sensordata[:, self.foot_vel_idx]

    @property
    def base_height_above_ground(self) -> torch.Tensor:
        """(num_envs,) base height above the terrain under it; a tile's floor may lie below z = 0."""
        return self.base_pos[:, 2] - self.terrain.height_at(self.base_pos[:, :2])

    @property
    def foot_height(self) -> torch.Tensor:
        """(num_envs, feet) height of each foot site above the terrain under it."""
        pos = self.foot_pos
        return pos[..., 2] - self.terrain.height_at(pos[..., :2])

    @property
    def undesired_contacts(self) -> torch.Tensor:
        """(num_envs, bodies) bool: bodies that should never touch anything do."""
        return self.sensordata[:, self.undesired_idx] > self.robot_cfg.contact_threshold_n

    @property
    def self_contacts(self) -> torch.Tensor:
        """(num_envs,) number of contacts between the robot's own bodies (native backend only)."""
        if not self._senses_self_contact:
            raise UserError("self-collision sensing needs backend=native (MJX has no subtree contact sensor)")
        return self.sensordata[:, self.self_contact_idx[0]]

    @property
    def gait_phase(self) -> torch.Tensor:
        """(num_envs,) position in the stride clock, in [0, 1)."""
        return torch.remainder(self.episode_time_s / self.task_cfg.gait_period_s, 1.0)

    # ----- VecEnv -----
    def get_observations(self) -> TensorDict:
        """Every group of `task.observations` by name (`policy`, `critic`, ...): (N, width), or
        (N, C, H, W) for a 2-D group; and `<name>_history` (its last frames, oldest first) for each
        group with a history."""
        return self._observations(self._frames(noise=self.add_noise))

    @property
    def observation_groups(self) -> dict[str, ObsGroup]:
        """The task's observation groups by name (`task.observations`)."""
        return self.task_cfg.observations

    def observe_group(self, name: str, noise: bool = False) -> torch.Tensor:
        """(num_envs, width) float32 frame of group `name` (a 2-D group's cells flat, channel after
        channel); `noise`: with its terms' noise, where the group has noise on."""
        group = self.observation_groups[name]
        return self._observe(group.terms, noise=noise and group.noise)

    def term_widths(self, terms: list[ObsTerm]) -> list[int]:
        """How many values each of `terms` gives per env, in order."""
        by_name = self.observation_terms
        return [int(by_name[term.name](self).reshape(self.num_envs, -1).shape[1]) for term in terms]

    def _frames(self, noise: bool) -> dict[str, torch.Tensor]:
        """One flat frame per group, in declaration order (the order noise is drawn in)."""
        return {name: self.observe_group(name, noise) for name in self.observation_groups}

    def _observations(self, frames: dict[str, torch.Tensor], final: bool = False) -> TensorDict:
        """The groups of `frames` in their shapes, with each history group. `final`: a terminal
        observation, whose history includes its frame though it is never pushed."""
        groups = {}
        for name, frame in frames.items():
            shape = tuple(self.observation_groups[name].shape)
            groups[name] = _grid(frame, shape) if shape else frame
            history = self.histories.get(name)
            if history is not None:
                stacked = history.peek(frame) if final else history.flat()
                if shape:  # the frames' channels one after another: (N, H * C, height, width)
                    stacked = stacked.reshape(self.num_envs, -1, *shape[1:])
                groups[f"{name}_history"] = stacked
        return TensorDict(groups, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        self.action = actions.to(torch.float64)
        self.prev_joint_vel = self.joint_vel.clone()
        applied = self.action_delay(self.action)
        self.ctrl[:, self.act_idx] = self.default_joint_pos + self.action_scale * applied
        self.backend.set_ctrl(self.ctrl.numpy())
        self.backend.step(self.robot_cfg.decimation)
        self._refresh_views()
        self.height_map.update()
        self.episode_length_buf += 1

        exploded = self._exploded()
        terminated = self.terminated() | exploded
        self.terminations = terminated
        time_outs = (self.episode_length_buf >= self.max_episode_length) | self.commands.finished()
        time_outs &= ~terminated
        reward = self._reward(terminated & ~exploded, exploded)
        self.last_action = self.action.clone()
        self.commands.step()
        self._push(self.pushes.due())

        done = terminated | time_outs
        extras: dict = {"time_outs": time_outs.float(), "log": {}}
        done_ids = done.nonzero().squeeze(-1)
        if len(done_ids) > 0:
            # The true last observation of the ended episodes, before their reset overwrites it:
            # what an off-policy learner bootstraps from at a timeout (gymnasium's `final_obs`).
            # Noise-free, so recording it draws nothing from the env's random stream.
            extras["final_observation"] = self._observations(self._frames(noise=False), final=True)[done_ids]
            extras["final_observation_ids"] = done_ids
            extras["log"] = self._episode_log(done_ids, terminated, exploded)
            self._reset(done_ids)
        compile_s = getattr(self.backend, "compile_time_s", None)
        if compile_s is not None:  # MJX: the one-off jit compile time, reported in the run's log
            extras["log"]["Perf/mjx_compile_s"] = compile_s
        frames = self._frames(noise=self.add_noise)
        for name, history in self.histories.items():
            history.push(frames[name])
        return self._observations(frames), reward.float(), done.float(), extras

    # ----- internals -----
    @property
    def observation_terms(self) -> dict[str, ObservationFn]:
        """Every term this env can compute: the shared deployable ones, the env's privileged truths
        and the task's own."""
        return {**obs_terms.ALL_TERMS, **self.observation_functions}

    def _check_obs_terms(self) -> None:
        task = self.task_cfg
        known = self.observation_terms
        if "policy" not in self.observation_groups:
            raise UserError("the task has no policy group (task.observations.policy: what the actor reads)")
        for name, group in self.observation_groups.items():
            where = f"task.observations.{name}"
            if not group.terms:
                raise UserError(f"{where} has no terms")
            base = self.observation_groups.get(name.removesuffix("_history"))
            if name.endswith("_history") and base is not None and base.history_length > 1:
                raise UserError(f"{where}: the name is {name.removesuffix('_history')}'s history group")
            for term in group.terms:
                if term.name not in known:
                    raise UserError(f"unknown observation term '{term.name}' in {where}")
                kind = obs_terms.command_kind_of(term.name)
                if kind is not None and kind != self.commands.kind:
                    raise UserError(
                        f"observation term '{term.name}' reads a {kind} command;"
                        f" this task's command is {self.commands.kind}"
                    )
        for term in self.observation_groups["policy"].terms:
            if term.name not in obs_terms.DEPLOYABLE and not task.privileged_policy:
                raise UserError(
                    f"policy observation '{term.name}' is not deployable on a real robot"
                    " (a teacher task sets task.privileged_policy=true)"
                )

    def _check_group_shapes(self) -> None:
        """Each 2-D group's terms fill whole H x W channels, C of them (read from a reset state)."""
        for name, group in self.observation_groups.items():
            if group.shape:
                c, h, w = group.shape
                widths = self.term_widths(group.terms)
                if sum(widths) != h * w * c or any(width % (h * w) for width in widths):
                    raise UserError(
                        f"task.observations.{name}.shape {list(group.shape)}: its terms give {widths}"
                        f" values, not whole {h}x{w} channels adding up to {c}"
                    )

    def _observe(self, terms: list[ObsTerm], noise: bool) -> torch.Tensor:
        terms_by_name = self.observation_terms
        parts = []
        for term in terms:
            if noise and term.name in MAP_TERMS:  # the map as the robot reads it: lag, drift, dropout
                value = self.height_map.reading(term.name)
            else:
                value = terms_by_name[term.name](self)
            if noise and term.noise > 0:
                u = torch.rand(value.shape, generator=self.generator, dtype=torch.float64)
                value = value + (2.0 * u - 1.0) * term.noise
            value = torch.clamp(value * term.scale, -term.clip, term.clip)
            parts.append(value.reshape(self.num_envs, -1))  # a term may give a map (N, H, W)
        return torch.cat(parts, dim=-1).float()

    def _reward(self, fell: torch.Tensor, exploded: torch.Tensor) -> torch.Tensor:
        self._fell = fell
        total = torch.zeros(self.num_envs, dtype=torch.float64)
        fall_cost = torch.zeros(self.num_envs, dtype=torch.float64)
        for name, weight in self.reward_weights.items():  # weight-0 terms are not in here
            term = self.reward_terms[name](self) * weight * self.control_dt_s
            term = torch.where(exploded, 0.0, term)  # an exploded state's terms are garbage, not signal
            self.episode_sums[name] += term
            if name == "termination":
                fall_cost += term
            else:
                total += term
        if self.task_cfg.only_positive_rewards:
            total = torch.clamp(total, min=0.0)
        return total + fall_cost

    def _sensor_adr(self, names: list[str], dim: int) -> torch.Tensor:
        """sensordata columns of the named sensors: (len(names),) for scalars, else (len(names), dim)."""
        start = torch.as_tensor([int(self.model.sensor(name).adr[0]) for name in names], dtype=torch.long)
        return start if dim == 1 else start[:, None] + torch.arange(dim)

    def _refresh_views(self) -> None:
        """The physics state changed (a step, a push, a reset): re-read it, and count the change so
        that what is computed from it once per state (the elevation map's rays) is cast again."""
        self.views.refresh()
        self.physics_version += 1

    def _push(self, ids: torch.Tensor) -> None:
        """Kick the base's planar velocity (world frame) of envs `ids`."""
        if len(ids) == 0:
            return
        qvel = self.qvel[ids].clone()
        qvel[:, self.root_dof : self.root_dof + 2] += self.pushes.kick(len(ids))
        self.backend.set_qvel(ids.numpy(), qvel.numpy())
        self._refresh_views()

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
        # Per termination term, the share of the ended episodes it ended (time-outs end the rest).
        for name, fired in self.termination_flags.items():
            log[f"Episode_Termination/{name}"] = fired[ids].float().mean().item()
        log["Episode/length_s"] = (self.episode_length_buf[ids].double() * self.control_dt_s).mean().item()
        if self.terrain.curriculum is not None:
            log["Curriculum/terrain_level"] = self.terrain.curriculum.mean_level()
        n_exploded = int(exploded.sum())
        self.exploded_total += n_exploded
        log["Env/exploded_resets_total"] = float(self.exploded_total)
        log |= self.commands.episode_log(ids, terminated)
        for sums in self.episode_sums.values():
            sums[ids] = 0.0
        return log

    # ----- what a checkpoint keeps -----
    def state_dict(self) -> dict:
        """The env state a resumed run goes on from (tensors and plain data): each env's terrain
        curriculum row, and the command term's own state (e.g. a tracker's failure statistics)."""
        state = {}
        if self.terrain.curriculum is not None:
            state["terrain_levels"] = torch.from_numpy(self.terrain.curriculum.levels.copy())
        commands = self.commands.state_dict()
        if commands:
            state["commands"] = commands
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restore a `state_dict()`. Curriculum rows apply from each env's next reset; with another
        env count, the saved rows are drawn from at random, so their spread is kept."""
        curriculum = self.terrain.curriculum
        if "terrain_levels" in state and curriculum is not None:
            levels = np.clip(np.asarray(state["terrain_levels"]), 0, curriculum.num_levels - 1)
            if len(levels) != curriculum.num_envs:
                levels = curriculum.rng.choice(levels, size=curriculum.num_envs)
            curriculum.levels[:] = levels
        if "commands" in state:
            self.commands.load_state_dict(state["commands"])

    def reset_all(self) -> None:
        self._reset(torch.arange(self.num_envs))

    def _reset(self, ids: torch.Tensor) -> None:
        """Reset envs `ids` to the state their command asks for (a tracker's reference) or else to
        the default pose; then reset every per-env buffer, the stateful reward terms and the command."""
        self.terrain.update_curriculum(
            ids, self.base_pos[ids, :2], self.commands.planar_velocity(ids), self.task_cfg.episode_length_s
        )
        state = self.commands.reset_state(ids)
        qpos, qvel = state if state is not None else self.default_reset_state(ids)
        self.reset_to_state(ids, qpos, qvel)
        self.commands.reset(ids)
        self.height_map.reset(ids)

    def default_reset_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(qpos, qvel) of the default pose at a random heading, with small joint and velocity noise."""
        n = len(ids)
        robot, task = self.robot_cfg, self.task_cfg
        g = self.generator
        qpos = torch.from_numpy(home_qpos(self.model)).repeat(n, 1)
        origin = self.terrain.spawn_points(ids)
        qpos[:, self.root_qpos : self.root_qpos + 3] = origin + torch.tensor(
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
        return qpos, qvel

    def reset_to_state(self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Put envs `ids` in physics state (qpos, qvel), (len(ids), nq) and (len(ids), nv), and start
        their episodes there: motor targets at the default pose, buffers and reward terms reset."""
        self.backend.reset_to(ids.numpy(), qpos.numpy(), qvel.numpy())
        self._refresh_views()
        self.ctrl[ids.unsqueeze(1), self.act_idx] = self.default_joint_pos
        self.action_delay.reset(ids)
        self.pushes.reset(ids)
        for history in self.histories.values():
            history.reset(ids)
        self.action[ids] = 0.0
        self.last_action[ids] = 0.0
        self.prev_joint_vel[ids] = 0.0
        self.episode_length_buf[ids] = 0
        for term in (*self.reward_terms.values(), *self.termination_terms.values()):
            if hasattr(term, "reset"):  # a stateful term owns its buffers and resets with the envs
                term.reset(ids)


def prepare_robot_model(
    robot: RobotConfig, sensors: list[SensorRequest], edit: Callable[[mujoco.MjSpec], None] | None = None
) -> tuple[mujoco.MjModel, JointMap, HeldJoints]:
    """`prepare_model` with a robot config's MJCF, joints, PD law, timestep and integrator, and the
    joints it holds: at their home pose, by the scene's own servos or `robot.held_joint_kp/kd`.
    With `robot.lock_held_joints` they are welded there instead (and still returned: the contract
    asks a sim2sim target to hold them by PD)."""
    mjcf = resolve_asset(robot.mjcf)
    custom = robot.lock_held_joints or robot.held_joint_kp > 0
    # The scene as its file has it (held targets, qpos addresses): only compiled when needed.
    scene = build_model(mjcf) if custom else None
    held = held_joints(scene, robot.joint_names) if scene is not None else None
    if robot.held_joint_kp > 0:
        n = len(held.names)
        held = replace(held, kp=[robot.held_joint_kp] * n, kd=[robot.held_joint_kd] * n)
    build_edit = edit
    if robot.lock_held_joints:

        def build_edit(spec: mujoco.MjSpec) -> None:
            if edit is not None:
                edit(spec)
            lock_joints(spec, scene, held)

    model, joints = prepare_model(
        mjcf,
        robot.joint_names,
        np.array(robot.kp),
        np.array(robot.kd),
        np.array(robot.torque_limit),
        robot.sim_dt_s,
        sensors,
        edit=build_edit,
        held=held if robot.held_joint_kp > 0 and not robot.lock_held_joints else None,
        integrator=robot.integrator,
    )
    return model, joints, held or held_joints(model, robot.joint_names)


def _grid(frame: torch.Tensor, shape: tuple[int, ...]) -> torch.Tensor:
    """(N, C * H * W) frame, channel after channel, each row by row, as (N, C, H, W)."""
    return frame.reshape(frame.shape[0], *shape)


def _as_slice(idx: torch.Tensor) -> slice | torch.Tensor:
    """`idx` as a slice when it is one increasing run, else itself."""
    if len(idx) > 0 and torch.equal(idx, torch.arange(int(idx[0]), int(idx[0]) + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx
