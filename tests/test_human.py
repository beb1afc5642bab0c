"""Human mocap readers: FK on hand-computed synthetic files (run everywhere), then the real DeepMimic
and CMU files of the motion data folder (skipped where it is absent)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from legged_rl.motion.clip import MotionError
from legged_rl.motion.data import motion_data_dir
from legged_rl.motion.human import load_human, loop_motion, parse_bvh

DATA = motion_data_dir()
needs_data = pytest.mark.skipif(
    DATA is None or not (DATA / "human").is_dir(),
    reason="no motion data folder (set LEGGED_RL_MOTION_DIR or put shared/data/motions beside the repo)",
)

# --- synthetic BVH -------------------------------------------------------------------------------


def _chain_bvh(order: str, frame: str) -> str:
    """Root A (6 channels) -> B (3 rotation channels in `order`) -> C -> end site, each 1 unit up."""
    rot = " ".join(f"{a}rotation" for a in order)
    return f"""HIERARCHY
ROOT A
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT B
  {{
    OFFSET 0 1 0
    CHANNELS 3 {rot}
    JOINT C
    {{
      OFFSET 0 1 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {{
        OFFSET 0 1 0
      }}
    }}
  }}
}}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0 0 0 0 0
{frame}
"""


def _zup(p):
    """BVH's y-up (x left, z forward) to ours: (x, y, z) -> (z, x, y)."""
    return np.array([p[2], p[0], p[1]], dtype=float)


def test_bvh_chain_rest_and_rotation():
    # frame 1: root at (1, 2, 3), B turned 90 deg about z: the rest of the chain points along -x
    m = parse_bvh(_chain_bvh("ZYX", "1 2 3 0 0 0 90 0 0 0 0 0"))
    assert m.names == ["A", "B", "C", "C_end"] and m.parents == [-1, 0, 1, 2]
    assert m.fps == 2.0 and m.positions.shape == (2, 4, 3)
    rest = [(1, 2, 3), (1, 3, 3), (1, 4, 3), (1, 5, 3)]
    turned = [(1, 2, 3), (1, 3, 3), (0, 3, 3), (-1, 3, 3)]
    np.testing.assert_allclose(m.positions[0], [_zup(p) for p in rest], atol=1e-12)
    np.testing.assert_allclose(m.positions[1], [_zup(p) for p in turned], atol=1e-12)
    np.testing.assert_allclose(m.rotations[0], np.tile([1.0, 0, 0, 0], (4, 1)), atol=1e-12)


def test_bvh_channel_order_is_honoured():
    # the same two angles (z 90, x 90) in two orders: Rz @ Rx sends +y to +z, Rx @ Rz sends it to -x
    zx = parse_bvh(_chain_bvh("ZXY", "0 0 0 0 0 0 90 90 0 0 0 0"))  # values: z=90, x=90, y=0
    xz = parse_bvh(_chain_bvh("XZY", "0 0 0 0 0 0 90 90 0 0 0 0"))  # values: x=90, z=90, y=0
    b = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(zx.positions[1, 2], _zup(b + [0, 0, 1]), atol=1e-12)
    np.testing.assert_allclose(xz.positions[1, 2], _zup(b + [-1, 0, 0]), atol=1e-12)


def test_bvh_scale_and_z_up():
    m = parse_bvh(_chain_bvh("ZYX", "0 0 0 0 0 0 0 0 0 0 0 0"), metres_per_unit=0.1)
    np.testing.assert_allclose(m.positions[1, -1], [0, 0, 0.3], atol=1e-12)  # end site straight up
    assert m.height_m == pytest.approx(0.3)  # no "head": highest point minus lowest


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (_chain_bvh("ZYX", "0 0 0 0 0 0 nan 0 0 0 0 0"), "NaN"),
        (_chain_bvh("ZYX", "0 0 0 0 0 0 0 0 0"), "motion values, expected 2 frames x 12 channels"),
        ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n", "no MOTION"),
        (_chain_bvh("ZYW", "0 0 0 0 0 0 0 0 0 0 0 0"), "unknown channel 'Wrotation'"),
        ("BVH 1 2 3", "not a BVH file"),
    ],
)
def test_bvh_malformed(text, message):
    with pytest.raises(MotionError, match=message):
        parse_bvh(text, "bad.bvh")


# --- synthetic DeepMimic ---------------------------------------------------------------------------


def _dm_joint(jid, name, kind, parent, attach):
    x, y, z = attach
    return {"ID": jid, "Name": name, "Type": kind, "Parent": parent, "AttachX": x, "AttachY": y, "AttachZ": z}


def _dm_files(tmp_path, frames, loop="wrap"):
    """A 4-joint leg (root, spherical hip 0.1 to the right, revolute knee 0.4 down, spherical ankle
    0.4 down) as humanoid3d.txt, and a motion driving it."""
    joints = [
        _dm_joint(0, "root", "none", -1, (0, 0, 0)),
        _dm_joint(1, "hip", "spherical", 0, (0, 0, 0.1)),
        _dm_joint(2, "knee", "revolute", 1, (0, -0.4, 0)),
        _dm_joint(3, "ankle", "spherical", 2, (0, -0.4, 0)),
    ]
    (tmp_path / "humanoid3d.txt").write_text(json.dumps({"Skeleton": {"Joints": joints}, "BodyDefs": []}))
    path = tmp_path / "leg.txt"
    path.write_text(json.dumps({"Loop": loop, "Frames": frames}))
    return path


def _dm_frame(dt, root, knee, root_quat=(1, 0, 0, 0)):
    return [dt, *root, *root_quat, 1, 0, 0, 0, knee, 1, 0, 0, 0]


def test_deepmimic_fk_by_hand(tmp_path):
    path = _dm_files(tmp_path, [_dm_frame(0.1, (0, 0.9, 0), 0.0), _dm_frame(0.0, (0, 0.9, 0), -np.pi / 2)])
    m = load_human(path)
    assert (
        m.fps == 10.0 and m.names == ["root", "hip", "knee", "ankle"] and m.skeleton == "deepmimic_humanoid3d"
    )
    # y-up (x fwd, z right) -> z-up (x fwd, y left): (x, y, z) -> (x, -z, y)
    np.testing.assert_allclose(
        m.positions[0], [[0, 0, 0.9], [0, -0.1, 0.9], [0, -0.1, 0.5], [0, -0.1, 0.1]], atol=1e-12
    )
    # knee at -90 deg about its z axis: the shin swings backwards (-x)
    np.testing.assert_allclose(m.positions[1, 3], [-0.4, -0.1, 0.5], atol=1e-12)
    assert m.loop and m.licence.startswith("unknown")


def test_deepmimic_malformed(tmp_path):
    with pytest.raises(MotionError, match="frames have 14 values, expected 17"):
        load_human(_dm_files(tmp_path, [_dm_frame(0.1, (0, 0.9, 0), 0.0)[:-3]]))
    with pytest.raises(MotionError, match="NaN"):
        load_human(_dm_files(tmp_path, [_dm_frame(0.1, (0, float("nan"), 0), 0.0)]))
    with pytest.raises(MotionError, match="frame times"):
        load_human(
            _dm_files(
                tmp_path,
                [
                    _dm_frame(0.1, (0, 0.9, 0), 0),
                    _dm_frame(0.2, (0, 0.9, 0), 0),
                    _dm_frame(0, (0, 0.9, 0), 0),
                ],
            )
        )
    (tmp_path / "humanoid3d.txt").unlink()
    with pytest.raises(MotionError, match="skeleton not found"):
        load_human(tmp_path / "leg.txt")


def test_deepmimic_frame_held_twice_as_long_is_respaced(tmp_path):
    # DeepMimic's roll holds one frame for two steps: the player shows it that long, so the loader
    # puts the motion on a uniform grid instead of refusing it (an uneven 1.3x step is still refused).
    times = [0.1, 0.2, 0.1, 0.0]
    xs = [0.0, 0.1, 0.3, 0.4]
    m = load_human(
        _dm_files(tmp_path, [_dm_frame(dt, (x, 0.9, 0), 0.0) for dt, x in zip(times, xs, strict=True)])
    )
    assert m.fps == 10.0 and m.num_frames == 5
    np.testing.assert_allclose(m.positions[:, 0, 0], [0.0, 0.1, 0.2, 0.3, 0.4], atol=1e-12)
    with pytest.raises(MotionError, match="frame times"):
        load_human(_dm_files(tmp_path, [_dm_frame(dt, (0, 0.9, 0), 0.0) for dt in (0.1, 0.13, 0.1, 0.0)]))


def test_unknown_format(tmp_path):
    bad = tmp_path / "clip.csv"
    bad.write_text("1,2,3\n")
    with pytest.raises(MotionError, match="unknown motion format"):
        load_human(bad)
    with pytest.raises(MotionError, match="no such file"):
        load_human(tmp_path / "missing.bvh")


def test_loop_motion_accumulates_root_travel(tmp_path):
    frames = [_dm_frame(0.1 if i < 4 else 0.0, (0.25 * i, 0.9, 0), 0.0) for i in range(5)]
    m = load_human(_dm_files(tmp_path, frames), cycles=3)
    assert m.num_frames == 3 * 4 + 1 and m.meta["cycles"] == 3
    np.testing.assert_allclose(m.positions[:, 0, 0], 0.25 * np.arange(13), atol=1e-12)
    with pytest.raises(MotionError, match="cycles"):
        loop_motion(m, 0)


def test_loop_motion_turns_with_the_heading(tmp_path):
    # one cycle walks 1 m forward while turning 90 deg left: 4 cycles close a square
    half = np.sqrt(0.5)
    frames = [
        _dm_frame(0.1, (0, 0.9, 0), 0.0),
        _dm_frame(0.0, (1, 0.9, 0), 0.0, root_quat=(half, 0, half, 0)),
    ]
    m = load_human(_dm_files(tmp_path, frames), cycles=4)
    np.testing.assert_allclose(m.positions[:, 0, :2], [[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], atol=1e-9)


# --- the real files --------------------------------------------------------------------------------


def _bone_lengths(m):
    child = np.arange(1, len(m.names))
    parent = np.asarray(m.parents[1:])
    return np.linalg.norm(m.positions[:, child] - m.positions[:, parent], axis=-1)


@needs_data
@pytest.mark.parametrize("name", ["walk", "run", "spinkick", "cartwheel"])
def test_deepmimic_real(name):
    m = load_human(DATA / "human" / "deepmimic" / f"humanoid3d_{name}.txt")
    lengths = _bone_lengths(m)
    assert np.ptp(lengths, axis=0).max() < 1e-9  # FK: rigid bones
    assert 1.6 <= m.height_m <= 1.8
    assert m.licence == "MIT" and "Peng" in m.attribution and m.loop
    head, feet = m.index("head"), [m.index("left_ankle"), m.index("right_ankle")]
    assert m.positions[0, head, 2] > m.positions[0, feet, 2].min() + 1.0  # z is up
    assert m.positions[:, feet, 2].min() > -0.02  # feet on or above the floor


@needs_data
def test_deepmimic_walk_goes_forward_with_left_on_the_left():
    m = load_human(DATA / "human" / "deepmimic" / "humanoid3d_walk.txt")
    travel = m.positions[-1, 0] - m.positions[0, 0]
    assert travel[0] > 1.0 and abs(travel[1]) < 0.05  # +x forward
    left, right = m.positions[:, m.index("left_hip")], m.positions[:, m.index("right_hip")]
    assert np.all(left[:, 1] > right[:, 1])  # +y is left
    assert m.fps == 30.0 and m.duration_s == pytest.approx(38 / 30)


@needs_data
def test_cmu_bvh_131_01():
    m = load_human(DATA / "human" / "cmu_bvh" / "131_01.bvh")
    assert m.num_frames == 994 and m.fps == 120.0 and m.skeleton == "cmu"
    assert "CMU" in m.licence and "bvh11" in m.attribution
    assert np.ptp(_bone_lengths(m), axis=0).max() < 1e-9
    thigh = np.linalg.norm(m.positions[0, m.index("LeftKnee")] - m.positions[0, m.index("LeftHip")])
    assert 0.35 < thigh < 0.45  # ~7.3 CMU units
    assert 1.3 < m.height_m < 1.9
    head, toes = m.index("Head_end"), [m.index("LeftToe_end"), m.index("RightToe_end")]
    assert m.positions[0, head, 2] > m.positions[0, toes, 2].max() + 1.0
    hips = m.positions[:, m.index("LeftHip")] - m.positions[:, m.index("RightHip")]
    # left hip on the left of the pelvis frame: its local +y
    from legged_rl.terms.quat import rotate

    root = m.rotations[:, 0] * np.array([1.0, -1, -1, -1])
    assert np.all(rotate(root, hips)[:, 1] > 0.1)
