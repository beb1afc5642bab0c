"""Feasibility checks of a robot clip against its model: joint limits, floor penetration, foot skating.

- Joint limits: how far any joint angle goes beyond the model's `jnt_range` (limited joints only), rad.
- Floor: the lowest point of the robot's **collision geoms** (contype or conaffinity set; spheres,
  capsules, cylinders, boxes, ellipsoids exactly, meshes by their convex-hull vertices) relative to
  the floor z = 0; penetration is how far it goes below, m.
- Foot skating: a foot is in stance while the lowest point of its collision geoms (a foot body needs
  at least one) is within `stance_height_m` of the floor; skating is the horizontal speed of that
  lowest geom's centre while in stance, m/s (per foot, and pooled over the stance frames of all feet:
  mean and max). Speeds are finite differences of the geom centres, so the max catches touch-down and
  lift-off too: the pass/fail test is on the pooled mean.

Defaults come from the 45 G1 Moves CSV clips, measured with these checks: no joint goes beyond its
range (0 rad in every clip); the lowest collision point is 5 mm below the floor in every clip (the
dataset grounds the foot spheres' centres, radius 5 mm, at z = 0); the pooled stance-foot speed is
0.006-0.35 m/s, per foot median 0.085 (mocap feet slide; in many clips the right foot hovers 2-5 cm
up, and a foot with only a few dozen stance frames reaches 0.3-0.8 m/s, mostly touch-downs and
lift-offs). So the defaults pass every real clip and fail one that breaks a joint limit, sinks into
the floor, or slides its feet at walking speed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from legged_rl.motion import fk
from legged_rl.motion.clip import MotionClip, MotionError


@dataclass(frozen=True)
class CheckThresholds:
    """Pass/fail limits of `validate_clip`."""

    max_joint_limit_violation_rad: float = 0.01
    """Largest tolerated excursion beyond a joint's range."""
    max_floor_penetration_m: float = 0.02
    """Deepest tolerated lowest collision point below z = 0."""
    max_mean_foot_skate_mps: float = 0.5
    """Largest tolerated mean horizontal speed of the feet over their stance frames (pooled)."""
    stance_height_m: float = 0.03
    """A foot whose lowest point is below this height is in stance."""


def validate_clip(
    clip: MotionClip,
    model: mujoco.MjModel,
    feet: Sequence[str] | None = None,
    thresholds: CheckThresholds | None = None,
) -> dict[str, Any]:
    """Check `clip` against `model` (the robot MJCF with its collision geoms; no scene needed).

    feet: foot body names for the skating check; None takes the registered robot's feet for the
    clip's `robot_model` (none known: the check is skipped). Returns a JSON-serialisable report:
    `passed`, `failures` (one line each), and `joint_limits`, `floor`, `foot_skate`, `thresholds`.
    """
    th = thresholds or CheckThresholds()
    if feet is None:
        from legged_rl.motion.data import robot_for_model

        spec = robot_for_model(str(clip.header.get("robot_model", "")))
        feet = spec.foot_bodies if spec is not None else ()
    joints = joint_limit_report(clip, model)
    geoms = CollisionGeoms(model)
    pos, quat = _body_poses(clip, model, geoms.body_names)
    lowest, centres = geoms.lowest_points(pos, quat)  # (T, G), (T, G, 3)
    floor = floor_report(lowest, geoms, model)
    skate = foot_skate_report(lowest, centres, geoms, model, list(feet), clip.fps, th.stance_height_m)
    failures = []
    if joints["max_violation_rad"] > th.max_joint_limit_violation_rad:
        failures.append(
            f"joint {joints['worst_joint']} {joints['max_violation_rad']:.3f} rad beyond its range at frame "
            f"{joints['worst_frame']} (limit {th.max_joint_limit_violation_rad})"
        )
    if floor["max_penetration_m"] > th.max_floor_penetration_m:
        failures.append(
            f"{floor['lowest_body']} {floor['max_penetration_m']:.3f} m below the floor at frame "
            f"{floor['lowest_frame']} (limit {th.max_floor_penetration_m})"
        )
    if skate["mean_mps"] is not None and skate["mean_mps"] > th.max_mean_foot_skate_mps:
        failures.append(
            f"feet skate at {skate['mean_mps']:.3f} m/s on average in stance "
            f"(limit {th.max_mean_foot_skate_mps})"
        )
    return {
        "passed": not failures,
        "failures": failures,
        "frames": clip.num_frames,
        "joint_limits": joints,
        "floor": floor,
        "foot_skate": skate,
        "thresholds": asdict(th),
    }


def joint_limit_report(clip: MotionClip, model: mujoco.MjModel) -> dict[str, Any]:
    """Largest excursion beyond `jnt_range` over the clip's limited joints, rad (0 when inside)."""
    excess = joint_range_excess(model, fk.joint_ids(model, clip.joint_names), clip.joint_pos)  # (T, J)
    frame, joint = np.unravel_index(int(np.argmax(excess)), excess.shape)
    per_joint = excess.max(axis=0)
    return {
        "max_violation_rad": float(excess[frame, joint]),
        "worst_joint": clip.joint_names[joint],
        "worst_frame": int(frame),
        "joints_violating": [clip.joint_names[j] for j in np.flatnonzero(per_joint > 0)],
        "frames_violating": int(np.count_nonzero(excess.max(axis=1) > 0)),
    }


def joint_range_excess(model: mujoco.MjModel, joint_ids: np.ndarray, joint_pos: np.ndarray) -> np.ndarray:
    """(T, J) how far each angle of `joint_pos` (T, J) goes beyond its joint's `jnt_range`, rad: 0
    inside the range and for a joint without limits."""
    limited = model.jnt_limited[joint_ids].astype(bool)
    lo, hi = model.jnt_range[joint_ids, 0], model.jnt_range[joint_ids, 1]
    return np.where(limited, np.maximum(lo - joint_pos, joint_pos - hi), -np.inf).clip(min=0.0)


def floor_report(lowest: np.ndarray, geoms: CollisionGeoms, model: mujoco.MjModel) -> dict[str, Any]:
    """Lowest collision point over the clip relative to z = 0, m, and the penetration below it."""
    per_frame = lowest.min(axis=1)
    frame = int(np.argmin(per_frame))
    geom = int(np.argmin(lowest[frame]))
    return {
        "measured_on": "collision geoms",
        "min_height_m": float(per_frame[frame]),
        "max_penetration_m": float(max(0.0, -per_frame[frame])),
        "lowest_body": model.body(int(model.geom_bodyid[geoms.ids[geom]])).name,
        "lowest_frame": frame,
        "frames_below_floor": int(np.count_nonzero(per_frame < 0.0)),
        "max_min_height_m": float(per_frame.max()),  # the highest the robot's lowest point gets
    }


def foot_skate_report(
    lowest: np.ndarray,
    centres: np.ndarray,
    geoms: CollisionGeoms,
    model: mujoco.MjModel,
    feet: list[str],
    fps: float,
    stance_height_m: float,
) -> dict[str, Any]:
    """Horizontal speed of each foot's lowest collision geom while that foot is in stance, m/s: per
    foot, and pooled over the stance frames of every foot (`mean_mps`, what pass/fail looks at, so a
    foot that touches down only a few times does not dominate)."""
    report: dict[str, Any] = {"stance_height_m": stance_height_m, "feet": {}}
    speeds = np.linalg.norm(fk.finite_difference(centres[..., :2], 1.0 / fps), axis=-1)  # (T, G)
    frames = np.arange(lowest.shape[0])
    stance_speeds = []
    for foot in feet:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, foot)
        if body < 0:
            raise MotionError(f"foot body '{foot}' is not in the robot model")
        cols = np.flatnonzero(model.geom_bodyid[geoms.ids] == body)
        if cols.size == 0:
            raise MotionError(f"foot body '{foot}' has no collision geom")
        pick = cols[np.argmin(lowest[:, cols], axis=1)]  # the foot's lowest geom, frame by frame
        height = lowest[frames, pick]
        stance = height < stance_height_m
        speed = speeds[frames, pick][stance]
        stance_speeds.append(speed)
        report["feet"][foot] = {
            "stance_fraction": float(stance.mean()),
            "mean_mps": float(speed.mean()) if speed.size else None,
            "max_mps": float(speed.max()) if speed.size else None,
        }
    pooled = np.concatenate(stance_speeds) if stance_speeds else np.zeros(0)
    report["mean_mps"] = float(pooled.mean()) if pooled.size else None  # over every stance frame
    report["max_mps"] = float(pooled.max()) if pooled.size else None
    return report


class CollisionGeoms:
    """The model's collision geoms and how to find their lowest world point from body poses."""

    def __init__(self, model: mujoco.MjModel) -> None:
        collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        skip = np.isin(model.geom_type, [mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD])
        attached = model.geom_bodyid != 0  # world geoms (a floor) are not the robot
        self.ids = np.flatnonzero(collide & ~skip & attached)
        if self.ids.size == 0:
            raise MotionError("the robot model has no collision geoms")
        self.model = model
        bodies = model.geom_bodyid[self.ids]
        self.body_names = [model.body(int(b)).name for b in dict.fromkeys(bodies.tolist())]
        self._body_col = np.asarray([self.body_names.index(model.body(int(b)).name) for b in bodies])
        self._verts = {
            int(g): _mesh_support_vertices(model, int(model.geom_dataid[g]))
            for g in self.ids
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        }

    def lowest_points(self, body_pos: np.ndarray, body_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """From poses (T, Bc, 3/4) of `body_names`: the lowest z of each geom (T, G) and the geom
        centres (T, G, 3), world frame."""
        m = self.model
        bpos, bquat = body_pos[:, self._body_col], body_quat[:, self._body_col]  # (T, G, .)
        rot_b = fk.quat_to_mat(bquat)
        centre = bpos + np.einsum("tgij,gj->tgi", rot_b, m.geom_pos[self.ids])
        rot = rot_b @ fk.quat_to_mat(m.geom_quat[self.ids])  # (T, G, 3, 3): geom axes in world
        rz = rot[:, :, 2, :]  # world z of each geom axis
        size = m.geom_size[self.ids]
        low = np.empty(centre.shape[:2])
        for k, g in enumerate(self.ids):
            kind, s, r = m.geom_type[g], size[k], rz[:, k]
            if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                depth = np.full(r.shape[0], s[0])
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                depth = np.abs(r[:, 2]) * s[1] + s[0]
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                depth = np.abs(r[:, 2]) * s[1] + s[0] * np.sqrt(np.clip(1 - r[:, 2] ** 2, 0, 1))
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                depth = np.abs(r) @ s
            elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
                depth = np.sqrt((r**2) @ (s**2))
            elif kind == mujoco.mjtGeom.mjGEOM_MESH:
                verts = self._verts[int(g)].T
                depth = np.concatenate(  # in chunks of frames: (frames, vertices) stays small
                    [-(r[i : i + 512] @ verts).min(axis=1) for i in range(0, r.shape[0], 512)]
                )
            else:  # sdf or other: its bounding sphere
                depth = np.full(r.shape[0], m.geom_rbound[g])
            low[:, k] = centre[:, k, 2] - depth
        return low, centre


def _mesh_support_vertices(model: mujoco.MjModel, mesh: int) -> np.ndarray:
    """A mesh's vertices in its geom frame, cut to its convex hull when MuJoCo computed one (the
    lowest point of a mesh is a hull vertex)."""
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    verts = model.mesh_vert[start : start + count]
    adr = model.mesh_graphadr[mesh]
    if adr >= 0:  # graph: numvert, numface, vert_edgeadr[numvert], vert_globalid[numvert], ...
        numvert = int(model.mesh_graph[adr])
        hull = model.mesh_graph[adr + 2 + numvert : adr + 2 + 2 * numvert]
        if hull.size and hull.min() >= 0 and hull.max() < count:
            return verts[hull]
    return verts


def _body_poses(clip: MotionClip, model: mujoco.MjModel, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """World poses (T, len(names), 3/4) of `names`: the clip's own where it has them all, else FK."""
    have = {n: i for i, n in enumerate(clip.body_names)}
    if all(n in have for n in names):
        cols = [have[n] for n in names]
        return clip.body_pos[:, cols], clip.body_quat[:, cols]
    states = fk.forward_kinematics(
        model, clip.root_pos, clip.root_quat, clip.joint_pos, clip.joint_names, names
    )
    return states.pos, states.quat
