"""Locking held joints: the welded model keeps the held pose exactly and sheds their dofs."""

import mujoco
import numpy as np
from conftest import small_config

from legged_rl.envs.legged_env import prepare_robot_model
from legged_rl.sim.model import home_qpos


def _at_home(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(model)
    mujoco.mj_forward(model, data)
    return data


def test_locked_g1_keeps_every_body_where_the_held_pose_puts_it():
    cfg = small_config("task=velocity_flat_g1_legs", "robot.lock_held_joints=false")
    held_model, _, held = prepare_robot_model(cfg.robot, [])
    cfg.robot.lock_held_joints = True
    locked_model, joints, locked_held = prepare_robot_model(cfg.robot, [])

    assert locked_held == held and len(held.names) == 17
    assert held_model.nv - locked_model.nv == 17
    assert locked_model.nu == len(cfg.robot.joint_names) == len(joints.actuator_ids)
    # The home keyframe puts the arms away from their zero angle (elbows at 1.28 rad): a lock that
    # ignored the angle would move the hands by tens of centimetres.
    assert max(abs(a) for a in held.target_pos) > 1.0
    a, b = _at_home(held_model), _at_home(locked_model)
    for body in range(held_model.nbody):
        name = mujoco.mj_id2name(held_model, mujoco.mjtObj.mjOBJ_BODY, body)
        other = mujoco.mj_name2id(locked_model, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(b.xpos[other], a.xpos[body], atol=1e-9, err_msg=name)
        np.testing.assert_allclose(np.abs(b.xquat[other] @ a.xquat[body]), 1.0, atol=1e-9, err_msg=name)
    assert abs(locked_model.body_subtreemass[1] - held_model.body_subtreemass[1]) < 1e-9


def test_held_joint_gains_reach_the_model_and_the_contract():
    cfg = small_config("task=velocity_flat_g1_legs", "robot.lock_held_joints=false")
    assert (cfg.robot.held_joint_kp, cfg.robot.held_joint_kd) == (500.0, 10.0)
    model, _, held = prepare_robot_model(cfg.robot, [])
    assert set(held.kp) == {500.0} and set(held.kd) == {10.0}
    elbow = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "left_elbow_joint")
    assert model.actuator_gainprm[elbow, 0] == 500.0 and model.actuator_biasprm[elbow, 2] == -10.0
    cfg.robot.held_joint_kp = 0.0  # the scene's own servos: kp 75 at the elbow, 2 at the wrists
    _, _, scene_held = prepare_robot_model(cfg.robot, [])
    assert scene_held.kp[scene_held.names.index("left_elbow_joint")] == 75.0
    assert min(scene_held.kp) == 2.0
