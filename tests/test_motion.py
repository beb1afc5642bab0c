"""Motion clips: format round trip, FK against the G1 Moves dataset's own FK, the CSV reader, finite
difference velocities, interpolation, resampling, checks, rendering and `legged-rl motion`."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import yaml

from legged_rl.cli import main
from legged_rl.config import REPO_ROOT
from legged_rl.motion import fk
from legged_rl.motion.checks import CheckThresholds, CollisionGeoms, validate_clip
from legged_rl.motion.clip import MotionClip, MotionError, from_joint_trajectory, load_clip
from legged_rl.motion.data import G1, MOTION_DIR_ENV, load_model, motion_data_dir, resolve_motion_path
from legged_rl.motion.g1_csv import load_g1_csv, load_g1_npz
from legged_rl.motion.lookup import MotionLookup, resample

FPS = 60.0
HEADER = {
    "source": "synthetic",
    "licence": "Apache-2.0",
    "attribution": "legged_rl tests",
    "made_by": "tests/test_motion.py",
    "robot_model": G1.model,
}
# The dataset's FK and ours run on the same Menagerie G1: what is left is the CSV's 6 decimals
# (measured max 1.6e-6 m on the two cross-check clips).
FK_POS_TOL_M = 1e-5


def _g1_moves() -> Path:
    root = motion_data_dir()
    if root is None or not (root / "g1" / "g1_moves").is_dir():
        pytest.skip(f"no G1 Moves data: set {MOTION_DIR_ENV} or put ../shared/data/motions beside the repo")
    return root / "g1" / "g1_moves"


@pytest.fixture(scope="module")
def model():
    return load_model(G1.model)


def _standing_root_z(model) -> float:
    """Pelvis height that puts the G1's lowest collision point (zero joint angles) on the floor."""
    n = len(G1.joint_names)
    states = fk.forward_kinematics(
        model, np.array([[0, 0, 1.0]]), np.array([[1.0, 0, 0, 0]]), np.zeros((1, n)), G1.joint_names
    )
    geoms = CollisionGeoms(model)
    cols = [states.names.index(b) for b in geoms.body_names]
    low, _ = geoms.lowest_points(states.pos[:, cols], states.quat[:, cols])
    return 1.0 - float(low.min())


def _sine_joints(t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Arm-only sinusoids (legs still): angles and their analytic derivative."""
    amp = np.zeros(n)
    amp[15:] = 0.3
    w = 2.0 * np.pi * 0.7
    phase = np.linspace(0.0, 1.0, n)
    return amp * np.sin(w * t[:, None] + phase), amp * w * np.cos(w * t[:, None] + phase)


@pytest.fixture(scope="module")
def standing(model) -> MotionClip:
    """The G1 standing on the floor, waving its arms for 1 s: a clip that passes every check."""
    t = np.arange(61) / FPS
    q, _ = _sine_joints(t, len(G1.joint_names))
    root = np.tile([0.0, 0.0, _standing_root_z(model)], (len(t), 1))
    quat = np.tile([1.0, 0, 0, 0], (len(t), 1))
    return from_joint_trajectory(model, FPS, root, quat, q, G1.joint_names, HEADER)


def _yaw_quat(theta: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(theta / 2), 0 * theta, 0 * theta, np.sin(theta / 2)], axis=-1)


# --- registry, format -------------------------------------------------------------------------------


def test_g1_registry_matches_config_and_model(model):
    cfg = yaml.safe_load((REPO_ROOT / "configs/robot/g1_feet.yaml").read_text())
    assert list(G1.joint_names) == cfg["joint_names"]
    assert [model.joint(i).name for i in range(1, model.njnt)] == list(G1.joint_names)
    bodies = fk.default_body_names(model)
    assert len(bodies) == 30
    assert (
        bodies[0] == "pelvis"
        and bodies[6] == "left_ankle_roll_link"
        and bodies[12] == "right_ankle_roll_link"
    )
    assert bodies[13:16] == ["waist_yaw_link", "waist_roll_link", "torso_link"]
    assert bodies[16].startswith("left_shoulder") and bodies[23].startswith("right_shoulder")


def test_npz_round_trip(standing, tmp_path):
    path = standing.save(tmp_path / "wave.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wave.npz"]  # no temporary file left
    back = MotionClip.load(path)
    for f in dataclasses.fields(MotionClip):
        a, b = getattr(standing, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name
    assert back.header["format_version"] == 1 and back.num_frames == 61
    assert back.duration_s == pytest.approx(1.0)
    with pytest.raises(ValueError):  # read-only arrays: a clip is frozen
        back.joint_pos[0, 0] = 1.0


def test_load_clip_rejects_bad_files(standing, tmp_path):
    good = standing.save(tmp_path / "good.npz")  # then broken by hand: the constructor refuses them
    arrays = dict(np.load(good))
    cases = {
        "quat": {**arrays, "root_quat": arrays["root_quat"] * 1.1},
        "fps": {**arrays, "fps": np.array(0.0)},
        "nan": {**arrays, "joint_pos": np.where(np.arange(29) == 3, np.nan, arrays["joint_pos"])},
        "shape": {**arrays, "joint_vel": arrays["joint_vel"][:, :5]},
        "noheader": {k: v for k, v in arrays.items() if k != "header"},
    }
    expected = {"quat": "unit quaternion", "fps": "fps", "nan": "NaN", "shape": "shape", "noheader": "header"}
    for name, content in cases.items():
        path = tmp_path / f"{name}.npz"
        np.savez(path, **content)
        with pytest.raises(MotionError, match=expected[name]) as err:
            load_clip(path)
        assert str(path) in str(err.value) and "\n" not in str(err.value)


# --- velocities --------------------------------------------------------------------------------------


def test_velocities_match_analytic_derivatives(model):
    dt = 1.0 / FPS
    t = np.arange(121) * dt
    q, dq = _sine_joints(t, 29)
    root = np.stack([0.5 * t, 0.1 * np.sin(t), 0.8 + 0.02 * np.cos(3 * t)], axis=1)
    droot = np.stack([0.5 + 0 * t, 0.1 * np.cos(t), -0.06 * np.sin(3 * t)], axis=1)
    yaw, dyaw = 0.4 * t + 0.3 * np.sin(2 * t), 0.4 + 0.6 * np.cos(2 * t)
    quat = _yaw_quat(yaw)
    quat[1::2] *= -1.0  # q and -q are one orientation: the velocity must not see the flips
    clip = from_joint_trajectory(model, FPS, root, quat, q, G1.joint_names, HEADER)
    inner = slice(1, -1)
    # central differences: error ~ f''' dt^2 / 6; one-sided ends: ~ f'' dt / 2
    np.testing.assert_allclose(clip.joint_vel[inner], dq[inner], atol=2e-3)
    np.testing.assert_allclose(clip.joint_vel, dq, atol=6e-2)  # a w^2 dt / 2 = 0.05
    np.testing.assert_allclose(clip.root_lin_vel[inner], droot[inner], atol=2e-4)
    np.testing.assert_allclose(clip.root_ang_vel[inner], np.stack([0 * t, 0 * t, dyaw], 1)[inner], atol=2e-3)
    # the pelvis is the root body; every body velocity is the rigid-body velocity of that state,
    # so it agrees with differencing the FK positions up to the same O(dt^2)
    np.testing.assert_allclose(clip.body_lin_vel[:, 0], clip.root_lin_vel, atol=1e-9)
    np.testing.assert_allclose(clip.body_ang_vel[:, 0], clip.root_ang_vel, atol=1e-9)
    fd = fk.finite_difference(clip.body_pos, dt)
    assert np.abs(fd[inner] - clip.body_lin_vel[inner]).max() < 2e-2


def test_angular_velocity_constant_rotation():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    omega, dt = 2.5, 0.02
    angles = omega * np.arange(10) * dt
    q = np.concatenate([np.cos(angles / 2)[:, None], np.sin(angles / 2)[:, None] * axis], axis=1)
    np.testing.assert_allclose(fk.angular_velocity(q, dt), np.tile(omega * axis, (10, 1)), atol=1e-9)


# --- the G1 Moves data -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["karate/M_ShortMove14", "bonus/B_HandsUp"])
def test_fk_matches_dataset_npz(name, model):
    root = _g1_moves()
    ours = load_g1_csv(root / f"{name}.csv", model)
    theirs = np.load(root / f"{name}.npz")
    n = theirs["joint_pos"].shape[0]
    assert n == ours.num_frames - 1
    # the dataset drops the CSV's last frame, not its first
    assert np.abs(theirs["joint_pos"] - ours.joint_pos[:-1]).max() < 1e-5
    assert np.abs(theirs["joint_pos"] - ours.joint_pos[1:]).max() > 1e-2
    pos_err = np.abs(ours.body_pos[:n] - theirs["body_pos_w"]).max()
    assert pos_err < FK_POS_TOL_M, pos_err
    their_quat = fk.quat_normalize(theirs["body_quat_w"].astype(np.float64))  # stored as float32
    turn = fk.quat_to_rotvec(fk.quat_mul(ours.body_quat[:n], fk.quat_conj(their_quat)))
    assert np.linalg.norm(turn, axis=-1).max() < 1e-4  # rad, up to sign; measured 1.1e-5
    # velocities: they differenced the truncated clip, so compare away from both ends
    inner = slice(1, n - 1)
    assert np.abs(ours.joint_vel[inner] - theirs["joint_vel"][inner]).max() < 1e-3
    assert np.abs(ours.body_lin_vel[inner] - theirs["body_lin_vel_w"][inner]).max() < 1e-3
    assert np.abs(ours.body_ang_vel[inner] - theirs["body_ang_vel_w"][inner]).max() < 1e-3


def test_csv_reader_on_real_clip(model):
    path = _g1_moves() / "karate" / "M_ShortMove14.csv"
    clip = load_g1_csv(path, model)
    raw = np.loadtxt(path, delimiter=",")
    assert clip.fps == 60 and clip.num_frames == raw.shape[0] == 393
    assert clip.joint_names == list(G1.joint_names)
    np.testing.assert_allclose(clip.root_quat, raw[:, [6, 3, 4, 5]], atol=1e-5)  # x y z w -> w x y z
    np.testing.assert_allclose(clip.body_pos[:, 0], raw[:, :3], atol=1e-12)
    h = clip.header
    assert h["licence"] == "CC-BY-4.0" and "G1 Moves" in h["attribution"] and h["source"] == path.name
    assert h["robot_model"] == G1.model and h["performer"] == "Mike Gassaway"
    npz = load_g1_npz(path.with_suffix(".npz"), model)
    assert npz.num_frames == 392 and npz.body_names == clip.body_names


def test_validate_real_clip_passes(model):
    clip = load_g1_csv(_g1_moves() / "karate" / "M_ShortMove14.csv", model)
    report = validate_clip(clip, model)
    assert report["passed"], report["failures"]
    assert report["joint_limits"]["max_violation_rad"] == 0.0
    # the dataset grounds the 5 mm foot spheres' centres at z = 0
    assert report["floor"]["min_height_m"] == pytest.approx(-0.005, abs=1e-3)
    assert report["floor"]["lowest_body"] in G1.foot_bodies
    assert 0.0 < report["foot_skate"]["mean_mps"] < CheckThresholds().max_mean_foot_skate_mps


# --- checks on synthetic clips -----------------------------------------------------------------------


def test_validate_synthetic(standing, model):
    good = validate_clip(standing, model)
    assert good["passed"], good["failures"]
    assert good["floor"]["min_height_m"] == pytest.approx(0.0, abs=1e-9)
    assert good["foot_skate"]["max_mps"] < 1e-9  # standing feet do not move
    assert all(f["stance_fraction"] == 1.0 for f in good["foot_skate"]["feet"].values())
    q = np.array(standing.joint_pos)
    knee = G1.joint_names.index("left_knee_joint")
    q[:, knee] = -0.3  # its range starts at -0.087 rad
    root = np.array(standing.root_pos) - [0.0, 0.0, 0.05]  # 5 cm into the floor
    bad = from_joint_trajectory(model, FPS, root, standing.root_quat, q, G1.joint_names, HEADER)
    report = validate_clip(bad, model)
    assert not report["passed"] and len(report["failures"]) == 2
    assert report["joint_limits"]["worst_joint"] == "left_knee_joint"
    assert report["joint_limits"]["max_violation_rad"] == pytest.approx(0.3 - 0.087267, abs=1e-6)
    assert report["floor"]["max_penetration_m"] == pytest.approx(0.05, abs=0.03)


# --- lookup and resample -----------------------------------------------------------------------------


def test_lookup_exact_at_frame_times(standing):
    lookup = MotionLookup(standing)
    times = np.arange(standing.num_frames) / standing.fps
    s = lookup.state(times)
    for name in ("root_pos", "root_quat", "joint_pos", "joint_vel", "body_pos", "body_quat", "body_ang_vel"):
        np.testing.assert_allclose(getattr(s, name), getattr(standing, name), atol=1e-12, err_msg=name)
    assert lookup.state(0.5).root_pos.shape == (3,)
    assert lookup.state(np.zeros((2, 3))).body_pos.shape == (2, 3, 30, 3)


def test_slerp_midpoint_by_hand():
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    q1 = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])  # 90 degrees about z
    half = np.array([np.cos(np.pi / 8), 0.0, 0.0, np.sin(np.pi / 8)])  # 45 degrees
    np.testing.assert_allclose(fk.slerp(q0, q1, 0.5), half, atol=1e-12)
    np.testing.assert_allclose(fk.slerp(q0, -q1, 0.5), half, atol=1e-12)  # shortest path
    np.testing.assert_allclose(fk.slerp(q0, q1, 0.0), q0, atol=1e-15)


def _walk(model) -> MotionClip:
    t = np.arange(31) / FPS  # 0.5 s, 0.2 m forward
    root = np.stack([0.4 * t, 0 * t, 0.75 + 0 * t], axis=1)
    quat = _yaw_quat(np.pi / 2 * t / t[-1])  # a quarter turn over the clip
    return from_joint_trajectory(model, FPS, root, quat, _sine_joints(t, 29)[0], G1.joint_names, HEADER)


def test_lookup_midpoint_clamp_and_loop(model):
    clip = _walk(model)
    half = 0.5 / FPS
    mid = MotionLookup(clip).state(10 / FPS + half)
    np.testing.assert_allclose(mid.root_pos, 0.5 * (clip.root_pos[10] + clip.root_pos[11]), atol=1e-12)
    np.testing.assert_allclose(
        mid.root_quat, fk.slerp(clip.root_quat[10], clip.root_quat[11], 0.5), atol=1e-12
    )
    expected_yaw = np.pi / 2 * (10.5 / 30)
    np.testing.assert_allclose(mid.root_quat, _yaw_quat(np.array(expected_yaw)), atol=1e-12)
    clamp = MotionLookup(clip, loop=False).state(np.array([-1.0, 99.0]))
    np.testing.assert_allclose(clamp.joint_pos[0], clip.joint_pos[0])
    np.testing.assert_allclose(clamp.joint_pos[1], clip.joint_pos[-1])
    looped = MotionLookup(clip, loop=True)
    period = clip.duration_s
    a, b = looped.state(0.1), looped.state(2 * period + 0.1)
    np.testing.assert_allclose(b.joint_pos, a.joint_pos, atol=1e-9)
    np.testing.assert_allclose(b.root_pos - a.root_pos, [0.4, 0.0, 0.0], atol=1e-9)  # two loops of 0.2 m
    np.testing.assert_allclose(b.body_pos - a.body_pos, np.tile([0.4, 0.0, 0.0], (30, 1)), atol=1e-9)
    np.testing.assert_allclose(looped.state(-0.1).root_pos, looped.state(period - 0.1).root_pos - [0.2, 0, 0])


def test_resample_to_control_rate(model):
    clip = _walk(model)
    slow = resample(clip, 50.0)
    assert slow.fps == 50.0 and slow.num_frames == 26 and slow.duration_s == pytest.approx(0.5)
    assert slow.header["resampled_from_fps"] == 60.0
    ref = MotionLookup(clip).state(np.arange(26) / 50.0)
    np.testing.assert_allclose(slow.body_quat, ref.body_quat)
    analytic = _sine_joints(np.arange(26) / 50.0, 29)[0]
    assert np.abs(slow.joint_pos - analytic).max() < 1e-3  # linear interpolation of a smooth curve


# --- data folder -------------------------------------------------------------------------------------


def test_motion_data_dir_env_override(tmp_path, monkeypatch):
    monkeypatch.setenv(MOTION_DIR_ENV, str(tmp_path))
    assert motion_data_dir() == tmp_path
    (tmp_path / "a.csv").write_text("")
    assert resolve_motion_path("a.csv") == tmp_path / "a.csv"
    with pytest.raises(MotionError, match="no such file"):
        resolve_motion_path("b.csv")


# --- the command line --------------------------------------------------------------------------------

_FRAME = [0.0, 0.0, 0.78, 0.0, 0.0, 0.0, 1.0] + [0.0] * 29


def _csv(path: Path, rows: list[list[float]]) -> Path:
    path.write_text("".join(",".join(f"{v:.6f}" for v in row) + "\n" for row in rows))
    return path


def _one_line_error(capsys, argv: list[str], *needles: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("legged-rl motion: error: "), err
    for needle in needles:
        assert needle in err, err
    return err


def test_cli_bad_input(tmp_path, capsys, standing):
    good = [list(_FRAME) for _ in range(3)]
    (tmp_path / "cols.csv").write_text("\n".join(",".join(["0"] * n) for n in (36, 35)) + "\n")
    _one_line_error(
        capsys, ["motion", "info", str(tmp_path / "cols.csv")], "expected 36 columns, got 35", "line 2"
    )
    nan = [list(r) for r in good]
    nan[1][10] = float("nan")
    _one_line_error(capsys, ["motion", "info", str(_csv(tmp_path / "nan.csv", nan))], "NaN", "line 2")
    quat = [list(r) for r in good]
    quat[2][6] = 0.5
    _one_line_error(capsys, ["motion", "validate", str(_csv(tmp_path / "q.csv", quat))], "not unit", "line 3")
    (tmp_path / "empty.csv").write_text("\n")
    _one_line_error(capsys, ["motion", "info", str(tmp_path / "empty.csv")], "no frames")
    (tmp_path / "word.csv").write_text(",".join(["0"] * 35 + ["abc"]) + "\n")
    _one_line_error(capsys, ["motion", "info", str(tmp_path / "word.csv")], "not a number", "abc")
    names = list(standing.joint_names)
    names[3] = "tail_joint"
    dataclasses.replace(standing, joint_names=names).save(tmp_path / "odd.npz")
    _one_line_error(
        capsys, ["motion", "info", str(tmp_path / "odd.npz")], "not in the robot model", "tail_joint"
    )
    _one_line_error(capsys, ["motion", "info", str(tmp_path / "missing.npz")], "no such file")
    (tmp_path / "clip.mov").write_text("")
    _one_line_error(capsys, ["motion", "info", str(tmp_path / "clip.mov")], "unknown motion file type")
    (tmp_path / "junk.npz").write_text("not a zip")
    _one_line_error(capsys, ["motion", "info", str(tmp_path / "junk.npz")], "not a readable NPZ")
    _one_line_error(
        capsys, ["motion", "validate", str(tmp_path / "odd.npz"), "--robot", "r2d2"], "unknown robot"
    )


def test_cli_info_csv(tmp_path, capsys):
    rows = [[0.01 * i] + _FRAME[1:] for i in range(11)]  # 10 cm forward in 10 frames
    assert main(["motion", "info", str(_csv(tmp_path / "walk.csv", rows))]) == 0
    out = capsys.readouterr().out
    assert "frames: 11, fps: 60, duration: 0.17 s" in out
    assert "root travel: 0.10 m start to end (xy), path 0.10 m" in out
    assert "joints (29): left_hip_pitch_joint" in out and "licence: CC-BY-4.0" in out


def test_cli_info_real_files(capsys):
    root = _g1_moves()
    for name in ("karate/M_ShortMove14.csv", "karate/M_ShortMove14.npz"):
        assert main(["motion", "info", str(root / name)]) == 0
        assert "duration: 6.5" in capsys.readouterr().out
    if importlib.util.find_spec("legged_rl.motion.human") is None:
        return  # the human readers land separately
    walk = root.parent.parent / "human" / "deepmimic" / "humanoid3d_walk.txt"
    assert main(["motion", "info", str(walk)]) == 0
    out = capsys.readouterr().out
    assert "skeleton (" in out and "root travel" in out


def test_cli_validate_exit_codes(tmp_path, capsys, standing, model):
    path = standing.save(tmp_path / "stand.npz")
    assert main(["motion", "validate", str(path), "--json", str(tmp_path / "report.json")]) == 0
    out = capsys.readouterr().out
    assert "\nPASS\n" in out and (tmp_path / "report.json").is_file()
    q = np.array(standing.joint_pos)
    q[:, G1.joint_names.index("left_elbow_joint")] = 2.5  # its range ends at 2.09 rad
    bad = from_joint_trajectory(model, FPS, standing.root_pos, standing.root_quat, q, G1.joint_names, HEADER)
    assert main(["motion", "validate", str(bad.save(tmp_path / "bad.npz"))]) == 1
    assert "FAIL: joint left_elbow_joint" in capsys.readouterr().out


def test_render(tmp_path, standing):
    from legged_rl.motion.render import RenderSettings, render_clip

    short = resample(standing, 5.0)  # 6 frames
    try:
        out = render_clip(short, load_model(G1.scene), tmp_path / "wave.mp4", RenderSettings(fps=5.0))
    except MotionError as err:
        if "unavailable" in str(err):
            pytest.skip(str(err))
        raise
    assert out.stat().st_size > 1000 and not list(tmp_path.glob(".*"))
