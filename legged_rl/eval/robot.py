"""The robot the evaluator drives: a MuJoCo model (the training one or a sim2sim target) prepared
from a policy's contract, one MjData, and what a rollout reads from it.

Joints are mapped by name (so another MJCF of the same robot works) and the contract's PD law and
torque limits are imposed on the target's own actuators. numpy + MuJoCo C, no torch.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import mujoco
import numpy as np

from legged_rl.contract.kinds import kind_schema
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import Contract
from legged_rl.eval import observations as eval_obs
from legged_rl.eval.height_map import MapCaster
from legged_rl.eval.perturbation import Perturbation, PerturbationError
from legged_rl.sim.model import (
    PACKAGE_SCHEME,
    HeldJoints,
    ModelError,
    map_joints,
    prepare_model,
    resolve_asset,
    root_joint_adr,
)
from legged_rl.terms.quat import rotate_inverse
from legged_rl.terrain import TerrainGrid


class Robot:
    """`reset`, then `step` once per control step; `state()` is what the observation terms read."""

    def __init__(
        self,
        contract: Contract,
        model_path: str | Path | None = None,
        terrain: TerrainGrid | None = None,
        perturbation: Perturbation | None = None,
    ) -> None:
        c = self.contract = contract
        self.model_path = _model_file(model_path, c.default_model)
        named = str(model_path) if model_path is not None else c.default_model
        self.model_name = named if named.startswith(PACKAGE_SCHEME) else str(self.model_path)
        """What reports call the model: its file, or its `pkg://` name."""
        self.perturbation = p = perturbation or Perturbation()
        dt, self.substeps = p.physics_substeps(c.control_dt_s, c.sim_dt_s)
        kp, kd = p.scaled_gains(c.kp, c.kd)
        held_kp, held_kd = p.scaled_gains(c.held_joints["kp"], c.held_joints["kd"])
        self.held = HeldJoints(**{**c.held_joints, "kp": held_kp.tolist(), "kd": held_kd.tolist()})
        self.model, self.joints = prepare_model(
            self.model_path,
            c.joint_names,
            kp,
            kd,
            c.torque_limit,
            dt,
            edit=terrain.add_to_spec if terrain is not None else None,
            held=self.held,
            integrator=c.integrator,
        )
        # As in training: a diverging simulation is caught and counted as a fall, never silently
        # reset by MuJoCo to the model's initial pose.
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.terrain = terrain
        self.held_map = map_joints(self.model, self.held.names)
        self.root_qpos, self.root_dof = root_joint_adr(self.model)
        p.apply(self.model, base_body=root_body(self.model))
        self.data = mujoco.MjData(self.model)
        self.default_joint_pos = np.array(c.default_joint_pos)
        self.action_scale = np.array(c.action_scale)
        self.command = np.zeros(kind_schema(c.command_kind).command_size)
        """The command the policy is given now (a schedule sets it each control step)."""
        self.motion = eval_obs.first_command_frame(c.command_kind, c.command_params)
        """A tracker's reference at this step (the motion schedule sets it): see `eval/motion.py`."""
        self.last_action = np.zeros(c.num_actions)
        """The policy's own previous output (what the `last_action` term reads, latency or not)."""
        self.pending_actions: deque[np.ndarray] = deque()
        """Actions sent but not yet at the actuators (`latency_steps` of them once running)."""
        self.applied_action = np.zeros(c.num_actions)
        """The action the actuators followed during the last control step."""
        self.substep_torque = np.zeros((0, c.num_actions))
        """(substeps, joints) actuator torque applied during each physics substep of the last
        control step, N·m: the PD law on that substep's starting state, clipped to the limit."""
        self.substep_joint_vel = np.zeros((0, c.num_actions))
        """(substeps, joints) joint velocity the torque of each substep was computed at, rad/s."""
        self.exploded = False
        """The simulation went non-finite or unstable since the last reset (a fall)."""
        self.step_count = 0
        """Control steps since the last reset: the robot's clock, which the stride clock reads (the
        rollout's step index t is `step_count` before step t and t + 1 after it)."""
        feet = c.privileged.get("foot_bodies", [])
        self.foot_body_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in feet]
        if -1 in self.foot_body_ids:
            raise ModelError(f"{self.model_path} lacks a foot body of {feet}")
        sites = c.backward.get("hand_sites", [])
        hands = [s["body"] for s in sites]
        self.hand_body_ids = np.array(
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in hands], dtype=int
        )
        if -1 in self.hand_body_ids:
            raise ModelError(f"{self.model_path} lacks a hand site's body of {hands}")
        self.hand_offsets = np.array([s["offset"] for s in sites], dtype=np.float64).reshape(-1, 3)
        """(H, 3) each hand site's position in its body's frame (the training model's)."""
        if (p.map_noise_m or p.map_dropout or p.map_drift_m) and not c.height_map:
            raise PerturbationError(
                "map errors need a policy that reads an elevation map (its contract has none)"
            )
        self.map_caster = (
            MapCaster(self.model, c.height_map, p.map_noise_m, p.map_dropout, p.map_drift_m)
            if c.height_map
            else None
        )
        self.resets = 0
        """Episodes started (`reset` calls): seeds each episode's map errors."""
        self._map_cache: tuple[tuple, dict] | None = None
        self._check_term_sizes()

    def _check_term_sizes(self) -> None:
        state = self.state()
        for term in [*self.contract.observation, *self.contract.backward.get("observation", [])]:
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
        self.applied_action[:] = 0.0
        self.pending_actions = deque(
            np.zeros(self.contract.num_actions) for _ in range(self.perturbation.latency_steps)
        )
        self.substep_torque = np.zeros((0, self.contract.num_actions))
        self.substep_joint_vel = np.zeros((0, self.contract.num_actions))
        self.exploded = False
        self.step_count = 0
        self.resets += 1
        if self.map_caster is not None:
            self.map_caster.reset(self.resets)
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
            ground_height=self.ground_height,
            hand_pos=self.hand_positions() if len(self.hand_body_ids) else None,
            **self._privileged_state(),
            **self._map_state(),
        )

    def _map_state(self) -> dict:
        """The elevation map's rays cast on this model now (`eval/height_map.py`), for a map policy."""
        if self.map_caster is None:
            return {}
        block, r = self.contract.height_map, self.root_qpos
        surface, hit = self.map_caster.cast(
            self.data, self.data.qpos[r : r + 3], self.data.qpos[r + 3 : r + 7]
        )
        return {
            "map_surface_z": surface,
            "map_hit": hit,
            "map_offset_m": block["offset_m"],
            "map_fill_m": block["fill_m"],
        }

    def hand_positions(self) -> np.ndarray:
        """(H, 3) world positions of the contract's hand sites: body position + body rotation @ offset
        (what MuJoCo's site_xpos is, rebuilt for a model that lacks the sites)."""
        ids = self.hand_body_ids
        rotation = self.data.xmat[ids].reshape(-1, 3, 3)
        return self.data.xpos[ids] + np.einsum("hij,hj->hi", rotation, self.hand_offsets)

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
        """Apply one action for one control step (`substeps` physics steps), `latency_steps` control
        steps late. A step whose simulation goes non-finite or unstable is undone (so what is read
        afterwards stays finite) and marks the robot `exploded`."""
        self.last_action = np.asarray(action, dtype=np.float64).copy()
        self.pending_actions.append(self.last_action)
        self.applied_action = self.pending_actions.popleft()
        m, d = self.model, self.data
        d.ctrl[self.joints.actuator_ids] = self.default_joint_pos + self.action_scale * self.applied_action
        before = _get_state(m, d)
        torque, joint_vel = [], []
        for _ in range(self.substeps):
            joint_vel.append(d.qvel[self.joints.dof_adr].copy())
            mujoco.mj_step(m, d)  # its forward pass computes this substep's actuator force
            if _unstable(d):
                mujoco.mj_setState(m, d, before, STATE)
                mujoco.mj_forward(m, d)
                self.exploded = True
                joint_vel.pop()
                break
            torque.append(d.actuator_force[self.joints.actuator_ids].copy())
        n = self.contract.num_actions
        self.substep_torque = np.array(torque).reshape(-1, n)
        self.substep_joint_vel = np.array(joint_vel).reshape(-1, n)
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
        """Base below the contract's height above the ground under it, tilted past its limit, or
        the simulation exploded."""
        if self.exploded:
            return True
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
        lin = rotate_inverse(quat, self.data.qvel[self.root_dof : self.root_dof + 3])
        return lin[:2], float(self.data.qvel[self.root_dof + 5])

    def joint_torque(self) -> np.ndarray:
        """(substeps, joints) torque applied on each policy joint during each physics substep of
        the last control step, N·m (action order)."""
        return self.substep_torque

    def joint_velocity(self) -> np.ndarray:
        """Velocity of each policy joint now, rad/s (action order)."""
        return self.data.qvel[self.joints.dof_adr]

    def total_mass_kg(self) -> float:
        return float(mujoco.mj_getTotalmass(self.model))


STATE = mujoco.mjtState.mjSTATE_INTEGRATION
"""The full simulation state, warmstart included (what undoing an exploded step restores)."""
BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)


def _get_state(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(m, STATE))
    mujoco.mj_getState(m, d, state, STATE)
    return state


def _unstable(d: mujoco.MjData) -> bool:
    """Non-finite state, or MuJoCo flagged a bad acceleration, velocity or position since the reset."""
    if any(d.warning[w].number > 0 for w in BAD_STATE_WARNINGS):
        return True
    return not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())


def root_body(model: mujoco.MjModel) -> int:
    """The body of the floating base (the first free joint's)."""
    free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    return int(model.jnt_bodyid[free[0]])


def contract_model(name: str) -> str | Path:
    """A model a contract names, as `Robot` takes it: a `pkg://` name kept (reports print it), a
    repository-relative path resolved."""
    return name if name.startswith(PACKAGE_SCHEME) else resolve_asset(name)


def _model_file(model: str | Path | None, default: str) -> Path:
    """The MJCF to load: a `pkg://` name or the contract's default resolved as an asset, any
    other given path as it is (relative to the working directory)."""
    if model is None or str(model).startswith(PACKAGE_SCHEME):
        return resolve_asset(model if model is not None else default)
    return Path(model)
