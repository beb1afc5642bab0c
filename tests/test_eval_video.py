"""The eval video: HUD drawing, the render-only textured floor, real-time frame timing, and that
filming changes nothing the evaluation measures."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from legged_rl.eval import hud, video
from legged_rl.eval.sim2sim import EvalSettings, Sim2Sim, evaluate
from legged_rl.sim.model import REPO_ROOT
from legged_rl.terms.quat import yaw_angle

SHIPPED = REPO_ROOT / "assets/policies/velocity_flat_quadruped/policy.onnx"


def _pixels_of(frame: np.ndarray, color) -> np.ndarray:
    return np.all(frame == np.array(color, dtype=frame.dtype), axis=-1)


def test_text_lights_only_its_glyph_pixels() -> None:
    frame = np.zeros((20, 20, 3), np.uint8)
    hud.draw_text(frame, "1", 2, 3, color=(255, 0, 0), scale=1)
    lit = _pixels_of(frame, (255, 0, 0))
    assert np.array_equal(lit[3:10, 2:7], hud.FONT["1"])
    assert lit.sum() == hud.FONT["1"].sum()
    with pytest.raises(ValueError, match="no glyph"):
        hud.draw_text(frame, "Q", 0, 0)


def test_text_off_the_frame_is_clipped() -> None:
    frame = np.zeros((10, 10, 3), np.uint8)
    hud.draw_text(frame, "88", 6, 6, scale=2)  # mostly outside: must not raise
    assert _pixels_of(frame, hud.WHITE).any()


def test_numbers_keep_their_sign_but_zero_has_none() -> None:
    assert [hud.signed(v) for v in (0.456, -1.2, -0.004, 0.0)] == ["+0.46", "-1.20", "+0.00", "+0.00"]


def test_gauge_puts_command_and_measured_where_their_values_are() -> None:
    frame = np.zeros((20, 101, 3), np.uint8)
    hud.draw_gauge(frame, 0, 0, 100, 14, command=1.0, measured=-0.5, limit=1.0)
    command_cols = np.flatnonzero(_pixels_of(frame, hud.COMMAND_COLOR).any(axis=0))
    measured_cols = np.flatnonzero(_pixels_of(frame, hud.MEASURED_COLOR).any(axis=0))
    assert 98 <= command_cols.mean() <= 100  # +limit: the right end
    assert measured_cols.min() == 25 and measured_cols.max() == 50  # from -0.5 to the centre
    frame[:] = 0
    hud.draw_gauge(frame, 0, 0, 100, 14, command=-5.0, measured=0.0, limit=1.0)  # clipped
    assert np.flatnonzero(_pixels_of(frame, hud.COMMAND_COLOR).any(axis=0)).min() == 0


def test_velocity_hud_prints_command_and_measured() -> None:
    frame = np.full((480, 640, 3), 200, np.uint8)
    hud.draw_velocity_hud(frame, 3.5, np.array([0.5, 0.0, -0.3]), np.array([0.4, 0.1, -0.2]), np.ones(3))
    assert _pixels_of(frame, hud.COMMAND_COLOR).sum() > 100
    assert _pixels_of(frame, hud.MEASURED_COLOR).sum() > 100
    assert (frame[8:100, 8:300] < 200).mean() > 0.5  # the shaded panel behind the text
    assert np.all(frame[300:, :] == 200)  # the robot's part of the frame is untouched


def test_render_model_has_the_checker_floor_and_physics_keeps_its_own() -> None:
    robot = Sim2Sim(SHIPPED).robot
    physics_before = (robot.model.geom_matid.copy(), robot.model.geom_rgba.copy(), robot.model.ntex)
    model = video.render_model(robot, video.VideoLook())
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    material = model.geom_matid[floor]
    assert material >= 0 and model.mat_texid[material, mujoco.mjtTextureRole.mjTEXROLE_RGB] >= 0
    assert (model.nq, model.nbody, model.ngeom) == (robot.model.nq, robot.model.nbody, robot.model.ngeom)
    assert robot.model.geom_matid[floor] == -1
    after = (robot.model.geom_matid, robot.model.geom_rgba, robot.model.ntex)
    assert all(np.array_equal(a, b) for a, b in zip(physics_before, after, strict=True))


def test_follow_camera_trails_the_target_and_turns_the_short_way() -> None:
    camera = video.FollowCamera(video.VideoLook(), frame_dt_s=1 / 30)
    camera.follow(np.zeros(3), 0.5, heading=np.pi - 0.1)
    cam = camera.follow(np.array([1.0, 0.0, 0.0]), 0.5, heading=-np.pi + 0.1)
    assert 0.0 < cam.lookat[0] < 0.5  # moved toward the target, smoothly
    assert camera.heading > np.pi - 0.1  # crossed ±pi forward instead of swinging back round
    # The heading it follows is the base's yaw (a w x y z quaternion about z by 0.6 rad).
    assert float(yaw_angle(np.array([np.cos(0.3), 0.0, 0.0, np.sin(0.3)]))) == pytest.approx(0.6)


def _report_without_video_fields(out: Path) -> dict:
    report = json.loads((out / "report.json").read_text())
    return {k: v for k, v in report.items() if k not in ("video", "video_note", "rollout_mcap")}


def test_filming_changes_neither_report_nor_mcap(tmp_path: Path) -> None:
    settings = dict(seed=3, episodes=1, duration_s=1.0)
    evaluate(SHIPPED, tmp_path / "plain", settings=EvalSettings(**settings, video=False))
    filmed = evaluate(SHIPPED, tmp_path / "filmed", settings=EvalSettings(**settings, video=True))
    assert _report_without_video_fields(tmp_path / "plain") == _report_without_video_fields(
        tmp_path / "filmed"
    )
    plain_mcap = (tmp_path / "plain" / "rollout.mcap").read_bytes()
    assert plain_mcap == (tmp_path / "filmed" / "rollout.mcap").read_bytes()
    if filmed["video"] is None:
        pytest.skip(f"no video on this machine: {filmed['video_note']}")
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(tmp_path / "filmed" / "video.mp4"))
    meta = next(reader)
    frames = sum(1 for _ in reader)
    assert tuple(meta["size"]) == (640, 480) and meta["fps"] == 30
    assert frames == 31  # 0 s to 1 s at 30 fps: real time, although control runs at 50 Hz


def test_without_gl_the_eval_runs_and_says_why(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def no_gl(*args, **kwargs):
        raise RuntimeError("an OpenGL platform library has not been loaded\nmore detail")

    monkeypatch.setattr(video.mujoco, "Renderer", no_gl)
    report = evaluate(SHIPPED, tmp_path, settings=EvalSettings(seed=0, episodes=1, duration_s=0.2))
    assert report["video"] is None and not (tmp_path / "video.mp4").exists()
    assert (
        report["video_note"]
        == "offscreen rendering unavailable: an OpenGL platform library has not been loaded"
    )
    assert (tmp_path / "report.json").is_file() and (tmp_path / "rollout.mcap").is_file()
