"""The rollout MCAP's `/tf` channel: Foxglove FrameTransforms in JSON, one transform per body."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
from mcap.reader import make_reader

from legged_rl.eval import foxglove
from legged_rl.eval.sim2sim import EvalSettings, Sim2Sim, evaluate
from legged_rl.logging.mcap_log import McapLog, read_topic
from legged_rl.sim.model import REPO_ROOT

SHIPPED = REPO_ROOT / "assets/policies/velocity_flat_quadruped/policy.onnx"


def _channel_and_schema(path: Path, topic: str):
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    channel = next(c for c in summary.channels.values() if c.topic == topic)
    return channel, summary.schemas[channel.schema_id], summary


def _walk(robot, steps: int) -> None:
    robot.reset()
    for _ in range(steps):
        robot.step(np.zeros(robot.contract.num_actions))


def test_tf_channel_is_foxglove_frame_transforms_in_json(tmp_path: Path) -> None:
    robot = Sim2Sim(SHIPPED).robot
    _walk(robot, 5)
    with McapLog(tmp_path / "tf.mcap") as log:
        foxglove.log_body_frames(log, robot.model, robot.data.qpos, 1_500_000_000)
    channel, schema, _ = _channel_and_schema(tmp_path / "tf.mcap", "/tf")
    assert channel.message_encoding == "json"
    assert (schema.name, schema.encoding) == ("foxglove.FrameTransforms", "jsonschema")
    items = json.loads(schema.data)["properties"]["transforms"]["items"]
    assert set(items["properties"]) == {
        "timestamp",
        "parent_frame_id",
        "child_frame_id",
        "translation",
        "rotation",
    }
    assert set(items["properties"]["rotation"]["properties"]) == set("xyzw")


def test_transforms_match_mujoco_body_poses(tmp_path: Path) -> None:
    robot = Sim2Sim(SHIPPED).robot
    _walk(robot, 7)  # mid-stride, every body off its rest pose
    with McapLog(tmp_path / "tf.mcap") as log:
        foxglove.log_body_frames(log, robot.model, robot.data.qpos, 2_250_000_000)
    (message,) = read_topic(tmp_path / "tf.mcap", "/tf")
    m = robot.model
    truth = mujoco.MjData(m)
    truth.qpos[:] = robot.data.qpos
    mujoco.mj_forward(m, truth)
    transforms = message["transforms"]
    assert len(transforms) == m.nbody - 1
    for body, tf in enumerate(transforms, start=1):
        assert tf["child_frame_id"] == mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body)
        assert tf["parent_frame_id"] == "world"
        assert tf["timestamp"] == {"sec": 2, "nsec": 250_000_000}
        t, q = tf["translation"], tf["rotation"]
        np.testing.assert_allclose([t["x"], t["y"], t["z"]], truth.xpos[body], atol=1e-12)
        # MuJoCo's (w, x, y, z) becomes Foxglove's (x, y, z, w).
        np.testing.assert_allclose([q["w"], q["x"], q["y"], q["z"]], truth.xquat[body], atol=1e-12)
    assert not np.allclose(truth.xquat[2], [1.0, 0.0, 0.0, 0.0])  # a real rotation was compared


def test_unnamed_bodies_get_a_frame_id() -> None:
    spec = mujoco.MjSpec()
    spec.worldbody.add_body(name="base").add_body()
    assert foxglove.body_frame_ids(spec.compile()) == ["base", "body2"]


def test_rollout_mcap_has_one_frame_transforms_per_step(tmp_path: Path) -> None:
    evaluate(SHIPPED, tmp_path, settings=EvalSettings(seed=1, episodes=1, duration_s=0.3, video=False))
    mcap = tmp_path / "rollout.mcap"
    tf, base = read_topic(mcap, "/tf"), read_topic(mcap, "/base_pose")
    assert len(tf) == len(base) == 15
    assert {"/base_pose", "/joint_pos", "/command", "/action"} <= {
        c.topic for c in _channel_and_schema(mcap, "/tf")[2].channels.values()
    }
    for frames, pose in zip(tf, base, strict=True):  # the trunk (free joint) frame is the logged base pose
        trunk = next(t for t in frames["transforms"] if t["child_frame_id"] == "trunk")
        np.testing.assert_allclose([trunk["translation"][a] for a in "xyz"], pose["pos"], atol=1e-12)
        np.testing.assert_allclose([trunk["rotation"][a] for a in "wxyz"], pose["quat"], atol=1e-12)
