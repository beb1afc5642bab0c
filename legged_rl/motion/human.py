"""Human motion-capture readers with forward kinematics: DeepMimic humanoid3d motions and BVH.

`load_human(path)` returns a `HumanMotion`: world positions and orientations of every joint (and of
a few end points: BVH end sites, the DeepMimic head centre) per frame, in a **z-up** world, metres,
quaternions w x y z. Both formats are y-up; each reader turns them z-up with one proper rotation `C`
of the world (positions `C p`, orientations `C R C^T`), chosen so that the skeleton's forward axis
becomes +x and its left +y:

| source | its axes | mapping to ours (x fwd, y left, z up) |
|---|---|---|
| DeepMimic humanoid3d | x forward, y up, z right | `(x, y, z) -> (x, -z, y)` (+90 deg about x) |
| BVH (CMU) | x left, y up, z forward | `(x, y, z) -> (z, x, y)` (+120 deg about (1, 1, 1)) |

Because the orientations are conjugated (`C R C^T`, not `C R`), a joint whose local rotations are
all zero has the identity orientation: the rest pose of both skeletons is world-aligned, like a
MuJoCo robot at `qpos0`, which is what the retargeter's orientation offsets build on.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from legged_rl.motion.clip import MotionError
from legged_rl.motion.fk import quat_conj, quat_mul, quat_normalize, quat_to_mat
from legged_rl.terms.quat import rotate

CMU_METRES_PER_UNIT = 0.0254 / 0.45
"""CMU's ASF/BVH length unit: 1/0.45 inch (so a thigh of ~7.3 units is ~0.41 m)."""

DEEPMIMIC_LICENCE = "MIT"
DEEPMIMIC_ATTRIBUTION = "DeepMimic motion data, Copyright (c) 2018 Xue Bin Peng (github.com/xbpeng/DeepMimic)"
CMU_LICENCE = "CMU Graphics Lab Motion Capture Database: free for research and commercial use"
CMU_ATTRIBUTION = (
    "The data used in this project was obtained from mocap.cs.cmu.edu; the database was created with "
    "funding from NSF EIA-0196217. BVH conversion from yuki-koyama/bvh11 (MIT)"
)
CMU_BONES = {"Hips", "LeftHip", "LeftKnee", "LeftAnkle", "RightHip", "Chest", "Head", "LeftShoulder"}
"""Joint names that mark a BVH as CMU's skeleton (the retargeter has a mapping table for it)."""


@dataclass
class HumanMotion:
    """A human motion after forward kinematics. Shapes: T frames, J joints or end points.

    `positions` (T, J, 3) world metres, z up; `rotations` (T, J, 4) world orientations w x y z;
    `parents[j]` the index of j's parent (-1 for the root, always index 0); `rest_rotations` (J, 4)
    the world orientations of the zero pose (identity for both readers, see the module docstring).
    """

    fps: float
    names: list[str]
    parents: list[int]
    positions: np.ndarray
    rotations: np.ndarray
    source: str
    licence: str
    attribution: str = ""
    skeleton: str = ""  # "deepmimic_humanoid3d", "cmu", or "bvh": picks the retargeter's mapping
    rest_height_m: float | None = None  # standing height from the skeleton itself, when it knows it
    rest_rotations: np.ndarray | None = None
    loop: bool = False  # the source marks the clip as a cycle (DeepMimic "Loop": "wrap")
    meta: dict = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.num_frames - 1) / self.fps

    @property
    def height_m(self) -> float:
        """Standing height: the skeleton's rest-pose height where the reader knows it (DeepMimic:
        head top to foot sole of its shapes); else the median over the first 0.5 s of the highest
        head point minus the lowest point of the body."""
        if self.rest_height_m is not None:
            return float(self.rest_height_m)
        k = max(1, min(self.num_frames, int(round(0.5 * self.fps))))
        z = self.positions[:k, :, 2]
        head = [i for i, n in enumerate(self.names) if "head" in n.lower()]
        top = z[:, head].max(axis=1) if head else z.max(axis=1)
        return float(np.median(top - z.min(axis=1)))

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise MotionError(f"{self.source}: no joint named '{name}'") from None

    def sliced(self, start: int = 0, stop: int | None = None) -> HumanMotion:
        """Frames `[start, stop)` (Python slice rules); a copy."""
        sl = slice(start, stop)
        out = replace(self, positions=self.positions[sl].copy(), rotations=self.rotations[sl].copy())
        if out.num_frames < 1:
            raise MotionError(f"{self.source}: frame range [{start}, {stop}) selects no frame")
        return out


# --- small rotation helpers (w x y z) --------------------------------------------------------------


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions `(..., 4)` of rotations by `angle (...)` rad about the unit `axis (3,)`."""
    half = 0.5 * np.asarray(angle, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * np.asarray(axis, dtype=float)], axis=-1)


def _mat_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternion (w first, w >= 0) of one rotation matrix."""
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2.0, m[2, 1] - m[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2.0, m[0, 2] - m[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2.0, m[1, 0] - m[0, 1])
    return quat_normalize(np.array([w, x, y, z]))


# World rotations from each format's y-up axes to ours (rows: our x, y, z in the source's axes).
DEEPMIMIC_TO_ZUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
BVH_TO_ZUP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _to_zup(c: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions `C p` and orientations `C R C^T` (as quaternions `qc q qc*`)."""
    qc = _mat_to_quat(c)
    return pos @ c.T, quat_normalize(quat_mul(quat_mul(qc, rot), quat_conj(qc)))


def _licence_beside(path: Path) -> str:
    """First line and copyright line of a LICENSE file in the clip's folder, or "unknown"."""
    for lic in sorted(path.parent.glob("LICENSE*")):
        lines = [ln.strip() for ln in lic.read_text(errors="replace").splitlines() if ln.strip()]
        if lines:
            copyright_line = next((ln for ln in lines if ln.lower().startswith("copyright")), "")
            return "; ".join(x for x in (lines[0], copyright_line) if x)
    return "unknown (no LICENSE file beside the clip)"


def _fk(
    parents: list[int],
    offsets: np.ndarray,
    local_rot: np.ndarray,
    root_pos: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, J, 3) and orientations (T, J, 4) from parent-relative `offsets (J, 3)`,
    local rotations `(T, J, 4)` and root positions `(T, 3)`; parents precede children."""
    t, j = local_rot.shape[:2]
    pos, rot = np.empty((t, j, 3)), np.empty((t, j, 4))
    for i, p in enumerate(parents):
        if p < 0:
            pos[:, i] = root_pos + offsets[i]
            rot[:, i] = local_rot[:, i]
        else:
            pos[:, i] = pos[:, p] + rotate(rot[:, p], np.broadcast_to(offsets[i], (t, 3)))
            rot[:, i] = quat_mul(rot[:, p], local_rot[:, i])
    return pos, quat_normalize(rot)


def _snap_fps(fps: float) -> float:
    """Round a rate written as a rounded frame time (DeepMimic's 0.033332 s) to the whole number it
    stands for, when within 0.01 %."""
    whole = round(fps)
    return float(whole) if whole > 0 and abs(fps - whole) < 1e-4 * fps else fps


def _check_finite(name: str, frames: np.ndarray) -> None:
    bad = np.flatnonzero(~np.isfinite(frames).all(axis=1))
    if bad.size:
        raise MotionError(f"{name}: frame {int(bad[0])} has NaN or infinite values")


# --- DeepMimic ------------------------------------------------------------------------------------

_DM_WIDTH = {"none": 0, "spherical": 4, "revolute": 1, "fixed": 0}
_DM_REVOLUTE_AXIS = np.array([0.0, 0.0, 1.0])  # humanoid3d's knees and elbows turn about local z


def _load_deepmimic_skeleton(path: Path) -> tuple[list[dict], list[dict]]:
    try:
        doc = json.loads(path.read_text())
        joints = sorted(doc["Skeleton"]["Joints"], key=lambda j: int(j["ID"]))
    except FileNotFoundError:
        raise MotionError(f"{path.name}: DeepMimic skeleton not found (expected beside the motion)") from None
    except (ValueError, KeyError, TypeError) as err:
        raise MotionError(
            f"{path.name}: not a DeepMimic skeleton ({err.__class__.__name__}: {err})"
        ) from None
    for j in joints:
        if j["Type"] not in _DM_WIDTH:
            raise MotionError(f"{path.name}: joint '{j['Name']}' has unknown type '{j['Type']}'")
        if any(float(j.get(k, 0.0)) != 0.0 for k in ("AttachThetaX", "AttachThetaY", "AttachThetaZ")):
            raise MotionError(f"{path.name}: joint '{j['Name']}' has a rotated attachment (not supported)")
    if not joints or int(joints[0]["Parent"]) != -1:
        raise MotionError(f"{path.name}: the first joint must be the root")
    return joints, list(doc.get("BodyDefs", []))


def _deepmimic_rest_height(joints: list[dict], bodies: list[dict]) -> float | None:
    """Head top minus foot sole of the body shapes in the zero pose (y up in the skeleton's frame)."""
    y = {}
    for j in joints:
        p = int(j["Parent"])
        y[int(j["ID"])] = (y[p] if p >= 0 else 0.0) + float(j["AttachY"])
    lo, hi = math.inf, -math.inf
    for b in bodies:
        centre = y.get(int(b["ID"]), 0.0) + float(b["AttachY"])
        shape = b.get("Shape")
        if shape == "sphere":
            half = float(b["Param0"]) / 2.0
        elif shape == "box":
            half = float(b["Param1"]) / 2.0
        elif shape == "capsule":
            half = float(b["Param1"]) / 2.0 + float(b["Param0"]) / 2.0
        else:
            continue
        lo, hi = min(lo, centre - half), max(hi, centre + half)
    return hi - lo if math.isfinite(hi - lo) else None


def _deepmimic_sole_points(bodies: list[dict], names: list[str]) -> list[tuple[str, int, np.ndarray]]:
    """End points `<side>_heel` and `<side>_toe` under each ankle: the back and front of its foot
    box's sole (the retargeter's foot-contact points), as (name, parent index, offset)."""
    out = []
    for b in bodies:
        name = str(b.get("Name", ""))
        if not name.endswith("_ankle") or b.get("Shape") != "box" or name not in names:
            continue
        if any(float(b.get(k, 0.0)) != 0.0 for k in ("AttachThetaX", "AttachThetaY", "AttachThetaZ")):
            continue  # a rotated shape: its sole is not along the ankle's axes
        centre = np.array([float(b[k]) for k in ("AttachX", "AttachY", "AttachZ")])
        half_length, half_height = float(b["Param0"]) / 2.0, float(b["Param1"]) / 2.0
        side = name[: -len("ankle")]
        for end, sign in (("heel", -1.0), ("toe", 1.0)):
            offset = centre + np.array([sign * half_length, -half_height, 0.0])  # x forward, y up
            out.append((f"{side}{end}", names.index(name), offset))
    return out


def _held_frames_only(dts: np.ndarray, step: float) -> bool:
    """Whether every frame time is `step`, or (the roll's one frame) within 5 % of a whole multiple of
    it: a frame held for two or more steps, which `_resample_uniform` spreads out again."""
    ratio = dts / step
    return bool(
        np.all((np.abs(ratio - 1.0) < 1e-4) | ((ratio > 1.5) & (np.abs(ratio - np.round(ratio)) < 0.05)))
    )


def _resample_uniform(
    dts: np.ndarray, step: float, root_pos: np.ndarray, local: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Root positions (T, 3) and local joint quaternions (T, J, 4) with uneven frame times `dts`
    (DeepMimic's roll holds one frame twice as long as the others) put on a uniform grid of `step` s:
    the player holds each frame for its own time, so that timing is the motion's. Linear blends;
    each quaternion first turned into its predecessor's hemisphere, then renormalised."""
    times = np.concatenate([[0.0], np.cumsum(dts)])[: root_pos.shape[0]]
    grid = np.arange(0.0, times[-1] + 0.5 * step, step)
    local = local.copy()
    for t in range(1, local.shape[0]):
        flip = np.sum(local[t] * local[t - 1], axis=-1) < 0
        local[t, flip] *= -1.0
    flat = local.reshape(local.shape[0], -1)
    pos = np.column_stack([np.interp(grid, times, root_pos[:, c]) for c in range(3)])
    quat = np.column_stack([np.interp(grid, times, flat[:, c]) for c in range(flat.shape[1])])
    return pos, quat_normalize(quat.reshape(grid.size, *local.shape[1:]))


def load_deepmimic(path: str | Path, skeleton: str | Path | None = None) -> HumanMotion:
    """A DeepMimic motion (`{"Loop", "Frames": [[dt, root pos 3, root quat 4, joints...]]}`) driving
    the skeleton `skeleton` (default: `humanoid3d.txt` beside the motion). Adds one end point,
    "head", the centre of the neck body's shape (the head sphere)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
        frames = np.asarray(doc["Frames"], dtype=float)
    except (ValueError, KeyError, TypeError) as err:
        raise MotionError(f"{path.name}: not a DeepMimic motion ({err.__class__.__name__})") from None
    skel_path = Path(skeleton) if skeleton is not None else path.parent / "humanoid3d.txt"
    joints, bodies = _load_deepmimic_skeleton(skel_path)
    width = 1 + 3 + 4 + sum(_DM_WIDTH[j["Type"]] for j in joints[1:])
    if frames.ndim != 2:
        lengths = sorted({len(f) for f in doc["Frames"]})
        raise MotionError(f"{path.name}: frames have {lengths} values, expected {width} each")
    if frames.shape[0] < 1:
        raise MotionError(f"{path.name}: no frames")
    if frames.shape[1] != width:
        raise MotionError(f"{path.name}: frames have {frames.shape[1]} values, expected {width}")
    _check_finite(path.name, frames)
    dts = frames[:-1, 0] if frames.shape[0] > 1 else frames[:, 0]
    step = float(np.median(dts))
    if np.any(dts <= 0) or not _held_frames_only(dts, step):
        raise MotionError(f"{path.name}: frame times must be positive and uniform")
    fps = _snap_fps(1.0 / step)

    t, nj = frames.shape[0], len(joints)
    local = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (t, nj, 1))
    col = 4
    for i, j in enumerate(joints):
        if i == 0:
            local[:, 0] = frames[:, col : col + 4]
            col += 4
        elif j["Type"] == "spherical":
            local[:, i] = frames[:, col : col + 4]
            col += 4
        elif j["Type"] == "revolute":
            local[:, i] = _axis_angle(_DM_REVOLUTE_AXIS, frames[:, col])
            col += 1
    norms = np.linalg.norm(local, axis=-1)
    if np.any(norms < 1e-6):
        raise MotionError(f"{path.name}: a joint quaternion has zero length")
    local = local / norms[..., None]
    root_pos = frames[:, 1:4]
    if np.ptp(dts) > 1e-4 * step:
        root_pos, local = _resample_uniform(dts, step, root_pos, local)
        t = local.shape[0]

    names = [str(j["Name"]) for j in joints]
    parents = [int(j["Parent"]) for j in joints]
    offsets = np.array([[float(j["AttachX"]), float(j["AttachY"]), float(j["AttachZ"])] for j in joints])
    offsets[0] = 0.0
    neck_body = next((b for b in bodies if b.get("Name") == "neck"), None)
    if neck_body is not None and "neck" in names:
        names.append("head")
        parents.append(names.index("neck"))
        head_off = [float(neck_body[k]) for k in ("AttachX", "AttachY", "AttachZ")]
        offsets = np.vstack([offsets, head_off])
        local = np.concatenate([local, np.tile([1.0, 0.0, 0.0, 0.0], (t, 1, 1))], axis=1)
    for name, parent, offset in _deepmimic_sole_points(bodies, names):
        names.append(name)
        parents.append(parent)
        offsets = np.vstack([offsets, offset])
        local = np.concatenate([local, np.tile([1.0, 0.0, 0.0, 0.0], (t, 1, 1))], axis=1)
    pos, rot = _fk(parents, offsets, local, root_pos)
    pos, rot = _to_zup(DEEPMIMIC_TO_ZUP, pos, rot)
    beside = _licence_beside(path)
    known = beside.startswith("MIT") and "Peng" in beside
    return HumanMotion(
        fps=fps,
        names=names,
        parents=parents,
        positions=pos,
        rotations=rot,
        source=path.name,
        licence=DEEPMIMIC_LICENCE if known else beside,
        attribution=DEEPMIMIC_ATTRIBUTION if known else "",
        skeleton="deepmimic_humanoid3d" if skel_path.name == "humanoid3d.txt" else "deepmimic",
        rest_height_m=_deepmimic_rest_height(joints, bodies),
        rest_rotations=np.tile([1.0, 0.0, 0.0, 0.0], (len(names), 1)),
        loop=str(doc.get("Loop", "none")).lower() == "wrap",
    )


# --- BVH --------------------------------------------------------------------------------------------

_BVH_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


@dataclass
class _BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]


def _parse_bvh_hierarchy(tokens: list[str], name: str) -> tuple[list[_BvhJoint], int]:
    """Joints (end sites as `<parent>_end` with no channels) and the index of the "MOTION" token."""
    joints: list[_BvhJoint] = []
    stack: list[int] = []
    i = 1  # after "HIERARCHY"

    def number(k: int) -> float:
        try:
            return float(tokens[k])
        except (IndexError, ValueError):
            raise MotionError(f"{name}: bad number near token {k} of the hierarchy") from None

    while i < len(tokens):
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            if (tok == "ROOT") != (not stack):
                raise MotionError(f"{name}: {tok} in the wrong place of the hierarchy")
            joints.append(_BvhJoint(tokens[i + 1], stack[-1] if stack else -1, np.zeros(3), []))
            i += 2
        elif tok == "End":  # "End Site"
            parent = stack[-1] if stack else -1
            joints.append(_BvhJoint(f"{joints[parent].name}_end", parent, np.zeros(3), []))
            i += 2
        elif tok == "{":
            if not joints:
                raise MotionError(f"{name}: '{{' before any joint")
            stack.append(len(joints) - 1)
            i += 1
        elif tok == "}":
            if not stack:
                raise MotionError(f"{name}: unbalanced '}}' in the hierarchy")
            stack.pop()
            i += 1
        elif tok == "OFFSET":
            joints[stack[-1]].offset = np.array([number(i + 1), number(i + 2), number(i + 3)])
            i += 4
        elif tok == "CHANNELS":
            n = int(number(i + 1))
            chans = tokens[i + 2 : i + 2 + n]
            for c in chans:
                if c.lower() not in {f"{a}{k}" for a in "xyz" for k in ("position", "rotation")}:
                    raise MotionError(f"{name}: unknown channel '{c}'")
            joints[stack[-1]].channels = [c.lower() for c in chans]
            i += 2 + n
        elif tok == "MOTION":
            if stack:
                raise MotionError(f"{name}: the hierarchy is not closed before MOTION")
            return joints, i
        else:
            raise MotionError(f"{name}: unexpected '{tok}' in the hierarchy")
    raise MotionError(f"{name}: no MOTION section")


def parse_bvh(text: str, name: str = "<bvh>", metres_per_unit: float = 1.0) -> HumanMotion:
    """Parse BVH text: a HIERARCHY of OFFSET/CHANNELS joints (rotation channels applied in the
    listed order, degrees: "Zrotation Yrotation Xrotation" is `Rz @ Ry @ Rx`), then MOTION frames.
    Lengths are multiplied by `metres_per_unit`. The world is converted y-up -> z-up."""
    tokens = text.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise MotionError(f"{name}: not a BVH file (no HIERARCHY)")
    joints, m = _parse_bvh_hierarchy(tokens, name)
    try:
        if tokens[m + 1] != "Frames:" or tokens[m + 3 : m + 5] != ["Frame", "Time:"]:
            raise ValueError
        n_frames, dt = int(tokens[m + 2]), float(tokens[m + 5])
    except (IndexError, ValueError):
        raise MotionError(f"{name}: MOTION needs 'Frames: N' and 'Frame Time: DT'") from None
    if n_frames < 1 or not dt > 0:
        raise MotionError(f"{name}: needs at least one frame and a positive frame time")
    width = sum(len(j.channels) for j in joints)
    values = tokens[m + 6 :]
    if len(values) != n_frames * width:
        raise MotionError(
            f"{name}: {len(values)} motion values, expected {n_frames} frames x {width} channels"
        )
    try:
        frames = np.asarray(values, dtype=float).reshape(n_frames, width)
    except ValueError:
        raise MotionError(f"{name}: a motion value is not a number") from None
    _check_finite(name, frames)

    local = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n_frames, len(joints), 1))
    offsets = np.array([j.offset for j in joints]) * metres_per_unit
    root_pos = np.zeros((n_frames, 3))
    col = 0
    for i, j in enumerate(joints):
        for c in j.channels:
            v = frames[:, col]
            col += 1
            if c.endswith("rotation"):
                local[:, i] = quat_mul(local[:, i], _axis_angle(_BVH_AXES[c[0]], np.deg2rad(v)))
            elif i == 0:
                root_pos[:, "xyz".index(c[0])] = v * metres_per_unit
            else:
                raise MotionError(f"{name}: position channels on '{j.name}' (only the root may move)")
    parents = [j.parent for j in joints]
    pos, rot = _fk(parents, offsets, quat_normalize(local), root_pos)
    pos, rot = _to_zup(BVH_TO_ZUP, pos, rot)
    names = [j.name for j in joints]
    return HumanMotion(
        fps=_snap_fps(1.0 / dt),
        names=names,
        parents=parents,
        positions=pos,
        rotations=rot,
        source=name,
        licence="unknown",
        skeleton="bvh",
        rest_rotations=np.tile([1.0, 0.0, 0.0, 0.0], (len(names), 1)),
    )


def load_bvh(path: str | Path, metres_per_unit: float | None = None) -> HumanMotion:
    """A BVH file. CMU's skeleton (recognised by its joint names) is read in CMU units
    (`CMU_METRES_PER_UNIT`) and carries the CMU database's licence; any other BVH is read with
    `metres_per_unit` (default 1) and the licence of a LICENSE file beside it, if any."""
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except IsADirectoryError:
        raise MotionError(f"{path}: is a folder, not a motion file") from None
    # FK positions are linear in the lengths: parse in file units, then scale.
    motion = parse_bvh(text, path.name, 1.0)
    cmu = set(motion.names) >= CMU_BONES
    if metres_per_unit is None:
        metres_per_unit = CMU_METRES_PER_UNIT if cmu else 1.0
    motion.positions = motion.positions * metres_per_unit
    if cmu:
        motion.skeleton, motion.licence = "cmu", CMU_LICENCE
        bvh11 = path.parent / "LICENSE.bvh11"
        motion.attribution = CMU_ATTRIBUTION if bvh11.exists() else CMU_ATTRIBUTION.split("; BVH")[0]
    else:
        motion.licence = _licence_beside(path)
    return motion


# --- entry point ------------------------------------------------------------------------------------


def loop_motion(motion: HumanMotion, cycles: int) -> HumanMotion:
    """Repeat a cycle `cycles` times, each copy moved by the root's horizontal displacement and yaw
    from the first to the last frame (DeepMimic's "wrap" loops; the last frame closes the cycle, so
    it is dropped from every copy but the final one)."""
    if cycles < 1:
        raise MotionError(f"{motion.source}: cycles must be >= 1, got {cycles}")
    if cycles == 1 or motion.num_frames < 2:
        return motion

    def heading(q: np.ndarray) -> float:
        r = quat_to_mat(q)
        return math.atan2(r[1, 0], r[0, 0])

    root0, root1 = motion.positions[0, 0], motion.positions[-1, 0]
    dyaw = heading(motion.rotations[-1, 0]) - heading(motion.rotations[0, 0])
    qd = _axis_angle(np.array([0.0, 0.0, 1.0]), dyaw)
    body_p, body_q = motion.positions[:-1], motion.rotations[:-1]
    pos_chunks, rot_chunks = [], []
    shift_q, shift_p = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    for k in range(cycles):
        last = k == cycles - 1
        p = motion.positions if last else body_p
        q = motion.rotations if last else body_q
        # the k-th copy: rotate about the first root's vertical axis, then translate
        rel = p - np.array([root0[0], root0[1], 0.0])
        pos_chunks.append(rotate(shift_q, rel) + np.array([root0[0], root0[1], 0.0]) + shift_p)
        rot_chunks.append(quat_mul(np.broadcast_to(shift_q, q.shape), q))
        # compose one more cycle's displacement: x -> qd (x - r0) + r1 (horizontal)
        step = np.array([root1[0] - root0[0], root1[1] - root0[1], 0.0])
        shift_p = shift_p + rotate(shift_q, step)
        shift_q = quat_mul(qd, shift_q)
    return replace(
        motion,
        positions=np.concatenate(pos_chunks),
        rotations=quat_normalize(np.concatenate(rot_chunks)),
        meta={**motion.meta, "cycles": cycles},
    )


def load_human(path: str | Path, cycles: int = 1) -> HumanMotion:
    """Read a human motion by its format: DeepMimic motion JSON (`.txt`/`.json` with "Frames") or BVH
    (`.bvh`, or text starting with HIERARCHY). `cycles > 1` repeats a looping clip (`loop_motion`)."""
    path = Path(path)
    if not path.exists():
        raise MotionError(f"{path}: no such file")
    if path.is_dir():
        raise MotionError(f"{path}: is a folder, not a motion file")
    with path.open("rb") as f:
        head = f.read(64).lstrip()
    if path.suffix.lower() == ".bvh" or head.startswith(b"HIERARCHY"):
        motion = load_bvh(path)
    elif path.suffix.lower() in (".txt", ".json") and head.startswith(b"{"):
        motion = load_deepmimic(path)
    else:
        raise MotionError(f"{path.name}: unknown motion format (expected DeepMimic JSON or BVH)")
    if cycles != 1:
        motion = loop_motion(motion, cycles)
    return motion
