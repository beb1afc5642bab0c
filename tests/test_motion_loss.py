"""Why a tracker lost its clip (`legged_rl/eval/motion_loss.py`), on hand-made G1 references: a joint
past its range, a knee on the floor, and neither (a fall or an end effector's drift)."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from legged_rl.compose import compose_config
from legged_rl.eval.motion_loss import LossExplainer
from legged_rl.motion.data import load_model, robot_spec
from legged_rl.sim.model import map_joints

DT = 0.02
FRAMES = 200


@pytest.fixture(scope="module")
def g1():
    cfg = compose_config(["task=tracking_g1", "task.motion.clip=unused"])
    spec = robot_spec("g1")
    model = load_model(spec.scene)
    names = list(cfg.robot.joint_names)
    robot = SimpleNamespace(
        model=model,
        data=mujoco.MjData(model),
        root_qpos=0,
        joints=map_joints(model, names),
        contract=SimpleNamespace(joint_names=names, robot=spec.name),
    )
    return robot, names, np.array(cfg.robot.default_joint_pos)


def standing(home: np.ndarray, height: float = 0.79) -> SimpleNamespace:
    """The home pose held still for FRAMES control steps, pelvis at `height`."""
    return SimpleNamespace(
        root_pos=np.tile([0.0, 0.0, height], (FRAMES, 1)),
        root_quat=np.tile([1.0, 0.0, 0.0, 0.0], (FRAMES, 1)),
        joint_pos=np.tile(home, (FRAMES, 1)),
        num_frames=FRAMES,
    )


def test_a_feasible_reference_is_lost_to_a_fall_or_a_drift(g1) -> None:
    robot, _, home = g1
    explainer = LossExplainer(robot, standing(home), DT)
    fall = explainer.account(100, "anchor tilt")
    assert (fall["lost_at_s"], fall["lost_test"], fall["lost_cause"]) == (2.0, "anchor tilt", "fall")
    drift = explainer.account(100, "left_wrist_yaw_link height")
    assert drift["lost_cause"] == "drift" and "left_wrist_yaw_link" in drift["lost_detail"]


def test_a_joint_past_its_range_just_before_the_loss_is_the_cause(g1) -> None:
    robot, names, home = g1
    ref = standing(home)
    knee = names.index("left_knee_joint")
    hi = robot.model.jnt_range[
        mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_JOINT, "left_knee_joint"), 1
    ]
    ref.joint_pos[80, knee] = hi + 0.3  # 0.4 s before a loss at frame 100
    ref.joint_pos[10, names.index("right_knee_joint")] = hi + 0.5  # 1.8 s before: outside the look-back
    account = LossExplainer(robot, ref, DT).account(100, "anchor height")
    assert account["lost_cause"] == "joint range"
    assert account["lost_detail"].startswith("left_knee_joint 0.30 rad") and "1.6 s" in account["lost_detail"]
    # The same reference lost later, with the bad frame out of the window: no longer the cause.
    assert LossExplainer(robot, ref, DT).account(190, "anchor height")["lost_cause"] == "fall"


def test_a_body_other_than_the_feet_on_the_floor_is_a_ground_contact(g1) -> None:
    robot, _, home = g1
    ref = standing(home)
    ref.root_pos[95:, 2] = 0.35  # sunk to kneeling height: the shins and knees reach the floor
    account = LossExplainer(robot, ref, DT).account(100, "anchor height")
    assert account["lost_cause"] == "ground contact"
    body = account["lost_detail"].split(" rests ")[1].split(" on ")[0]
    assert body not in robot_spec("g1").foot_bodies and "1.9 s" in account["lost_detail"]
    # Standing, the feet touch the floor and nothing else does.
    assert LossExplainer(robot, standing(home), DT).account(100, "anchor height")["lost_cause"] == "fall"
