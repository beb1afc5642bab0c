"""The robot the evaluator drives: a MuJoCo model (the training one or a sim2sim target) prepared
from a policy's contract, one MjData, and what a rollout reads from it.

Joints are mapped by name (so another MJCF of the same robot works) and the contract's PD law and
torque limits are imposed on the target's own actuators. numpy + MuJoCo C, no torch.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from legged_rl.eval import observations as eval_obs
from legged_rl.eval.contract import Contract, ContractError
from legged_rl.eval.kinds import command_kind
from legged_rl.eval.motion import idle_frame
from legged_rl.sim.model import (
    HeldJoints,
    ModelError,
    map_joints,
    prepare_model,
    resolve_asset,
    root_joint_adr,
)
from legged_rl.terrain import TerrainGrid


class Robot:
    """`reset`, then `step` once per control step; `state()` is what the observation terms read."""

    def __init__(
        self, contract: Contract, model_path: Path | None = None, terrain: TerrainGrid | None = None
    ) -> None:
        c = self.contract = contract
        self.model_path = Path(model_path) if model_path else resolve_asset(c.default_model)
        self.held = HeldJoints(**c.held_joints)
        self.model, self.joints = prepare_model(
            self.model_path,
            c.joint_names,
            c.kp,
            c.kd,
            c.torque_limit,
            c.sim_dt_s,
            edit=terrain.add_to_spec if terrain is not None else None,
            held=self.held,
            integrator=c.integrator,
        )
        self.terrain = terrain
        self.held_map = map_joints(self.model, self.held.names)
        self.root_qpos, self.root_dof = root_joint_adr(self.model)
        self.data = mujoco.MjData(self.model)
        self.default_joint_pos = np.array(c.default_joint_pos)
        self.action_scale = np.array(c.action_scale)
        self.command = command_kind(c.command_kind).schedule.idle_command(c.command_params)
        """The command the policy is given now (a schedule sets it each control step)."""
        self.motion = idle_frame(c.command_params) if c.command_kind == "motion" else None
        """A tracker's reference at this step (the motion schedule sets it): see `eval/motion.py`."""
        self.last_action = np.zeros(c.num_actions)
        self.step_count = 0
        """Control steps since the last reset (the stride clock reads it)."""
        feet = c.privileged.get("foot_bodies", [])
        self.foot_body_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in feet]
        if -1 in self.foot_body_ids:
            raise ModelError(f"{self.model_path} lacks a foot body of {feet}")
        self._check_term_sizes()

    def _check_term_sizes(self) -> None:
        state = self.state()
        for term in self.contract.observation:
            size = np.asarray(eval_obs.ALL_TERMS[term["name"]](state)).size
            if size != term["size"]:
                raise ContractError(
                    f"term '{term['name']}' has size {size} on this model; contract says {term['size']}"
                )

    def reset(self) -> None:
        """Default pose at the contract's base height above the ground at the origin, at rest, facing +x."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        ground = float(self.terrain.height_at(np.zeros(2))) if self.terrain is not None else 0.0
        d.qpos[self.root_qpos : self.root_qpos + 3] = [0.0, 0.0, ground + self.contract.init_base_height_m]
        d.qpos[self.root_qpos + 3 : self.root_qpos + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qpos[self.joints.qpos_adr] = self.default_joint_pos
        d.ctrl[self.joints.actuator_ids] = self.default_joint_pos
        d.qpos[self.held_map.qpos_adr] = self.held.target_pos
        d.ctrl[self.held_map.actuator_ids] = self.held.target_pos
        self.last_action[:] = 0.0
        self.step_count = 0
        mujoco.mj_forward(m, d)

    def state(self) -> eval_obs.RobotState:
        return eval_obs.RobotState(
            qpos=self.data.qpos,
            qvel=self.data.qvel,
            root_qpos=self.root_qpos,
            root_dof=self.root_dof,
            joint_qpos_adr=self.joints.qpos_adr,
            joint_dof_adr=self.joints.dof_adr,
            default_joint_pos=self.default_joint_pos,
            command=self.command,
            last_action=self.last_action,
            time_s=self.step_count * self.contract.control_dt_s,
            gait_period_s=self.contract.gait_period_s,
            motion=self.motion,
            **self._privileged_state(),
        )

    def _privileged_state(self) -> dict:
        """A teacher's extra inputs: foot contact forces and the ground under the scan points."""
        p = self.contract.privileged
        if not p:
            return {}
        return {
            "foot_forces": self.foot_forces(),
            "contact_threshold_n": p["contact_threshold_n"],
            "scan_points": np.asarray(p["height_scan_points"]),
            "scan_offset_m": p["height_scan_offset_m"],
            "ground_height": self.ground_height,
        }

    def ground_height(self, xy: np.ndarray) -> np.ndarray:
        """Terrain height at (..., 2) world points, m (0 without a terrain)."""
        if self.terrain is None:
            return np.zeros(xy.shape[:-1])
        return self.terrain.height_at(xy)

    def foot_forces(self) -> np.ndarray:
        """Normal force of all contacts on each of the contract's foot bodies, N."""
        m, d = self.model, self.data
        forces = np.zeros(len(self.foot_body_ids))
        wrench = np.zeros(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            bodies = (m.geom_bodyid[contact.geom1], m.geom_bodyid[contact.geom2])
            for k, body in enumerate(self.foot_body_ids):
                if body in bodies:
                    mujoco.mj_contactForce(m, d, i, wrench)
                    forces[k] += wrench[0]
        return forces

    def step(self, action: np.ndarray) -> None:
        """Apply one action for one control step (decimation physics substeps)."""
        self.data.ctrl[self.joints.actuator_ids] = self.default_joint_pos + self.action_scale * action
        for _ in range(self.contract.decimation):
            mujoco.mj_step(self.model, self.data)
        self.last_action = np.asarray(action, dtype=np.float64).copy()
        self.step_count += 1

    def push(self, velocity_xy: np.ndarray) -> None:
        """Kick: add a planar velocity (world frame, m/s) to the base."""
        self.data.qvel[self.root_dof : self.root_dof + 2] += velocity_xy

    def base_position(self) -> np.ndarray:
        """World position of the base, m."""
        return self.data.qpos[self.root_qpos : self.root_qpos + 3].copy()

    def heading(self) -> float:
        """Yaw of the base's forward axis in the world, rad."""
        w, x, y, z = self.data.qpos[self.root_qpos + 3 : self.root_qpos + 7]
        return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))

    def fallen(self) -> bool:
        """Base below the contract's height above the ground under it, or tilted past its limit."""
        height = self.data.qpos[self.root_qpos + 2]
        if self.terrain is not None:  # height above the ground under the base
            height -= float(self.terrain.height_at(self.data.qpos[self.root_qpos : self.root_qpos + 2]))
        up_z = -eval_obs.projected_gravity(self.state())[2]
        tilt = np.arccos(np.clip(up_z, -1.0, 1.0))
        return bool(height < self.contract.min_base_height_m or tilt > self.contract.max_tilt_rad)

    def base_velocity(self) -> tuple[np.ndarray, float]:
        """Base-frame planar linear velocity (m/s) and yaw rate (rad/s): what velocity commands are
        tracked against."""
        quat = self.data.qpos[self.root_qpos + 3 : self.root_qpos + 7]
        lin = eval_obs.rotate_inverse(quat, self.data.qvel[self.root_dof : self.root_dof + 3])
        return lin[:2], float(self.data.qvel[self.root_dof + 5])

    def joint_torque(self) -> np.ndarray:
        """Actuator force on each policy joint, N·m (action order)."""
        return self.data.actuator_force[self.joints.actuator_ids]

    def joint_velocity(self) -> np.ndarray:
        """Velocity of each policy joint, rad/s (action order)."""
        return self.data.qvel[self.joints.dof_adr]
