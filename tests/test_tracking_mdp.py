"""Tracking terms (tasks/tracking/mdp.py, and the registered reward and termination terms built on it)
and the armature PD rule, against hand-computed numbers."""

from __future__ import annotations

import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import torch

from tasks.tracking import mdp

F64 = torch.float64


def t(x) -> torch.Tensor:
    return torch.tensor(x, dtype=F64)


def axis_quat(axis, angle: float) -> torch.Tensor:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return t([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


def random_quats(n: int, seed: int = 0) -> torch.Tensor:
    q = torch.randn(n, 4, dtype=F64, generator=torch.Generator().manual_seed(seed))
    return q / q.norm(dim=-1, keepdim=True)


IDENTITY = t([1.0, 0.0, 0.0, 0.0])
YAW90 = axis_quat([0, 0, 1], math.pi / 2)


# ---- quaternion helpers, cross-checked against MuJoCo's own -------------------------------------


def test_quat_helpers_match_mujoco():
    a, b = random_quats(5, 1), random_quats(5, 2)
    v = torch.randn(5, 3, dtype=F64, generator=torch.Generator().manual_seed(3))
    prod, rot, mat = mdp.quat_mul(a, b), mdp.quat_rotate(a, v), mdp.quat_to_matrix(a)
    for i in range(5):
        want = np.zeros(4)
        mujoco.mju_mulQuat(want, a[i].numpy(), b[i].numpy())
        np.testing.assert_allclose(prod[i].numpy(), want, atol=1e-12)
        want = np.zeros(3)
        mujoco.mju_rotVecQuat(want, v[i].numpy(), a[i].numpy())
        np.testing.assert_allclose(rot[i].numpy(), want, atol=1e-12)
        want = np.zeros(9)
        mujoco.mju_quat2Mat(want, a[i].numpy())
        np.testing.assert_allclose(mat[i].numpy().reshape(-1), want, atol=1e-12)
    np.testing.assert_allclose(mdp.quat_rotate_inverse(a, rot).numpy(), v.numpy(), atol=1e-12)


def test_quat_error_angle_of_a_90_degree_yaw_is_pi_over_2():
    assert mdp.quat_error_angle(IDENTITY, YAW90).item() == pytest.approx(math.pi / 2, abs=1e-12)
    assert mdp.quat_error_angle(YAW90, IDENTITY).item() == pytest.approx(math.pi / 2, abs=1e-12)
    assert mdp.quat_error_angle(IDENTITY, axis_quat([1, 0, 0], math.pi)).item() == pytest.approx(math.pi)
    # q and -q are the same rotation.
    assert mdp.quat_error_angle(YAW90, -YAW90).item() == pytest.approx(0.0, abs=1e-12)


def test_axis_angle_log():
    np.testing.assert_allclose(mdp.quat_to_axis_angle(YAW90).numpy(), [0, 0, math.pi / 2], atol=1e-12)
    # The short way round: a 270° turn about +x is a 90° turn about -x.
    np.testing.assert_allclose(
        mdp.quat_to_axis_angle(axis_quat([1, 0, 0], 1.5 * math.pi)).numpy(), [-math.pi / 2, 0, 0], atol=1e-12
    )
    tiny = axis_quat([0, 1, 0], 1e-12)
    np.testing.assert_allclose(mdp.quat_to_axis_angle(tiny).numpy(), [0, 1e-12, 0], atol=1e-20)
    np.testing.assert_allclose(mdp.quat_to_axis_angle(IDENTITY).numpy(), [0, 0, 0])


def test_yaw_only_keeps_the_heading_of_a_tilted_body():
    tilted = mdp.quat_mul(YAW90, axis_quat([0, 1, 0], 0.4))  # pitch 0.4, then heading 90°
    np.testing.assert_allclose(mdp.yaw_only(tilted).numpy(), YAW90.numpy(), atol=1e-12)


# ---- relative body targets ------------------------------------------------------------------------


def _robot_bodies(n_env: int = 2, n_body: int = 4):
    g = torch.Generator().manual_seed(7)
    pos = torch.randn(n_env, n_body, 3, dtype=F64, generator=g)
    pos[..., 2] += 1.0
    quat = random_quats(n_env * n_body, 8).reshape(n_env, n_body, 4)
    return pos, quat  # body 0 is the anchor (tilted: a random orientation)


def test_a_shifted_and_yawed_reference_gives_the_robots_own_bodies():
    robot_pos, robot_quat = _robot_bodies()
    # The same motion, moved by (1, 0, 0) and turned 90° about z relative to the robot.
    turn = YAW90.expand_as(robot_quat)
    ref_pos = mdp.quat_rotate(turn, robot_pos) + t([1.0, 0.0, 0.0])
    ref_quat = mdp.quat_mul(turn, robot_quat)
    pos, quat = mdp.relative_body_targets(
        ref_pos[:, 0], ref_quat[:, 0], ref_pos, ref_quat, robot_pos[:, 0], robot_quat[:, 0]
    )
    np.testing.assert_allclose(pos.numpy(), robot_pos.numpy(), atol=1e-12)
    assert mdp.quat_error_angle(quat, robot_quat).abs().max().item() < 1e-7
    ones = torch.ones(robot_pos.shape[:2], dtype=F64)
    assert torch.allclose(mdp.body_pos_error_exp(pos, robot_pos), ones[:, 0])
    assert torch.allclose(mdp.body_ori_error_exp(quat, robot_quat), ones[:, 0])


def test_relative_targets_take_height_from_the_reference():
    robot_pos, robot_quat = _robot_bodies()
    ref_pos = robot_pos + t([0.3, -0.2, 0.1])  # the reference is 10 cm higher (and elsewhere in xy)
    pos, quat = mdp.relative_body_targets(
        ref_pos[:, 0], robot_quat[:, 0], ref_pos, robot_quat, robot_pos[:, 0], robot_quat[:, 0]
    )
    np.testing.assert_allclose(pos.numpy(), (robot_pos + t([0.0, 0.0, 0.1])).numpy(), atol=1e-12)
    np.testing.assert_allclose(quat.numpy(), robot_quat.numpy(), atol=1e-12)


# ---- rewards ---------------------------------------------------------------------------------------


def test_every_reward_is_one_at_zero_error():
    pos = t([[0.1, 0.2, 0.8]])
    quat = random_quats(1, 4)
    bodies = t([[[0.0, 0.1, 0.9], [0.2, -0.1, 0.3]]])
    body_quats = random_quats(2, 5).reshape(1, 2, 4)
    assert mdp.anchor_pos_error_exp(pos, pos).item() == 1.0
    assert mdp.anchor_ori_error_exp(quat, quat).item() == pytest.approx(1.0, abs=1e-15)
    assert mdp.body_pos_error_exp(bodies, bodies).item() == 1.0
    assert mdp.body_ori_error_exp(body_quats, body_quats).item() == pytest.approx(1.0, abs=1e-15)
    assert mdp.body_lin_vel_error_exp(bodies, bodies).item() == 1.0
    assert mdp.body_ang_vel_error_exp(bodies, bodies).item() == 1.0


def test_rewards_against_hand_numbers():
    zero3 = torch.zeros(1, 3, dtype=F64)
    # 0.1 m anchor offset, sigma 0.3: exp(-0.01 / 0.09) = 0.894839316814...
    assert mdp.anchor_pos_error_exp(t([[0.0, 0.1, 0.0]]), zero3).item() == pytest.approx(0.8948393168143698)
    # 90° anchor yaw error, sigma 0.4: exp(-(pi/2)^2 / 0.16) = 2.00739683e-7
    assert mdp.anchor_ori_error_exp(IDENTITY[None], YAW90[None]).item() == pytest.approx(
        2.0073968320415233e-07
    )
    # A custom sigma: 0.2 m, sigma 0.2 -> exp(-1).
    assert mdp.anchor_pos_error_exp(t([[0.2, 0.0, 0.0]]), zero3, sigma=0.2).item() == pytest.approx(
        math.exp(-1)
    )
    # Two bodies off by 0.1 m and 0.2 m: mean squared error (0.01 + 0.04) / 2 = 0.025, sigma 0.3.
    target = t([[[0.1, 0.0, 0.0], [0.0, 0.0, 0.2]]])
    assert mdp.body_pos_error_exp(target, torch.zeros(1, 2, 3, dtype=F64)).item() == pytest.approx(
        math.exp(-0.025 / 0.09)
    )
    # One body turned 90° about x, one exact: mean squared angle (pi/2)^2 / 2, sigma 0.4.
    quats = torch.stack([axis_quat([1, 0, 0], math.pi / 2), IDENTITY])[None]
    assert mdp.body_ori_error_exp(quats, IDENTITY.expand(1, 2, 4)).item() == pytest.approx(
        math.exp(-((math.pi / 2) ** 2) / 2 / 0.16)
    )
    # Linear velocity off by 1 m/s on the only body, sigma 1: exp(-1).
    assert mdp.body_lin_vel_error_exp(t([[[1.0, 0.0, 0.0]]]), torch.zeros(1, 1, 3, dtype=F64)).item() == (
        pytest.approx(math.exp(-1.0))
    )
    # Angular velocity off by 3.14 rad/s, sigma 3.14: exp(-1).
    assert mdp.body_ang_vel_error_exp(t([[[0.0, 0.0, 3.14]]]), torch.zeros(1, 1, 3, dtype=F64)).item() == (
        pytest.approx(math.exp(-1.0))
    )


# ---- terminations -----------------------------------------------------------------------------------

EPS = 1e-6


def test_anchor_height_termination_at_threshold():
    ref = t([[0.0, 0.0, 0.8], [0.0, 0.0, 0.8], [0.0, 0.0, 0.8], [5.0, 5.0, 0.8]])
    robot = t(
        [
            [0.0, 0.0, 0.8 - 0.25 + EPS],
            [0.0, 0.0, 0.8 - 0.25 - EPS],
            [0.0, 0.0, 0.8 + 0.25 + EPS],
            [0, 0, 0.8],
        ]
    )
    assert mdp.anchor_height_deviates(ref, robot).tolist() == [False, True, True, False]  # xy is ignored


def test_anchor_orientation_termination_at_threshold():
    # Upright reference (gravity z -1); robot tilted so that its gravity z is -(0.2 ± eps).
    just_inside = axis_quat([1, 0, 0], math.acos(0.2 + EPS))
    just_beyond = axis_quat([0, 1, 0], math.acos(0.2 - EPS))
    ref = IDENTITY.expand(4, 4)
    robot = torch.stack([just_inside, just_beyond, YAW90, axis_quat([0, 0, 1], math.pi)])
    assert mdp.anchor_ori_deviates(ref, robot).tolist() == [False, True, False, False]  # heading ignored
    assert mdp.projected_gravity_z(IDENTITY).item() == -1.0


def test_end_effector_height_termination_at_threshold():
    robot = torch.zeros(3, 4, 3, dtype=F64)
    target = robot.clone()
    target[0, 2, 2] = 0.25 - EPS
    target[1, 3, 2] = -(0.25 + EPS)  # one end-effector is enough
    target[2, :, :2] = 3.0  # xy is ignored
    assert mdp.end_effector_height_deviates(target, robot).tolist() == [False, True, False]


# ---- observations -----------------------------------------------------------------------------------


def test_body_observations_in_the_robot_anchor_frame():
    anchor_pos, anchor_quat = t([[0.0, 0.0, 1.0]]), YAW90[None]
    body_pos = t([[[0.0, 0.0, 1.0], [0.0, 0.5, 0.5]]])
    body_quat = torch.stack([YAW90, mdp.quat_mul(YAW90, axis_quat([1, 0, 0], math.pi / 2))])[None]
    pos = mdp.body_pos_in_robot_anchor_frame(anchor_pos, anchor_quat, body_pos)
    assert pos.shape == (1, 6)
    np.testing.assert_allclose(pos.numpy(), [[0, 0, 0, 0.5, 0, -0.5]], atol=1e-12)
    ori = mdp.body_ori_in_robot_anchor_frame(anchor_quat, body_quat)
    assert ori.shape == (1, 12)
    # Body 0 = the anchor: identity. Body 1: 90° about x, R = [[1, 0, 0], [0, 0, -1], [0, 1, 0]].
    np.testing.assert_allclose(ori.numpy(), [[1, 0, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1]], atol=1e-12)


# ---- the registered terms of tasks/tracking/rewards.py and terminations.py -------------------------
# Built through the registry as the env builds them, on a stand-in TrackingTask holding what they
# read: the reference (`commands`) and the robot's tracked bodies, anchor first.

HALF = math.sqrt(0.5)


def _tracker(ref_pos, ref_quat, pos, quat, **fields) -> SimpleNamespace:
    from tasks.tracking.tracking import TrackingTask

    task = SimpleNamespace(
        anchor_pos_sigma_m=0.3,
        anchor_ori_sigma_rad=0.4,
        body_pos_sigma_m=0.3,
        body_ori_sigma_rad=0.4,
        body_lin_vel_sigma=1.0,
        body_ang_vel_sigma=3.14,
        anchor_height_limit_m=0.25,
        anchor_gravity_limit=0.8,
        end_effector_height_limit_m=0.25,
    )
    ref_pos, ref_quat = t(ref_pos), t(ref_quat)
    commands = SimpleNamespace(
        kind="motion",
        ref_body_pos_w=ref_pos,
        ref_body_quat_w=ref_quat,
        ref_anchor_pos_w=ref_pos[:, 0],
        ref_anchor_quat_w=ref_quat[:, 0],
    )
    env = SimpleNamespace(task_cfg=task, commands=commands, body_pos_w=t(pos), body_quat_w=t(quat), **fields)
    env.num_envs = len(env.body_pos_w)
    env.body_targets = lambda: TrackingTask.body_targets(env)  # the task's own re-anchoring
    return env


def bind(name: str, env, **params):
    from legged_rl.terms.registry import REWARDS

    return REWARDS.terms[name].bind(env, params, f"task.rewards.{name}")


def bind_termination(name: str, env, **params):
    from legged_rl.terms.registry import TERMINATIONS

    return TERMINATIONS.terms[name].bind(env, params, f"task.terminations.{name}")


ID = [1.0, 0.0, 0.0, 0.0]


def test_tracking_reward_anchor_terms_compare_world_poses():
    # The robot's anchor 0.1 m off the reference's along y, and turned 90° about z from it.
    env = _tracker([[[0.0, 0.1, 0.8]]], [[[HALF, 0.0, 0.0, HALF]]], [[[0.0, 0.0, 0.8]]], [[ID]])
    assert bind("motion_anchor_pos", env)(env).item() == pytest.approx(math.exp(-0.01 / 0.09))
    assert bind("motion_anchor_pos", env, sigma=0.1)(env).item() == pytest.approx(math.exp(-1.0))
    assert bind("motion_anchor_ori", env)(env).item() == pytest.approx(math.exp(-((math.pi / 2) ** 2) / 0.16))
    assert bind("motion_anchor_ori", env, sigma=math.pi / 2)(env).item() == pytest.approx(math.exp(-1.0))


def test_tracking_reward_body_pose_terms_ignore_the_robots_xy_and_heading():
    # The reference stands 3 m away along x and 1 m along y, turned 90° about z; relative to its
    # anchor, its second body is 0.1 m lower than the robot's and turned a further 90° about x.
    # Re-anchored at the robot (xy and heading removed), only those two errors are left:
    # positions: (0 + 0.1^2) / 2 bodies; orientations: (0 + (pi/2)^2) / 2.
    # Reference quaternions by hand: yaw 90 = (h, 0, 0, h); yaw 90 then roll 90 = (1/2, 1/2, 1/2, 1/2).
    env = _tracker(
        ref_pos=[[[3.0, 1.0, 1.0], [3.0, 1.2, 0.4]]],  # the robot's (0.2, 0, -0.5) offset turned by 90°
        ref_quat=[[[HALF, 0.0, 0.0, HALF], [0.5, 0.5, 0.5, 0.5]]],
        pos=[[[0.0, 0.0, 1.0], [0.2, 0.0, 0.5]]],
        quat=[[ID, ID]],
    )
    assert bind("motion_body_pos", env)(env).item() == pytest.approx(math.exp(-0.005 / 0.09))
    assert bind("motion_body_pos", env, sigma=0.05)(env).item() == pytest.approx(math.exp(-2.0))
    want = math.exp(-((math.pi / 2) ** 2) / 2 / 0.16)
    assert bind("motion_body_ori", env)(env).item() == pytest.approx(want, rel=1e-9)


def test_tracking_reward_body_velocity_terms_read_the_reference_at_each_envs_frame():
    # A two-frame clip of two bodies; env 0 is at frame 1, env 1 at frame 0.
    lin = torch.zeros(2, 2, 3, dtype=F64)
    lin[1, 0] = t([1.0, 0.0, 0.0])  # frame 1: body 0 moves at 1 m/s
    ang = torch.zeros(2, 2, 3, dtype=F64)
    ang[1, 1] = t([0.0, 0.0, 3.14])  # frame 1: body 1 spins at 3.14 rad/s
    zeros = torch.zeros(2, 2, 3, dtype=F64)
    env = _tracker(
        zeros.tolist(),
        [[ID, ID]] * 2,
        zeros.tolist(),
        [[ID, ID]] * 2,
        body_lin_vel_w=zeros,
        body_ang_vel_w=zeros,
    )
    env.commands.body_lin_vel, env.commands.body_ang_vel = lin, ang
    env.commands.frame = torch.tensor([1, 0])
    # env 0: mean over 2 bodies of |v_ref - v|^2 = 1 / 2, sigma 1 -> exp(-0.5); env 1: no error.
    assert bind("motion_body_lin_vel", env)(env).tolist() == pytest.approx([math.exp(-0.5), 1.0])
    # env 0: 3.14^2 / 2 over sigma^2 = 3.14^2 -> exp(-0.5); sigma 1.57 (params) -> exp(-2).
    assert bind("motion_body_ang_vel", env)(env).tolist() == pytest.approx([math.exp(-0.5), 1.0])
    assert bind("motion_body_ang_vel", env, sigma=1.57)(env).tolist() == pytest.approx([math.exp(-2.0), 1.0])


def test_tracking_termination_terms_fire_past_the_tasks_limits():
    # env 0 tracks; env 1's anchor is 0.3 m low; env 2's anchor lies on its side (gravity z 0 vs -1);
    # env 3's second body (an end effector) is 0.3 m high.
    side = [HALF, HALF, 0.0, 0.0]
    env = _tracker(
        ref_pos=[[[0.0, 0.0, 1.0], [0.0, 0.0, 0.1]]] * 4,
        ref_quat=[[ID, ID]] * 4,
        pos=[
            [[0.0, 0.0, 1.0], [0.0, 0.0, 0.1]],
            [[0.0, 0.0, 0.7], [0.0, 0.0, 0.1]],
            [[0.0, 0.0, 1.0], [0.0, 0.0, 0.1]],
            [[0.0, 0.0, 1.0], [0.0, 0.0, 0.4]],
        ],
        quat=[[ID, ID], [ID, ID], [side, ID], [ID, ID]],
        end_effector_idx=torch.tensor([1]),
    )
    assert bind_termination("anchor_height_error", env)(env).tolist() == [False, True, False, False]
    assert bind_termination("anchor_ori_error", env)(env).tolist() == [False, False, True, False]
    assert bind_termination("end_effector_height_error", env)(env).tolist() == [False, False, False, True]
    env.end_effector_idx = torch.tensor([], dtype=torch.long)  # no end effectors: never
    assert bind_termination("end_effector_height_error", env)(env).tolist() == [False] * 4


# ---- the armature PD rule and the G1 tracking config --------------------------------------------------


def test_armature_pd_gains_against_hand_numbers():
    from legged_rl.sim.pd_rule import armature_pd_gains

    # J = 0.01, tau = 88, 10 Hz, zeta 2: kp = 0.01 * 62.8319^2, kd = 4 * 0.01 * 62.8319, 0.25 * 88 / kp.
    kp, kd, scale = armature_pd_gains([0.01], [88.0])
    assert kp[0] == pytest.approx(39.47841760435743, rel=1e-12)
    assert kd[0] == pytest.approx(2.5132741228718345, rel=1e-12)
    assert scale[0] == pytest.approx(0.5572665100328578, rel=1e-12)
    # Other settings: J = 0.02, tau = 10, 5 Hz, zeta 1, factor 0.5.
    kp, kd, scale = armature_pd_gains(
        [0.02], [10.0], natural_freq_hz=5.0, damping_ratio=1.0, action_scale_factor=0.5
    )
    np.testing.assert_allclose(
        [kp[0], kd[0], scale[0]], [19.739208802178716, 1.2566370614359172, 0.25330295910584444]
    )
    # BeyondMimic's G1 motors (their published stiffness / action scale): 7520-14, 7520-22, 2x5020, 4010.
    kp, _, scale = armature_pd_gains([0.010177520, 0.025101925, 0.00721945, 0.00425], [88, 139, 50, 5])
    np.testing.assert_allclose(kp, [40.179, 99.098, 28.501, 16.778], atol=1e-3)
    np.testing.assert_allclose(scale, [0.5475, 0.3507, 0.4386, 0.0745], atol=1e-4)
    with pytest.raises(ValueError):
        armature_pd_gains([0.0], [10.0])


def test_g1_track_config_follows_the_armature_rule():
    from legged_rl.compose import compose_config
    from legged_rl.sim.model import home_qpos, map_joints, resolve_asset
    from legged_rl.sim.pd_rule import armature_pd_gains, joint_armature_and_effort

    robot = compose_config(["robot=g1_track"]).robot
    assert robot.name == "g1_track" and len(robot.joint_names) == 29
    model = mujoco.MjModel.from_xml_path(str(resolve_asset(robot.mjcf)))
    armature, effort = joint_armature_and_effort(model, robot.joint_names)
    gains = armature_pd_gains(armature, effort)
    np.testing.assert_allclose(robot.kp, gains.kp, atol=1e-3)
    np.testing.assert_allclose(robot.kd, gains.kd, atol=1e-4)
    np.testing.assert_allclose(robot.torque_limit, effort)
    home = home_qpos(model)[map_joints(model, robot.joint_names).qpos_adr]
    np.testing.assert_allclose(robot.default_joint_pos, home)
    assert (robot.sim_dt_s, robot.decimation, robot.integrator) == (0.005, 4, "implicitfast")
