"""The sim2sim evaluator: an exported policy in plain MuJoCo C, one env, onnxruntime, no torch.

Everything it needs comes from the ONNX metadata contract: joints are mapped by name (so another
MJCF of the same robot works), the PD law and torque limits are imposed on the target's actuators,
and observations are rebuilt term by term. Seeded command schedule; same seed, same report.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime as ort

from legged_rl.eval import observations as eval_obs
from legged_rl.eval.contract import Contract, ContractError
from legged_rl.logging.mcap_log import McapLog
from legged_rl.sim.model import (
    HeldJoints,
    ModelError,
    map_joints,
    prepare_model,
    resolve_asset,
    root_joint_adr,
)
from legged_rl.terrain import TerrainGrid


def load_policy(policy_path: Path) -> tuple[ort.InferenceSession, Contract]:
    if not Path(policy_path).is_file():
        raise ContractError(f"policy file not found: {policy_path}")
    try:
        # One thread: a policy MLP is too small to gain from more, and idle pool threads spin.
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        session = ort.InferenceSession(str(policy_path), options, providers=["CPUExecutionProvider"])
    except Exception as err:
        raise ContractError(
            f"{policy_path} is not a loadable ONNX model: {str(err).splitlines()[0]}"
        ) from err
    contract = Contract.from_metadata(dict(session.get_modelmeta().custom_metadata_map))
    in_dim = session.get_inputs()[0].shape[-1]
    out_dim = session.get_outputs()[0].shape[-1]
    if in_dim != contract.obs_dim:
        raise ContractError(
            f"ONNX input has {in_dim} features; the contract's observation layout has {contract.obs_dim}"
        )
    if out_dim != contract.num_actions:
        raise ContractError(
            f"ONNX output has {out_dim} actions; the contract names {contract.num_actions} joints"
        )
    for term in contract.observation:
        privileged = term["name"] in eval_obs.PRIVILEGED_TERMS and bool(contract.privileged)
        if term["name"] not in eval_obs.TERMS and not privileged:
            raise ContractError(f"observation term '{term['name']}' is unknown to this evaluator")
    for term in contract.estimates:
        if term["name"] not in eval_obs.TRUTH_TERMS:
            raise ContractError(f"estimate term '{term['name']}' is unknown to this evaluator")
    outputs = session.get_outputs()
    if contract.estimates and (len(outputs) < 2 or outputs[1].shape[-1] != contract.estimate_dim):
        raise ContractError(f"the contract promises a second output of {contract.estimate_dim} estimates")
    return session, contract


class Sim2Sim:
    """One robot driven by the policy. `reset`, then `observe` / `act` / `step` each control step."""

    def __init__(
        self, policy_path: Path, model_path: Path | None = None, terrain: TerrainGrid | None = None
    ) -> None:
        self.session, self.contract = load_policy(Path(policy_path))
        c = self.contract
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
        self.command = np.zeros(3)
        self.last_action = np.zeros(c.num_actions)
        self.step_count = 0
        self.input_name = self.session.get_inputs()[0].name
        frame_dim = c.obs_dim // c.history_length
        self.history = np.zeros((c.history_length, frame_dim), dtype=np.float32)
        """The policy's input frames, oldest first; refilled with the first frame after a reset."""
        self._history_fresh = True
        self.estimate: np.ndarray | None = None
        """The policy's last `estimate` output, unscaled (None for a policy without one)."""
        self._estimate_scale = np.concatenate([np.full(t["size"], t["scale"]) for t in c.estimates] or [[]])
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
        self._history_fresh = True
        self.estimate = None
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
        if self.terrain is None:
            return np.zeros(xy.shape[:-1])
        return self.terrain.height_at(xy)

    def foot_forces(self) -> np.ndarray:
        """Normal force of all contacts on each foot body, N."""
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

    def observe(self) -> np.ndarray:
        """This control step's policy input. Call once per step: it also pushes the new frame into
        the history (for a policy that reads one)."""
        frame = eval_obs.build_observation(self.contract.observation, self.state())
        if self._history_fresh:
            self.history[:] = frame
            self._history_fresh = False
        else:
            self.history = np.roll(self.history, -1, axis=0)
            self.history[-1] = frame
        return self.history.reshape(-1).copy()

    def act(self, obs: np.ndarray) -> np.ndarray:
        outputs = self.session.run(None, {self.input_name: obs[None]})
        if self.contract.estimates:
            self.estimate = outputs[1][0].astype(np.float64) / self._estimate_scale
        return outputs[0][0].astype(np.float64)

    def true_estimates(self) -> np.ndarray:
        """The simulator's values of what the policy estimates (same layout as `estimate`)."""
        state = self.state()
        return np.concatenate([eval_obs.TRUTH_TERMS[t["name"]](state) for t in self.contract.estimates])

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
        return self.data.qpos[self.root_qpos : self.root_qpos + 3].copy()

    def heading(self) -> float:
        """Yaw of the base's forward axis in the world, rad."""
        w, x, y, z = self.data.qpos[self.root_qpos + 3 : self.root_qpos + 7]
        return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))

    def fallen(self) -> bool:
        height = self.data.qpos[self.root_qpos + 2]
        if self.terrain is not None:  # height above the ground under the base
            height -= float(self.terrain.height_at(self.data.qpos[self.root_qpos : self.root_qpos + 2]))
        up_z = -eval_obs.projected_gravity(self.state())[2]
        tilt = np.arccos(np.clip(up_z, -1.0, 1.0))
        return bool(height < self.contract.min_base_height_m or tilt > self.contract.max_tilt_rad)

    def base_velocity(self) -> tuple[np.ndarray, float]:
        """Base-frame planar linear velocity and yaw rate: what the commands are tracked against."""
        quat = self.data.qpos[self.root_qpos + 3 : self.root_qpos + 7]
        lin = eval_obs.rotate_inverse(quat, self.data.qvel[self.root_dof : self.root_dof + 3])
        return lin[:2], float(self.data.qvel[self.root_dof + 5])


@dataclass
class EvalSettings:
    seed: int = 0
    episodes: int = 5
    duration_s: float = 20.0
    video: bool = True
    video_fps: int = 15
    command_ranges: dict[str, list[float]] | None = None
    """Command sampling ranges; None uses the ones the policy was trained with (its contract)."""


def sample_command(
    contract: Contract, rng: np.random.Generator, ranges: dict[str, list[float]] | None = None
) -> np.ndarray:
    r = ranges or contract.command_ranges
    cmd = np.array(
        [rng.uniform(*r["lin_vel_x"]), rng.uniform(*r["lin_vel_y"]), rng.uniform(*r["ang_vel_yaw"])]
    )
    return np.zeros(3) if rng.uniform() < contract.standing_fraction else cmd


def evaluate(
    policy_path: Path, out_dir: Path, model_path: Path | None = None, settings: EvalSettings | None = None
) -> dict:
    """Run seeded episodes, write report.json + rollout.mcap (+ video.mp4), return the report."""
    settings = settings or EvalSettings()
    sim = Sim2Sim(policy_path, model_path)
    c = sim.contract
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(settings.seed)
    steps_per_episode = int(round(settings.duration_s / c.control_dt_s))
    resample_steps = max(1, int(round(c.command_resample_s / c.control_dt_s)))
    mcap_path = out_dir / "rollout.mcap"
    video = _VideoRecorder(sim, out_dir / "video.mp4", settings.video_fps) if settings.video else None
    episodes, global_step = [], 0
    with McapLog(_tmp(mcap_path)) as log:
        for episode in range(settings.episodes):
            sim.reset()
            lin_sq, yaw_sq, torque_abs, power, steps, fell = [], [], [], [], 0, False
            estimate_sq, truth_sq = [], []
            for step in range(steps_per_episode):
                if step % resample_steps == 0:
                    sim.command[:] = sample_command(c, rng, settings.command_ranges)
                action = sim.act(sim.observe())
                if sim.estimate is not None:  # scored against the state the policy observed
                    truth = sim.true_estimates()
                    estimate_sq.append(float(np.sum((sim.estimate - truth) ** 2)))
                    truth_sq.append(float(np.sum(truth**2)))
                sim.step(action)
                steps += 1
                global_step += 1
                lin, yaw_rate = sim.base_velocity()
                lin_sq.append(float(np.sum((lin - sim.command[:2]) ** 2)))
                yaw_sq.append((yaw_rate - sim.command[2]) ** 2)
                tau = sim.data.actuator_force[sim.joints.actuator_ids]
                torque_abs.append(float(np.mean(np.abs(tau))))
                power.append(float(np.sum(np.abs(tau * sim.data.qvel[sim.joints.dof_adr]))))
                _log_step(log, sim, episode, step, action, global_step)
                if video is not None and episode == 0:
                    video.maybe_capture(step, c.control_dt_s)
                if sim.fallen():
                    fell = True
                    break
            episodes.append(
                {
                    "episode": episode,
                    "survival_time_s": steps * c.control_dt_s,
                    "fell": fell,
                    "lin_vel_rmse_mps": float(np.sqrt(np.mean(lin_sq))),
                    "yaw_rate_rmse_radps": float(np.sqrt(np.mean(yaw_sq))),
                    "mean_abs_torque_nm": float(np.mean(torque_abs)),
                    "mean_mech_power_w": float(np.mean(power)),
                    **estimate_errors(estimate_sq, truth_sq),
                }
            )
    os.replace(_tmp(mcap_path), mcap_path)
    video_path = video.finish() if video is not None else None
    report = _summarise(episodes, policy_path, sim.model_path, settings, mcap_path, video_path, video)
    write_report(report, out_dir)
    return report


def estimate_errors(estimate_sq: list[float], truth_sq: list[float]) -> dict[str, float]:
    """RMSE of the policy's estimate against the simulator, and of a predictor that always says zero
    (the bar an estimator must clear); empty for a policy without an estimate."""
    if not estimate_sq:
        return {}
    return {
        "estimate_rmse": float(np.sqrt(np.mean(estimate_sq))),
        "estimate_zero_predictor_rmse": float(np.sqrt(np.mean(truth_sq))),
    }


def write_report(report: dict, out_dir: Path, name: str = "report.json") -> None:
    """A JSON report, written atomically."""
    tmp = _tmp(out_dir / name)
    tmp.write_text(json.dumps(report, indent=2) + "\n")
    os.replace(tmp, out_dir / name)


def _summarise(episodes, policy_path, model_path, settings, mcap_path, video_path, video) -> dict:
    def mean(key: str) -> float:
        return float(np.mean([e[key] for e in episodes]))

    return {
        "policy": str(policy_path),
        "model": str(model_path),
        "seed": settings.seed,
        "episodes": settings.episodes,
        "duration_s": settings.duration_s,
        "command_ranges": settings.command_ranges,
        "survival_time_s": mean("survival_time_s"),
        "falls": int(sum(e["fell"] for e in episodes)),
        "lin_vel_rmse_mps": mean("lin_vel_rmse_mps"),
        "yaw_rate_rmse_radps": mean("yaw_rate_rmse_radps"),
        "mean_abs_torque_nm": mean("mean_abs_torque_nm"),
        "mean_mech_power_w": mean("mean_mech_power_w"),
        **{k: mean(k) for k in ("estimate_rmse", "estimate_zero_predictor_rmse") if k in episodes[0]},
        "per_episode": episodes,
        "rollout_mcap": str(mcap_path),
        "video": str(video_path) if video_path else None,
        "video_note": video.note if video is not None else "disabled",
    }


def _log_step(
    log: McapLog, sim: Sim2Sim, episode: int, step: int, action: np.ndarray, global_step: int
) -> None:
    t_ns = int(round(global_step * sim.contract.control_dt_s * 1e9))
    d, r = sim.data, sim.root_qpos
    head = {"episode": episode, "step": step}
    log.record(
        "/base_pose",
        {**head, "pos": d.qpos[r : r + 3].tolist(), "quat": d.qpos[r + 3 : r + 7].tolist()},
        log_time_ns=t_ns,
    )
    log.record(
        "/joint_pos",
        {**head, "names": sim.contract.joint_names, "q": d.qpos[sim.joints.qpos_adr].tolist()},
        log_time_ns=t_ns,
    )
    log.record(
        "/command",
        {**head, "vx": sim.command[0], "vy": sim.command[1], "yaw_rate": sim.command[2]},
        log_time_ns=t_ns,
    )
    log.record("/action", {**head, "action": action.tolist()}, log_time_ns=t_ns)


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp")


class _VideoRecorder:
    """MP4 of the first episode where offscreen rendering works; otherwise a note saying why not."""

    def __init__(self, sim: Sim2Sim, path: Path, fps: int, width: int = 320, height: int = 240) -> None:
        self.sim, self.path, self.fps = sim, path, fps
        self.frames: list[np.ndarray] = []
        self.note = "ok"
        try:
            self.renderer = mujoco.Renderer(sim.model, height, width)
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self.camera = mujoco.MjvCamera()
            self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self.camera.trackbodyid = int(sim.model.jnt_bodyid[0])
            self.camera.distance, self.camera.elevation, self.camera.azimuth = 1.2, -20.0, 135.0
        except Exception as err:  # no GL: the evaluation is still valid without a video
            self.renderer = None
            self.note = f"offscreen rendering unavailable: {str(err).splitlines()[0]}"

    def maybe_capture(self, step: int, control_dt_s: float) -> None:
        every = max(1, int(round(1.0 / (self.fps * control_dt_s))))
        if self.renderer is not None and step % every == 0:
            self.renderer.update_scene(self.sim.data, camera=self.camera)
            self.frames.append(self.renderer.render().copy())

    def finish(self) -> Path | None:
        if self.renderer is None or not self.frames:
            return None
        self.renderer.close()
        try:
            import imageio_ffmpeg

            h, w = self.frames[0].shape[:2]
            tmp = self.path.with_name(f".{self.path.stem}.tmp.mp4")
            writer = imageio_ffmpeg.write_frames(str(tmp), (w, h), fps=self.fps, macro_block_size=1)
            writer.send(None)
            for frame in self.frames:
                writer.send(np.ascontiguousarray(frame))
            writer.close()
            os.replace(tmp, self.path)
            return self.path
        except Exception as err:
            self.note = f"video encoding failed: {str(err).splitlines()[0]}"
            return None


__all__ = ["Sim2Sim", "EvalSettings", "evaluate", "load_policy", "ModelError", "ContractError"]
