"""Readers for the G1 Moves dataset (experientialtech, CC-BY-4.0): its retargeted CSV clips and its
training NPZ files.

CSV: no header, 60 fps, 36 columns per frame: root position (3, m, z up), root quaternion (4,
**x y z w**: converted here to w x y z), then the G1's 29 joint angles (rad) in `data.G1.joint_names`
order. The training NPZ holds the dataset's own FK of the same clip, one frame fewer (it drops the
CSV's last frame).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from legged_rl.errors import one_line
from legged_rl.motion.clip import QUAT_NORM_TOL, MotionClip, MotionError, from_joint_trajectory
from legged_rl.motion.data import G1, load_model

G1_CSV_FPS = 60.0
G1_CSV_COLUMNS = 36
G1_MOVES_LICENCE = "CC-BY-4.0"
G1_MOVES_ATTRIBUTION = (
    "G1 Moves: Motion Capture Dataset for the Unitree G1 Humanoid Robot, by Mitch Chaiet "
    "(experientialtech), 2026, https://github.com/experientialtech/g1-moves, licensed CC BY 4.0; "
    "captured with MOVIN TRACIN, retargeted with movin_sdk_python"
)
# The dataset card names one performer per clip-name prefix.
G1_MOVES_PERFORMERS = {"B_": "Mitch Chaiet", "J_": "Jasmine Coro", "M_": "Mike Gassaway"}


def g1_moves_header(path: Path, made_by: str) -> dict[str, Any]:
    """Provenance of a clip made from a G1 Moves file."""
    header: dict[str, Any] = {
        "source": path.name,
        "dataset": "G1 Moves (experientialtech)",
        "licence": G1_MOVES_LICENCE,
        "attribution": G1_MOVES_ATTRIBUTION,
        "made_by": made_by,
        "robot_model": G1.model,
    }
    performer = next((who for pre, who in G1_MOVES_PERFORMERS.items() if path.name.startswith(pre)), None)
    if performer:
        header["performer"] = performer
    return header


def read_g1_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The raw arrays of a G1 CSV: root_pos (T, 3), root_quat (T, 4) **w x y z** (normalised), and
    joint_pos (T, 29). Malformed content raises a one-line `MotionError` naming the line."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise MotionError(f"{path}: cannot read ({err})") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != G1_CSV_COLUMNS:
            raise MotionError(f"{path}: line {lineno}: expected {G1_CSV_COLUMNS} columns, got {len(cells)}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise MotionError(f"{path}: line {lineno}: not a number: {bad.strip()[:40]!r}") from None
    if not rows:
        raise MotionError(f"{path}: no frames")
    values = np.asarray(rows)
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        line = _line_of_row(text, int(np.argmin(finite)))
        raise MotionError(f"{path}: line {line}: NaN or inf value")
    quat_xyzw = values[:, 3:7]
    norm = np.linalg.norm(quat_xyzw, axis=1)
    bad = np.abs(norm - 1.0) > QUAT_NORM_TOL
    if bad.any():
        row = int(np.argmax(bad))
        raise MotionError(
            f"{path}: line {_line_of_row(text, row)}: root quaternion is not unit "
            f"(norm {norm[row]:.4g}, tolerance {QUAT_NORM_TOL})"
        )
    root_quat = quat_xyzw[:, [3, 0, 1, 2]] / norm[:, None]
    return values[:, 0:3], root_quat, values[:, 7:]


def load_g1_csv(path: str | Path, model: mujoco.MjModel | None = None) -> MotionClip:
    """A G1 Moves CSV as a full `MotionClip` (velocities and FK on Menagerie's G1 unless `model`)."""
    path = Path(path)
    root_pos, root_quat, joint_pos = read_g1_csv(path)
    header = g1_moves_header(path, "legged_rl g1_csv reader")
    try:
        return from_joint_trajectory(
            model if model is not None else load_model(G1.model),
            G1_CSV_FPS,
            root_pos,
            root_quat,
            joint_pos,
            G1.joint_names,
            header,
        )
    except MotionError as err:
        raise MotionError(f"{path}: {err}") from None


def load_g1_npz(path: str | Path, model: mujoco.MjModel | None = None) -> MotionClip:
    """A G1 Moves training NPZ (fps, joint_pos, joint_vel, body_pos_w, body_quat_w (w first),
    body_lin_vel_w, body_ang_vel_w, for the 30 bodies of the G1 model) as a `MotionClip`, keeping the
    dataset's own FK and velocities. Body 0 is the pelvis: its state is the root's."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: np.asarray(npz[k], dtype=np.float64) for k in npz.files}
    except Exception as err:
        raise MotionError(f"{path}: not a readable NPZ ({one_line(err)})") from None
    need = ("fps", "joint_pos", "joint_vel", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w")
    missing = [k for k in need if k not in arrays]
    if missing:
        raise MotionError(f"{path}: not a G1 Moves NPZ: missing {', '.join(missing)}")
    model = model if model is not None else load_model(G1.model)
    body_names = [model.body(i).name for i in range(1, model.nbody)]
    nb = arrays["body_pos_w"].shape[1] if arrays["body_pos_w"].ndim == 3 else -1
    if nb != len(body_names):
        raise MotionError(f"{path}: {nb} bodies, the G1 model has {len(body_names)}")
    if arrays["joint_pos"].ndim != 2 or arrays["joint_pos"].shape[1] != len(G1.joint_names):
        raise MotionError(f"{path}: joint_pos has shape {arrays['joint_pos'].shape}, expected (T, 29)")
    body_quat = arrays["body_quat_w"]
    body_quat = body_quat / np.linalg.norm(body_quat, axis=-1, keepdims=True).clip(1e-9)
    try:
        return MotionClip(
            fps=float(arrays["fps"].reshape(-1)[0]),
            joint_names=list(G1.joint_names),
            root_pos=arrays["body_pos_w"][:, 0],
            root_quat=body_quat[:, 0],
            joint_pos=arrays["joint_pos"],
            root_lin_vel=arrays["body_lin_vel_w"][:, 0],
            root_ang_vel=arrays["body_ang_vel_w"][:, 0],
            joint_vel=arrays["joint_vel"],
            body_names=body_names,
            body_pos=arrays["body_pos_w"],
            body_quat=body_quat,
            body_lin_vel=arrays["body_lin_vel_w"],
            body_ang_vel=arrays["body_ang_vel_w"],
            header=g1_moves_header(path, "G1 Moves training NPZ (the dataset's own FK)"),
        )
    except MotionError as err:
        raise MotionError(f"{path}: {err}") from None


def _is_float(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _line_of_row(text: str, row: int) -> int:
    """1-based line number of the `row`-th non-blank line."""
    seen = -1
    for lineno, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            seen += 1
            if seen == row:
                return lineno
    return row + 1
