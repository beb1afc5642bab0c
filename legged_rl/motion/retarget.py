"""Retarget human motion to a robot, GMR-style: per-frame differential IK with mink.

The pipeline, per clip:

1. Scale the human uniformly by `robot height / human height` (about the world origin, so the floor
   stays at z = 0 and the root travel scales too).
2. Key points: each robot key point (a site the IK model adds to a body) follows one human point
   (or the midpoint of several): pelvis, torso, head, hips, knees, feet, shoulders, elbows, hands.
   The tables are `ROBOT_KEY_POINTS` (robot side) and `HUMAN_KEY_POINTS` (one per source skeleton).
3. Orientation: the pelvis, the torso and the feet track the human's world orientation times a
   rest-pose offset `R_h0^-1 R_r0` (human zero pose vs. robot `qpos0`): both readers give a
   world-aligned zero pose and the G1's pelvis, torso and ankle-roll frames are world-aligned at
   `qpos0`, so these offsets are the identity, computed, not assumed. The limbs (shanks, forearms,
   hands) track orientation too, at a lower cost, with offsets from the first frame instead: their
   zero poses differ (the G1's elbow is bent 90 deg at `qpos0`), so frame 0 is first solved with
   positions only and the offset is `R_h(0)^-1 R_r(0)`. Measured on walk, run and spinkick, the
   limb orientations cut the forearm/hand twist error (against the human's, with these offsets)
   from 5-32 deg to 1-8 deg at the same key-point position error (2.6 / 2.9 / 4.1 cm mean). Thighs,
   upper arms and the head track positions only (no G1 body matches their frames).
4. IK: `mink.FrameTask` per key point, a `PostureTask` towards `qpos0` (keeps unobserved joints, the
   wrists and the waist, near neutral), a second `PostureTask` towards the previous frame's solution
   (temporal smoothness), `ConfigurationLimit` (joint limits as hard constraints of the QP, so every
   iterate stays inside them), solved with `mink.solve_ik` for a few iterations per frame, warm
   started from the previous frame.
   Stance feet (`pin_feet`, on by default): where a source foot's heel or toe is low and slow
   (`source_contacts`), the robot foot's task gets `pin_cost` and a target held still from touchdown
   to lift-off, on the floor; in between, the foot's collision geoms keep `swing_clearance_m` off
   the floor (the floor constraint's margin, per foot).
5. A zero-phase Gaussian low-pass over the root and the joint angles (a convex average: it cannot
   leave the joint limits), then grounding: the root is shifted so that the feet's lowest point in
   stance sits at z = 0, and frames where a foot still dips below the floor are lifted.

`retarget()` returns a `MotionClip`; its header carries the source, licence, attribution, the
config and the report (IK frames/s, joint-limit violation, floor penetration, foot skating and the
key-point error to the scaled human).
"""

from __future__ import annotations

import importlib.metadata
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from legged_rl.motion.clip import MotionClip, MotionError, with_header
from legged_rl.motion.data import RobotMotionSpec, load_model, robot_spec
from legged_rl.motion.fk import quat_conj, quat_mul, quat_normalize
from legged_rl.motion.human import HumanMotion

# --- key-point tables ------------------------------------------------------------------------------


@dataclass(frozen=True)
class KeyPoint:
    """A robot point the IK drives: the origin of `body`, moved to the midpoint of the origins of the
    bodies in `between`, or to the centre of the mesh `mesh` (both measured at `qpos0`)."""

    body: str
    between: tuple[str, ...] = ()
    mesh: str = ""


ROBOT_KEY_POINTS: dict[str, dict[str, KeyPoint]] = {
    "g1": {
        # the hip centre: the G1's pelvis origin sits ~0.13 m above its hip joints, a human's root
        # (DeepMimic) or hip joints (CMU) at them
        "pelvis": KeyPoint("pelvis", between=("left_hip_roll_link", "right_hip_roll_link")),
        "torso": KeyPoint("torso_link"),  # its origin is the waist joint
        "head": KeyPoint("torso_link", mesh="head_link"),  # the G1's head is part of the torso
        "left_hip": KeyPoint("left_hip_roll_link"),
        "left_knee": KeyPoint("left_knee_link"),
        "left_foot": KeyPoint("left_ankle_roll_link"),
        "right_hip": KeyPoint("right_hip_roll_link"),
        "right_knee": KeyPoint("right_knee_link"),
        "right_foot": KeyPoint("right_ankle_roll_link"),
        "left_shoulder": KeyPoint("left_shoulder_roll_link"),
        "left_elbow": KeyPoint("left_elbow_link"),
        "left_hand": KeyPoint("left_wrist_yaw_link"),
        "right_shoulder": KeyPoint("right_shoulder_roll_link"),
        "right_elbow": KeyPoint("right_elbow_link"),
        "right_hand": KeyPoint("right_wrist_yaw_link"),
    }
}
"""Robot key points per robot (keys shared with `HUMAN_KEY_POINTS`)."""


@dataclass(frozen=True)
class HumanPoint:
    """The human side of a key point: the mean position of `positions`, the orientation of `frame`."""

    positions: tuple[str, ...]
    frame: str = ""


def _sides(table: dict[str, HumanPoint], left: str, right: str) -> dict[str, HumanPoint]:
    """Copy every `left_*` entry to `right_*`, swapping the side markers in the human names."""
    out = dict(table)
    for key, point in table.items():
        if key.startswith("left_"):
            out["right_" + key[5:]] = HumanPoint(
                tuple(n.replace(left, right) for n in point.positions), point.frame.replace(left, right)
            )
    return out


HUMAN_KEY_POINTS: dict[str, dict[str, HumanPoint]] = {
    # DeepMimic humanoid3d: root at the hip centre; chest is the lower spine joint; "head" the
    # centre of the head sphere (added by the reader); wrists are the ends of the forearms.
    "deepmimic_humanoid3d": _sides(
        {
            "pelvis": HumanPoint(("left_hip", "right_hip"), "root"),
            "torso": HumanPoint(("chest",), "chest"),
            "head": HumanPoint(("head",)),
            "left_hip": HumanPoint(("left_hip",)),
            "left_knee": HumanPoint(("left_knee",), "left_knee"),
            "left_foot": HumanPoint(("left_ankle",), "left_ankle"),
            "left_shoulder": HumanPoint(("left_shoulder",)),
            "left_elbow": HumanPoint(("left_elbow",), "left_elbow"),
            "left_hand": HumanPoint(("left_wrist",), "left_wrist"),
        },
        "left_",
        "right_",
    ),
    # CMU (BVH): Hips is the root above the hip joints; Chest the joint ~0.11 m above it, Chest2 the
    # upper chest (its frame stands for the rigid robot torso); the head centre is the midpoint of
    # the Head joint and its end site.
    "cmu": _sides(
        {
            "pelvis": HumanPoint(("LeftHip", "RightHip"), "Hips"),
            "torso": HumanPoint(("Chest",), "Chest2"),
            "head": HumanPoint(("Head", "Head_end")),
            "left_hip": HumanPoint(("LeftHip",)),
            "left_knee": HumanPoint(("LeftKnee",), "LeftKnee"),
            "left_foot": HumanPoint(("LeftAnkle",), "LeftAnkle"),
            "left_shoulder": HumanPoint(("LeftShoulder",)),
            "left_elbow": HumanPoint(("LeftElbow",), "LeftElbow"),
            "left_hand": HumanPoint(("LeftWrist",), "LeftWrist"),
        },
        "Left",
        "Right",
    ),
}
"""Human key points per source skeleton (`HumanMotion.skeleton`)."""


def _default_position_costs() -> dict[str, float]:
    sided = {"hip": 1.0, "knee": 2.0, "foot": 8.0, "shoulder": 2.0, "elbow": 2.0, "hand": 3.0}
    return {
        "pelvis": 5.0,
        "torso": 2.0,
        "head": 1.0,
        **{f"{s}_{k}": v for s in ("left", "right") for k, v in sided.items()},
    }


def _default_orientation_costs() -> dict[str, float]:
    limbs = {f"{side}_{k}": 0.5 for side in ("left", "right") for k in ("knee", "elbow", "hand")}
    return {"pelvis": 3.0, "torso": 2.0, "left_foot": 3.0, "right_foot": 3.0, **limbs}


FIRST_FRAME_OFFSET_KEYS = ("left_knee", "right_knee", "left_elbow", "right_elbow", "left_hand", "right_hand")


@dataclass
class RetargetConfig:
    """Every knob of `retarget`. Costs are mink task costs (weights on m and rad of error)."""

    robot_height_m: float | None = None
    """Robot standing height; None: measured on the model at qpos0 (head top to foot sole)."""
    human_height_m: float | None = None
    """Human standing height; None: `HumanMotion.height_m`."""
    scale: float | None = None
    """Uniform scale applied to the whole human (overrides the two below); None: see `leg_scaling`."""
    arm_scaling: bool = True
    """Scale the elbows and hands about their shoulder by the arm-length ratio (shoulder-elbow-hand)
    instead of the upper-body scale (the G1's arm is ~0.37 m, a human's ~0.53 m for 1.62 m)."""
    leg_scaling: bool = True
    """Scale the pelvis path and the legs by the leg-length ratio (hip joint to sole) and the upper
    body about the pelvis by the height ratio; False: everything by the height ratio. The G1's legs
    are shorter for its height than a human's (0.66 of 1.32 m against 0.88 of 1.62 m), so one
    height scale leaves the pelvis several cm above what the legs can reach."""
    position_costs: dict[str, float] = field(default_factory=_default_position_costs)
    """Position cost per key point; a key point left out (or 0) is not tracked."""
    orientation_costs: dict[str, float] = field(default_factory=_default_orientation_costs)
    """Orientation cost per key point; left out: position only."""
    first_frame_offset_keys: tuple[str, ...] = FIRST_FRAME_OFFSET_KEYS
    """Key points whose orientation offset comes from the first frame (the robot's pose after a
    position-only IK of frame 0) instead of the zero poses: the limbs, whose zero poses differ (the
    G1's elbow is bent 90 deg at qpos0, a mocap skeleton's arm is straight)."""
    posture_cost: float = 0.05
    """Cost pulling every joint towards qpos0 (keeps the wrists and the waist neutral)."""
    smoothness_cost: float = 0.2
    """Cost pulling every joint towards the previous frame's solution."""
    damping: float = 1e-3
    """Damping of the IK QP (all dofs, constant)."""
    task_lm_damping: float = 1.0
    """Levenberg-Marquardt damping of each key-point task, scaled by its error (mink's remedy for
    targets out of reach, such as a human hand beyond the G1's shorter arm)."""
    solver: str = "daqp"
    """qpsolvers backend for mink.solve_ik."""
    iterations: int = 8
    """Most IK iterations per frame (warm-started from the previous frame)."""
    first_frame_iterations: int = 100
    """Most IK iterations on the first frame (started from qpos0 under the human's pelvis)."""
    tolerance_rad: float = 1e-4
    """Stop a frame's iterations when no coordinate moved more than this in one iteration."""
    limit_gain: float = 0.95
    """mink ConfigurationLimit gain: the share of the distance to a limit one step may close."""
    limit_margin_rad: float = 0.0
    """Keep the joints this far inside their limits."""
    floor_constraint: str = "all"
    """Keep collision geoms above the floor (z = 0 of the scaled human) inside the IK, as a mink
    CollisionAvoidanceLimit against a plane the IK model adds: "all" the robot's collision geoms
    (knees and hands too, for kneeling and cartwheels), "feet" only the feet's, "none" off."""
    floor_margin_m: float = 0.0
    """Smallest distance the floor constraint leaves between a foot geom and the floor."""
    floor_detection_m: float = 0.2
    """Geoms closer to the floor than this (above the margin) enter the floor constraint; it must
    exceed how far a geom falls in one IK step, or the step goes through the floor unchecked."""
    smooth_sigma_s: float = 0.02
    """Std of the zero-phase Gaussian low-pass over the root and joint angles, s; 0: off."""
    ground: bool = True
    """Shift the root so that the lowest foot point in stance sits at z = 0."""
    clamp_penetration: bool = True
    """Lift frames where a foot point is still below the floor after the shift."""
    stance_speed_m_per_s: float = 0.3
    """A foot slower than this (horizontally) counts as in stance, for the ground shift."""
    contact_height_m: float = 0.01
    """A foot whose lowest point is below this height counts as on the floor (foot skating)."""
    pin_feet: bool = True
    """Pin each robot foot in the world while the source foot is in contact (`source_contacts`): its
    key point holds one place from touchdown to lift-off (horizontally the median of its targets
    over the contact, `pin_targets`; vertically the floor)."""
    pin_cost: float = 100.0
    """Position cost of a pinned foot (the free foot's is `position_costs`; the pelvis's is 5)."""
    swing_clearance_m: float = 0.04
    """With `pin_feet`: while a foot's source is not in contact, the IK's floor constraint keeps that
    robot foot's collision geoms this far above the floor (0: the floor itself). The scaled human's
    swing toe skims the floor at 1-3 cm while moving at 2-3 m/s (DeepMimic walk, jog); on the G1's
    longer, rigid sole that is a scuff along the floor, not a step."""
    source_contact_height_m: float = 0.03
    """A source foot point within this height of its floor level (source metres) may be in contact."""
    source_contact_speed_m_per_s: float = 0.5
    """A source foot point slower than this (horizontally, source m/s) may be in contact."""
    source_floor_quantile: float = 0.05
    """A source foot point's floor level: this quantile of its height over the clip (the clips' floor
    is not always z = 0, and the ankle stands above the sole by a skeleton-specific height)."""
    source_contact_debounce_s: float = 0.05
    """Contacts and gaps between them shorter than this are dropped (a one-frame flicker is noise)."""


# --- small helpers ----------------------------------------------------------------------------------


def mink_version() -> str:
    try:
        return importlib.metadata.version("mink")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _mat_to_quat(mat: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(mat, dtype=float).reshape(9))
    return q


def _geom_points_z(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> tuple[float, float]:
    """Lowest and highest world z of one geom (mesh vertices; spheres exactly; else its AABB)."""
    r = data.geom_xmat[geom].reshape(3, 3)
    p = data.geom_xpos[geom]
    gtype = model.geom_type[geom]
    if gtype == mujoco.mjtGeom.mjGEOM_MESH:
        mid = model.geom_dataid[geom]
        start, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        z = model.mesh_vert[start : start + n] @ r[2] + p[2]
        return float(z.min()), float(z.max())
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        rad = model.geom_size[geom, 0]
        return float(p[2] - rad), float(p[2] + rad)
    centre, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]
    corners = centre + half * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    z = corners @ r[2] + p[2]
    return float(z.min()), float(z.max())


def standing_height(model: mujoco.MjModel) -> float:
    """Top of the highest geom minus the bottom of the lowest at `qpos0` (legs straight on the G1)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    zs = [_geom_points_z(model, data, g) for g in range(model.ngeom) if model.geom_bodyid[g] > 0]
    return max(z[1] for z in zs) - min(z[0] for z in zs)


def _robot_collision_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Collision geoms (contype or conaffinity set) of every body but the world."""
    collide = (model.geom_contype | model.geom_conaffinity) > 0
    return np.flatnonzero(collide & (model.geom_bodyid > 0))


def _foot_geoms(model: mujoco.MjModel, bodies: tuple[str, ...]) -> list[np.ndarray]:
    """Collision geoms (contype or conaffinity set) of each foot body; all its geoms if none collide."""
    out = []
    for name in bodies:
        bid = model.body(name).id
        geoms = np.flatnonzero(model.geom_bodyid == bid)
        colliding = geoms[(model.geom_contype[geoms] | model.geom_conaffinity[geoms]) > 0]
        out.append(colliding if colliding.size else geoms)
    return out


def _gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Zero-phase Gaussian filter along axis 0, edges padded with the end values."""
    if sigma_frames <= 0 or x.shape[0] < 3:
        return x.copy()
    radius = max(1, int(np.ceil(3.0 * sigma_frames)))
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma_frames) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(x[:1], radius, 0), x, np.repeat(x[-1:], radius, 0)])
    out = np.zeros_like(x, dtype=float)
    for i, w in enumerate(k):
        out += w * pad[i : i + x.shape[0]]
    return out


def _smooth_quats(q: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian-average unit quaternions (T, 4) after aligning each to its predecessor's hemisphere."""
    q = q.copy()
    for t in range(1, q.shape[0]):
        if np.dot(q[t], q[t - 1]) < 0:
            q[t] = -q[t]
    return quat_normalize(_gaussian_smooth(q, sigma_frames))


# --- the IK model -----------------------------------------------------------------------------------


@dataclass
class _IkModel:
    model: mujoco.MjModel
    sites: dict[str, str]  # key point -> site name
    rest_quat: dict[str, np.ndarray]  # key point -> world orientation of its site at qpos0
    pelvis_offset: np.ndarray  # the pelvis key point in the root body's frame
    root_qpos: int  # qpos address of the free joint
    joint_qpos: np.ndarray  # qpos addresses of the robot's joints, in its clip order


FLOOR_GEOM = "rt_floor"


def _build_ik_model(robot: RobotMotionSpec, keys: list[str]) -> _IkModel:
    """The robot model with one site per key point (`rt_<key>`), placed from `ROBOT_KEY_POINTS`, and
    a floor plane `rt_floor` at z = 0 (for the IK's floor constraint only)."""
    from legged_rl.sim.model import resolve_asset

    if robot.name not in ROBOT_KEY_POINTS:
        raise MotionError(f"no retargeting key points for robot '{robot.name}'")
    table = ROBOT_KEY_POINTS[robot.name]
    base = load_model(robot.model)
    data = mujoco.MjData(base)
    mujoco.mj_kinematics(base, data)
    spec = mujoco.MjSpec.from_file(str(resolve_asset(robot.model)))
    sites = {}
    for key in keys:
        kp = table[key]
        bid = base.body(kp.body).id
        if kp.between:
            point = np.mean([data.xpos[base.body(b).id] for b in kp.between], axis=0)
        elif kp.mesh:
            geoms = [g for g in range(base.ngeom) if base.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
            geom = next((g for g in geoms if base.mesh(base.geom_dataid[g]).name == kp.mesh), None)
            if geom is None:
                raise MotionError(f"robot '{robot.name}': no geom with mesh '{kp.mesh}'")
            mid = base.geom_dataid[geom]
            verts = base.mesh_vert[base.mesh_vertadr[mid] : base.mesh_vertadr[mid] + base.mesh_vertnum[mid]]
            world = verts @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]
            point = 0.5 * (world.min(axis=0) + world.max(axis=0))
        else:
            point = data.xpos[bid]
        local = data.xmat[bid].reshape(3, 3).T @ (point - data.xpos[bid])
        sites[key] = f"rt_{key}"
        spec.body(kp.body).add_site(name=sites[key], pos=local)
    spec.worldbody.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    model = spec.compile()
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    rest = {k: _mat_to_quat(d.site(s).xmat) for k, s in sites.items()}
    free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    if free.size == 0:
        raise MotionError(f"robot '{robot.name}' has no floating base")
    root_body = model.jnt_bodyid[free[0]]
    pelvis_site = model.site(sites["pelvis"]) if "pelvis" in sites else None
    if pelvis_site is not None and model.site_bodyid[pelvis_site.id] != root_body:
        raise MotionError("the pelvis key point must be on the floating-base body")
    return _IkModel(
        model=model,
        sites=sites,
        rest_quat=rest,
        pelvis_offset=np.array(model.site_pos[pelvis_site.id]) if pelvis_site is not None else np.zeros(3),
        root_qpos=int(model.jnt_qposadr[free[0]]),
        joint_qpos=np.array([model.joint(n).qposadr[0] for n in robot.joint_names]),
    )


# --- targets ----------------------------------------------------------------------------------------


LOWER_BODY = ("pelvis", "left_hip", "left_knee", "left_foot", "right_hip", "right_knee", "right_foot")
"""Key points scaled with the pelvis path (by the leg scale)."""
ARM_POINTS = {"left_elbow": "left_shoulder", "left_hand": "left_shoulder"}
ARM_POINTS.update({k.replace("left", "right"): v.replace("left", "right") for k, v in ARM_POINTS.items()})
"""Key points scaled about their shoulder (by the arm scale), and that shoulder."""


@dataclass(frozen=True)
class Scales:
    """How the human is scaled. `legs`: the pelvis path and the lower body, about the world origin;
    `upper`: the torso, head and shoulders about the pelvis; `arms`: elbows and hands about their
    shoulder. All three equal is one uniform scale."""

    legs: float
    upper: float
    arms: float

    @classmethod
    def uniform(cls, s: float) -> Scales:
        return cls(s, s, s)


def human_targets(
    human: HumanMotion,
    keys: list[str],
    scales: Scales,
    robot_rest: dict[str, np.ndarray],
    human_rest: dict[str, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Scaled target positions (T, K, 3) and orientations (T, K, 4) w x y z.

    Positions: see `Scales`. Orientations carry the offset `R_h(t) R_h0^-1 R_r0` between a human
    reference orientation `R_h0` (the reader's zero pose, or `human_rest[key]`) and the robot's in the
    same pose `R_r0` (`robot_rest[key]`); identity where a key point tracks no orientation."""
    table = _human_table(human)
    t = human.num_frames
    pos, rot = np.empty((t, len(keys), 3)), np.tile([1.0, 0.0, 0.0, 0.0], (t, len(keys), 1))

    def point(key: str) -> np.ndarray:
        return np.mean([human.positions[:, human.index(n)] for n in table[key].positions], axis=0)

    def target(key: str) -> np.ndarray:
        p = point(key)
        if key in LOWER_BODY:
            return scales.legs * p
        if key in ARM_POINTS:
            shoulder = ARM_POINTS[key]
            return target(shoulder) + scales.arms * (p - point(shoulder))
        return scales.legs * pelvis + scales.upper * (p - pelvis)

    pelvis = point("pelvis")
    rest = human.rest_rotations
    for k, key in enumerate(keys):
        pos[:, k] = target(key)
        frame = table[key].frame
        if frame:
            j = human.index(frame)
            if human_rest is not None and key in human_rest:
                r_h0 = human_rest[key]
            else:
                r_h0 = rest[j] if rest is not None else np.array([1.0, 0.0, 0.0, 0.0])
            offset = quat_mul(quat_conj(r_h0), robot_rest[key])
            rot[:, k] = quat_normalize(quat_mul(human.rotations[:, j], np.broadcast_to(offset, (t, 4))))
    return pos, rot


def _human_table(human: HumanMotion) -> dict[str, HumanPoint]:
    if human.skeleton not in HUMAN_KEY_POINTS:
        known = ", ".join(sorted(HUMAN_KEY_POINTS))
        raise MotionError(
            f"{human.source}: no key-point mapping for skeleton '{human.skeleton}' (known: {known})"
        )
    return HUMAN_KEY_POINTS[human.skeleton]


def _chain_length(points: list[np.ndarray]) -> float:
    return float(sum(np.linalg.norm(b - a) for a, b in zip(points[:-1], points[1:], strict=True)))


def human_arm_length(human: HumanMotion) -> float:
    """Shoulder to elbow to hand (bone lengths, first frame), mean of both arms."""
    table = _human_table(human)
    p = human.positions[0]
    return float(
        np.mean(
            [
                _chain_length(
                    [p[human.index(table[f"{s}_{b}"].positions[0])] for b in ("shoulder", "elbow", "hand")]
                )
                for s in ("left", "right")
            ]
        )
    )


def robot_arm_length(ik: _IkModel) -> float:
    """Shoulder to elbow to hand key points at `qpos0`, mean of both arms."""
    data = mujoco.MjData(ik.model)
    mujoco.mj_kinematics(ik.model, data)
    return float(
        np.mean(
            [
                _chain_length([data.site(ik.sites[f"{s}_{b}"]).xpos for b in ("shoulder", "elbow", "hand")])
                for s in ("left", "right")
            ]
        )
    )


def human_leg_length(human: HumanMotion) -> float:
    """Hip joint to sole: thigh + shank bone lengths + the ankle's height over the floor (median over
    the first 0.5 s of the lower ankle), mean of both legs."""
    table = _human_table(human)
    p = human.positions
    k = max(1, min(human.num_frames, int(round(0.5 * human.fps))))
    lengths, ankles = [], []
    for side in ("left", "right"):
        hip, knee, ankle = (human.index(table[f"{side}_{b}"].positions[0]) for b in ("hip", "knee", "foot"))
        lengths.append(np.linalg.norm(p[0, knee] - p[0, hip]) + np.linalg.norm(p[0, ankle] - p[0, knee]))
        ankles.append(p[:k, ankle, 2])
    ankle_height = float(np.median(np.min(ankles, axis=0)))
    return float(np.mean(lengths)) + max(ankle_height, 0.0)


def robot_leg_length(model: mujoco.MjModel, hip_body: str, foot_geoms: np.ndarray) -> float:
    """Hip key-point height minus the sole's lowest point at `qpos0`."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    sole = min(_geom_points_z(model, data, g)[0] for g in foot_geoms)
    return float(data.xpos[model.body(hip_body).id, 2] - sole)


# --- stance-foot pinning ---------------------------------------------------------------------------

FOOT_KEYS = ("left_foot", "right_foot")
"""Key points that `pin_feet` holds in place while their source foot is in contact."""


HUMAN_CONTACT_POINTS: dict[str, dict[str, tuple[str, ...]]] = {
    # DeepMimic: the back and front of the foot box's sole (end points the reader adds)
    "deepmimic_humanoid3d": {
        "left_foot": ("left_heel", "left_toe"),
        "right_foot": ("right_heel", "right_toe"),
    },
    # CMU: the ankle (above the heel) and the toe joint (the ball of the foot)
    "cmu": {"left_foot": ("LeftAnkle", "LeftToe"), "right_foot": ("RightAnkle", "RightToe")},
}
"""Source points whose contact with the floor plants each foot (any of them; default: the foot key
point's own)."""


def _runs(mask: np.ndarray, value: bool = True) -> list[tuple[int, int]]:
    """`[start, stop)` of each run of `value` in the boolean `mask` (T,)."""
    edges = np.diff(np.concatenate([[0], (mask == value).astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def _debounce(mask: np.ndarray, frames: int) -> np.ndarray:
    """`mask` with inner gaps shorter than `frames` filled, then contacts shorter than `frames` dropped
    unless they touch the clip's ends (a contact cut by the clip's end is still a contact)."""
    out = mask.copy()
    for start, stop in _runs(out, False):
        if stop - start < frames and start > 0 and stop < out.size:
            out[start:stop] = True
    for start, stop in _runs(out, True):
        if stop - start < frames and start > 0 and stop < out.size:
            out[start:stop] = False
    return out


def source_contacts(points: np.ndarray, fps: float, cfg: RetargetConfig) -> np.ndarray:
    """Frames (T,) bool where a source foot is on the floor, from its contact points `points` (T, 3)
    or (T, P, 3): some point within `source_contact_height_m` of its own floor level (the
    `source_floor_quantile` of its height) and slower than `source_contact_speed_m_per_s`
    horizontally, debounced by `source_contact_debounce_s`. Heel and toe both count: in a rolling
    step the heel holds still, then the toe, while the ankle between them moves throughout."""
    pts = points[:, None] if points.ndim == 2 else points
    z = pts[..., 2]  # (T, P)
    floor = np.quantile(z, cfg.source_floor_quantile, axis=0)
    if pts.shape[0] > 1:
        speed = np.linalg.norm(np.gradient(pts[..., :2], 1.0 / fps, axis=0), axis=-1)
    else:
        speed = np.zeros(z.shape)
    low_and_slow = (z - floor < cfg.source_contact_height_m) & (speed < cfg.source_contact_speed_m_per_s)
    return _debounce(low_and_slow.any(axis=1), max(1, int(round(cfg.source_contact_debounce_s * fps))))


def pin_targets(
    target_pos: np.ndarray, keys: list[str], contacts: dict[str, np.ndarray], floor_z: dict[str, float]
) -> np.ndarray:
    """`target_pos` (T, K, 3) with each contacting foot held from touchdown to lift-off: horizontally
    at the median of its targets over the contact (the human's ankle rolls forward over a planted
    foot; the median halves the jump into the swing at either end, where holding the touchdown
    point would put it all at lift-off), vertically at `floor_z[key]` (its site's height when the
    sole is flat on the floor)."""
    out = target_pos.copy()
    for key, mask in contacts.items():
        k = keys.index(key)
        for start, stop in _runs(mask):
            out[start:stop, k, :2] = np.median(target_pos[start:stop, k, :2], axis=0)
            out[start:stop, k, 2] = floor_z[key]
    return out


def _site_floor_height(ik: _IkModel, key: str, geoms: np.ndarray) -> float:
    """Height of key point `key`'s site above the lowest point of `geoms` (its sole) at `qpos0`."""
    data = mujoco.MjData(ik.model)
    mujoco.mj_kinematics(ik.model, data)
    sole = min(_geom_points_z(ik.model, data, int(g))[0] for g in geoms)
    return float(data.site(ik.sites[key]).xpos[2] - sole)


_PIN_LIMITS = {
    "pin_cost": ("> 0", lambda v: v > 0),
    "source_contact_height_m": ("> 0", lambda v: v > 0),
    "source_contact_speed_m_per_s": ("> 0", lambda v: v > 0),
    "source_floor_quantile": ("in [0, 1]", lambda v: 0 <= v <= 1),
    "source_contact_debounce_s": (">= 0", lambda v: v >= 0),
    "swing_clearance_m": (">= 0", lambda v: v >= 0),
}


def check_pin_config(cfg: RetargetConfig) -> None:
    """`MotionError` (one line) for a pinning setting that is not a finite number in its range."""
    for name, (rule, ok) in _PIN_LIMITS.items():
        value = getattr(cfg, name)
        if (
            not isinstance(value, int | float)
            or isinstance(value, bool)
            or not np.isfinite(value)
            or not ok(value)
        ):
            raise MotionError(f"{name} must be a finite number {rule}, got {value!r}")


def _pinned_feet(
    human: HumanMotion, ik: _IkModel, keys: list[str], feet: list[np.ndarray], robot: RobotMotionSpec, cfg
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Source contacts (T,) per foot key point the IK tracks, and each foot site's floor height."""
    if not cfg.pin_feet:
        return {}, {}
    table = HUMAN_CONTACT_POINTS.get(human.skeleton, {})
    contacts, floor_z = {}, {}
    for key in FOOT_KEYS:
        if key not in keys:
            continue
        names = table.get(key, _human_table(human)[key].positions)
        points = np.stack([human.positions[:, human.index(n)] for n in names], axis=1)
        contacts[key] = source_contacts(points, human.fps, cfg)
        body = ROBOT_KEY_POINTS[robot.name][key].body
        floor_z[key] = _site_floor_height(ik, key, feet[list(robot.foot_bodies).index(body)])
    return contacts, floor_z


def _swing_frames(
    contacts: dict[str, np.ndarray], spec: RobotMotionSpec, robot: str, frames: int
) -> np.ndarray:
    """(T, feet) bool, in `spec.foot_bodies` order: a foot the pinning watches is not pinned now."""
    swing = np.zeros((frames, len(spec.foot_bodies)), dtype=bool)
    for key, mask in contacts.items():
        foot = list(spec.foot_bodies).index(ROBOT_KEY_POINTS[robot][key].body)
        swing[:, foot] = ~mask
    return swing


def _floor_limits(mink: Any, model: mujoco.MjModel, feet: list[np.ndarray], cfg: RetargetConfig):
    """mink limits that keep geoms above the floor plane: a list for the body's geoms (the feet
    excepted; empty unless `floor_constraint` is "all"), and per foot a pair (stance, swing) whose
    swing limit adds `swing_clearance_m` to the margin. Both empty for "none"."""
    if cfg.floor_constraint == "none":
        return [], []

    def limit(geoms: np.ndarray, margin: float) -> Any:
        return mink.CollisionAvoidanceLimit(
            model,
            [([int(g) for g in geoms], [FLOOR_GEOM])],
            minimum_distance_from_collisions=margin,
            collision_detection_distance=margin + cfg.floor_detection_m,
        )

    body = []
    if cfg.floor_constraint == "all":
        rest = np.setdiff1d(_robot_collision_geoms(model), np.concatenate(feet))
        body = [limit(rest, cfg.floor_margin_m)] if rest.size else []
    pairs = [
        (limit(g, cfg.floor_margin_m), limit(g, cfg.floor_margin_m + cfg.swing_clearance_m)) for g in feet
    ]
    return body, pairs


# --- the retargeter --------------------------------------------------------------------------------


@dataclass
class RetargetResult:
    """The retargeted trajectory (T frames, J robot joints) and its report."""

    fps: float
    joint_names: list[str]
    root_pos: np.ndarray  # (T, 3) m
    root_quat: np.ndarray  # (T, 4) w x y z
    joint_pos: np.ndarray  # (T, J) rad
    report: dict[str, Any]
    header: dict[str, Any]


def _active_keys(cfg: RetargetConfig, robot: str, human: HumanMotion) -> list[str]:
    """Key points with a cost, in table order; `MotionError` for unknown robots, skeletons, keys."""
    if robot not in ROBOT_KEY_POINTS:
        raise MotionError(f"no retargeting key points for robot '{robot}'")
    human_keys = _human_table(human)
    unknown = (set(cfg.position_costs) | set(cfg.orientation_costs)) - set(ROBOT_KEY_POINTS[robot])
    if unknown:
        raise MotionError(f"unknown key point(s) in the costs: {', '.join(sorted(unknown))}")
    keys = [
        k
        for k in ROBOT_KEY_POINTS[robot]
        if k in human_keys and (cfg.position_costs.get(k, 0.0) > 0 or cfg.orientation_costs.get(k, 0.0) > 0)
    ]
    if "pelvis" not in keys:
        raise MotionError("the pelvis key point needs a position or orientation cost")
    return keys


def retarget_arrays(
    human: HumanMotion,
    robot: str = "g1",
    config: RetargetConfig | None = None,
    frames: tuple[int, int | None] | None = None,
) -> RetargetResult:
    """Per-frame differential IK of `human` (optionally only `frames = (start, stop)`) onto `robot`.

    Returns plain arrays and a report; `retarget` wraps them into a `MotionClip`.
    """
    import mink

    cfg = config or RetargetConfig()
    spec = robot_spec(robot)
    if frames is not None:
        human = human.sliced(*frames)
    if human.num_frames < 1:
        raise MotionError(f"{human.source}: no frames to retarget")
    keys = _active_keys(cfg, robot, human)
    ik = _build_ik_model(spec, keys)
    model = ik.model
    robot_h = cfg.robot_height_m or standing_height(load_model(spec.model))
    human_h = cfg.human_height_m or human.height_m
    if not (np.isfinite(human_h) and human_h > 0):
        raise MotionError(f"{human.source}: cannot estimate the human's height (got {human_h})")
    feet = _foot_geoms(model, spec.foot_bodies)
    if cfg.scale:
        scales = Scales.uniform(cfg.scale)
    else:
        upper = robot_h / human_h
        hip = ROBOT_KEY_POINTS[robot]["left_hip"].body
        legs = robot_leg_length(model, hip, feet[0]) / human_leg_length(human) if cfg.leg_scaling else upper
        arm_keys = {"left_shoulder", "left_elbow", "left_hand", "right_shoulder", "right_elbow", "right_hand"}
        arms_ok = cfg.arm_scaling and arm_keys <= set(keys)
        arms = robot_arm_length(ik) / human_arm_length(human) if arms_ok else upper
        scales = Scales(legs, upper, arms)
    target_pos, target_rot = human_targets(human, keys, scales, ik.rest_quat)

    tasks = {
        k: mink.FrameTask(
            ik.sites[k],
            "site",
            position_cost=cfg.position_costs.get(k, 0.0),
            orientation_cost=cfg.orientation_costs.get(k, 0.0),
            lm_damping=cfg.task_lm_damping,
        )
        for k in keys
    }
    neutral = mink.PostureTask(model, cost=cfg.posture_cost)
    neutral.set_target(model.qpos0)
    previous = mink.PostureTask(model, cost=cfg.smoothness_cost)
    joint_limits = mink.ConfigurationLimit(
        model, gain=cfg.limit_gain, min_distance_from_limits=cfg.limit_margin_rad
    )
    check_pin_config(cfg)
    if cfg.floor_constraint not in ("all", "feet", "none"):
        raise MotionError(f"floor_constraint must be all, feet or none, got {cfg.floor_constraint!r}")
    body_floor, feet_floor = _floor_limits(mink, model, feet, cfg)
    dt = 1.0 / human.fps
    # Stance feet are pinned by raising their FrameTask's position cost towards a held target rather
    # than by a hard equality: with joint limits and the floor as hard constraints, a hard pin out of
    # reach (a long stride on the G1's shorter legs) would leave the QP infeasible; a costly soft pin
    # degrades to the nearest reachable pose.
    contacts, floor_z = _pinned_feet(human, ik, keys, feet, spec, cfg)
    swing = _swing_frames(contacts, spec, robot, human.num_frames)

    def limits_at(t: int) -> list:
        """Joint limits, the floor, and each foot's floor limit: lifted by the clearance in swing."""
        on_floor = [pair[1] if swing[t, i] else pair[0] for i, pair in enumerate(feet_floor)]
        return [joint_limits, *body_floor, *on_floor]

    # first frame: qpos0, the root placed so that the pelvis key point sits on its target
    q = model.qpos0.copy()
    p0 = keys.index("pelvis")
    root_q = target_rot[0, p0] if cfg.orientation_costs.get("pelvis", 0.0) > 0 else np.array([1.0, 0, 0, 0])
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, root_q)
    q[ik.root_qpos : ik.root_qpos + 3] = target_pos[0, p0] - rot.reshape(3, 3) @ ik.pelvis_offset
    q[ik.root_qpos + 3 : ik.root_qpos + 7] = root_q
    conf = mink.Configuration(model, q)

    def set_targets(t: int) -> None:
        for k, key in enumerate(keys):
            tasks[key].set_target(
                mink.SE3.from_rotation_and_translation(mink.SO3(target_rot[t, k]), ik_pos[t, k])
            )
        for key, mask in contacts.items():
            tasks[key].set_position_cost(cfg.pin_cost if mask[t] else cfg.position_costs.get(key, 0.0))

    def solve(task_list: list, iterations: int, limits: list) -> int:
        for i in range(iterations):
            # The QP's unknown is the step dq; with dt = 1 the returned "velocity" is dq itself.
            # (A time step here would only rescale mink's CollisionAvoidanceLimit, whose bound on
            # dq is gain * distance / dt: with dt = 1/fps it would let a foot sink ~fps times the
            # allowed distance in one step.)
            step = mink.solve_ik(conf, task_list, 1.0, cfg.solver, damping=cfg.damping, limits=limits)
            conf.integrate_inplace(step, 1.0)
            if np.max(np.abs(step)) < cfg.tolerance_rad:
                return i + 1
        return iterations

    t_frames = human.num_frames
    qs = np.empty((t_frames, model.nq))
    iters = np.zeros(t_frames, dtype=int)
    start = time.perf_counter()
    # frame 0 from qpos0, the first-frame-offset limbs by position only; their offsets follow
    late = [k for k in keys if k in cfg.first_frame_offset_keys and cfg.orientation_costs.get(k, 0.0) > 0]
    ik_pos = pin_targets(target_pos, keys, contacts, floor_z)
    for key in late:
        tasks[key].set_orientation_cost(0.0)
    set_targets(0)
    iters[0] = solve([*tasks.values(), neutral], cfg.first_frame_iterations, limits_at(0))
    if late:
        robot_rest, human_rest = dict(ik.rest_quat), {}
        table = _human_table(human)
        for key in late:
            robot_rest[key] = _mat_to_quat(conf.data.site_xmat[model.site(ik.sites[key]).id])
            human_rest[key] = human.rotations[0, human.index(table[key].frame)]
            tasks[key].set_orientation_cost(cfg.orientation_costs[key])
        target_pos, target_rot = human_targets(human, keys, scales, robot_rest, human_rest)
        ik_pos = pin_targets(target_pos, keys, contacts, floor_z)
    for t in range(t_frames):
        set_targets(t)
        previous.set_target(conf.q)
        iters[t] += solve([*tasks.values(), neutral, previous], cfg.iterations, limits_at(t))
        qs[t] = conf.q
    ik_s = time.perf_counter() - start

    root_pos = qs[:, ik.root_qpos : ik.root_qpos + 3].copy()
    root_quat = quat_normalize(qs[:, ik.root_qpos + 3 : ik.root_qpos + 7])
    joint_pos = qs[:, ik.joint_qpos].copy()
    sigma = cfg.smooth_sigma_s * human.fps
    root_pos, root_quat = _gaussian_smooth(root_pos, sigma), _smooth_quats(root_quat, sigma)
    joint_pos = _gaussian_smooth(joint_pos, sigma)

    # ground: the feet's lowest points per frame, one shift, then lift what still penetrates
    geom_low, geom_xy = _foot_tracks(model, ik, feet, root_pos, root_quat, joint_pos)
    low = geom_low.min(axis=1)
    speed = (
        np.linalg.norm(np.gradient(geom_xy, dt, axis=0), axis=-1) if t_frames > 1 else np.zeros_like(geom_low)
    )
    stance = speed[np.arange(t_frames), geom_low.argmin(axis=1)] < cfg.stance_speed_m_per_s
    ground_offset = 0.0
    # With pinning the stance feet already sit on z = 0 (their targets and the floor constraint),
    # so this shift is ~0; the 0.02 s smoothing above moves a pinned foot by ~0.01 m/s (DeepMimic
    # walk), far below what the checks count, so no re-pinning pass follows it.
    if cfg.ground:
        ground_offset = float(np.median(low[stance])) if stance.any() else float(low.min())
        root_pos[:, 2] -= ground_offset
        low, geom_low = low - ground_offset, geom_low - ground_offset
    lift = np.zeros(t_frames)
    if cfg.clamp_penetration:
        lift = np.maximum(0.0, -low)
        root_pos[:, 2] += lift
        geom_low = geom_low + lift[:, None]

    report = _report(
        human, spec, ik, keys, cfg, root_pos, root_quat, joint_pos, target_pos, geom_low, geom_xy, dt
    )
    report.update(
        {
            "ik_frames_per_s": t_frames / ik_s if ik_s > 0 else float("inf"),
            "ik_iterations_mean": float(iters.mean()),
            "scales": asdict(scales),
            "human_height_m": float(human_h),
            "robot_height_m": float(robot_h),
            "ground_offset_m": ground_offset,
            "max_lift_m": float(lift.max()),
            "source_contact_share": {key: float(mask.mean()) for key, mask in contacts.items()},
        }
    )
    header = {
        "source": human.source,
        "licence": human.licence,
        "attribution": human.attribution,
        "made_by": f"legged-rl retarget (mink {mink_version()})",
        "robot": spec.name,
        "source_skeleton": human.skeleton,
        "source_fps": human.fps,
        "source_frames": [int(frames[0]), frames[1]] if frames is not None else None,
        "source_cycles": int(human.meta.get("cycles", 1)),
        "retarget_config": asdict(cfg),
    }
    return RetargetResult(human.fps, list(spec.joint_names), root_pos, root_quat, joint_pos, report, header)


def _set_frame(ik: _IkModel, data: mujoco.MjData, root_pos, root_quat, joint_pos) -> None:
    data.qpos[:] = ik.model.qpos0
    data.qpos[ik.root_qpos : ik.root_qpos + 3] = root_pos
    data.qpos[ik.root_qpos + 3 : ik.root_qpos + 7] = root_quat
    data.qpos[ik.joint_qpos] = joint_pos


def _foot_tracks(model, ik, feet, root_pos, root_quat, joint_pos) -> tuple[np.ndarray, np.ndarray]:
    """Lowest z (T, G) and horizontal centre (T, G, 2) of every foot geom (G: all feet's geoms)."""
    data = mujoco.MjData(model)
    geoms = np.concatenate(feet)
    t_frames = root_pos.shape[0]
    low, xy = np.empty((t_frames, geoms.size)), np.empty((t_frames, geoms.size, 2))
    for t in range(t_frames):
        _set_frame(ik, data, root_pos[t], root_quat[t], joint_pos[t])
        mujoco.mj_kinematics(model, data)
        low[t] = [_geom_points_z(model, data, g)[0] for g in geoms]
        xy[t] = data.geom_xpos[geoms, :2]
    return low, xy


def _report(
    human, spec, ik, keys, cfg, root_pos, root_quat, joint_pos, target_pos, geom_low, geom_xy, dt
) -> dict[str, Any]:
    """Metrics of the final trajectory. Foot skating: the horizontal speed of each foot contact geom
    while its lowest point is below `contact_height_m`, averaged over those geom-frames."""
    model = ik.model
    data = mujoco.MjData(model)
    t_frames = root_pos.shape[0]
    site_ids = [model.site(ik.sites[k]).id for k in keys]
    err = np.empty((t_frames, len(keys)))
    for t in range(t_frames):
        _set_frame(ik, data, root_pos[t], root_quat[t], joint_pos[t])
        mujoco.mj_kinematics(model, data)
        err[t] = np.linalg.norm(data.site_xpos[site_ids] - target_pos[t], axis=-1)
    tracked = [i for i, k in enumerate(keys) if cfg.position_costs.get(k, 0.0) > 0]
    rng = np.array([model.jnt_range[model.joint(n).id] for n in spec.joint_names])
    violation = np.maximum(rng[:, 0] - joint_pos, joint_pos - rng[:, 1]).max(initial=0.0)
    on_floor = geom_low < cfg.contact_height_m
    if t_frames > 1:
        slip = np.linalg.norm(np.gradient(geom_xy, dt, axis=0), axis=-1)[on_floor]
    else:
        slip = np.zeros(0)
    travel = root_pos[-1, :2] - root_pos[0, :2]
    e = err[:, tracked]
    return {
        "source": human.source,
        "frames": int(t_frames),
        "fps": float(human.fps),
        "duration_s": (t_frames - 1) * dt,
        "max_joint_limit_violation_rad": float(max(violation, 0.0)),
        "foot_floor_penetration_m": float(max(0.0, -geom_low.min())),
        "foot_skating_m_per_s": float(slip.mean()) if slip.size else 0.0,
        "foot_skating_p95_m_per_s": float(np.percentile(slip, 95)) if slip.size else 0.0,
        "contact_height_m": cfg.contact_height_m,
        "foot_contact_share": float(on_floor.any(axis=1).mean()),
        "key_body_error_mean_m": float(e.mean()) if e.size else 0.0,
        "key_body_error_max_m": float(e.max()) if e.size else 0.0,
        "key_body_error_mean_per_key_m": {keys[i]: float(err[:, i].mean()) for i in tracked},
        "root_travel_m": float(np.linalg.norm(travel)),
        "root_travel_xy_m": [float(travel[0]), float(travel[1])],
    }


def retarget(
    human: HumanMotion,
    robot: str = "g1",
    config: RetargetConfig | None = None,
    frames: tuple[int, int | None] | None = None,
) -> MotionClip:
    """Retarget `human` onto `robot` and return the clip (FK and velocities by `MotionClip`); the
    report (also in `header["retarget_report"]`) adds `checks.validate_clip` where it exists."""
    res = retarget_arrays(human, robot, config, frames)
    spec = robot_spec(robot)
    clip = MotionClip.from_joint_trajectory(
        spec.model, res.fps, res.root_pos, res.root_quat, res.joint_pos, res.joint_names, res.header
    )
    report = dict(res.report)
    try:
        from legged_rl.motion.checks import validate_clip
    except ImportError:
        validate_clip = None
    # floor penetration over every collision geom, and foot skating with the checks' own stance
    # rule (the lowest foot geom within 3 cm of the floor), where `checks` is there
    report["floor_penetration_m"] = report["foot_floor_penetration_m"]
    if validate_clip is not None:
        checks = _jsonable(validate_clip(clip, load_model(spec.model)))
        report["checks"] = checks
        report["floor_penetration_m"] = checks["floor"]["max_penetration_m"]
        report["foot_skating_checks_m_per_s"] = checks["foot_skate"]["mean_mps"]
    return with_header(clip, retarget_report=report)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x
