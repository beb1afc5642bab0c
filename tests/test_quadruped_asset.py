"""The Go1-class quadruped: its training MJCF, its sim2sim target variant and its robot config."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from omegaconf import OmegaConf

from legged_rl.config import CONFIG_DIR, RobotConfig
from legged_rl.sim.model import SensorRequest, apply_pd_gains, build_model, map_joints, resolve_asset

TRAIN = "assets/robots/quadruped/quadruped.xml"
HW = "assets/robots/quadruped/quadruped_hw.xml"
LEGS = ("FL", "FR", "RL", "RR")
# Unitree Go1 public spec: joint ranges (rad) of hip abduction, thigh and calf.
SPEC_RANGE = {"hip": (-0.863, 0.863), "thigh": (-0.686, 4.501), "calf": (-2.818, -0.888)}
STAND_S = 2.0


def robot_cfg() -> RobotConfig:
    raw = OmegaConf.load(CONFIG_DIR / "robot" / "quadruped.yaml")
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(RobotConfig), raw))  # type: ignore[return-value]


def load(path: str) -> mujoco.MjModel:
    """The model with a touch sensor on each foot site and the env's contact sensors (touch on a
    box fitted around each body) on the foot and undesired-contact bodies."""
    cfg = robot_cfg()
    sensors = [SensorRequest("touch", site, f"{site}_touch") for site in cfg.foot_sites]
    bodies = cfg.foot_bodies + cfg.undesired_contact_bodies
    sensors += [SensorRequest("body_touch", b, f"{b}_contact") for b in bodies]
    return build_model(resolve_asset(path), sensors)


def sensor_adr(m: mujoco.MjModel, names: list[str]) -> list[int]:
    return [m.sensor(n).adr[0] for n in names]


def joint_names(m: mujoco.MjModel) -> list[str]:
    return [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]


def actuated_joints(m: mujoco.MjModel) -> list[str]:
    return [m.joint(int(m.actuator_trnid[i, 0])).name for i in range(m.nu)]


def geom_ids(m: mujoco.MjModel, part: str) -> list[int]:
    return [m.geom(f"{leg}_{part}").id for leg in LEGS]


def jnt_ids(m: mujoco.MjModel) -> np.ndarray:
    return np.array([m.joint(n).id for n in robot_cfg().joint_names])


@pytest.mark.parametrize("path", [TRAIN, HW])
def test_loads_in_mujoco_and_mjx(path: str) -> None:
    from mujoco import mjx

    m = load(path)
    assert m.nsensor == 4 + 4 + 9
    assert m.nu == 12 and len(joint_names(m)) == 12
    assert m.key("home").id == 0
    mjx.put_model(m)  # raises on features MJX lacks


def test_training_model_mass_is_go1_class() -> None:
    m = load(TRAIN)
    assert 11.0 < m.body_subtreemass[0] < 13.0


@pytest.mark.parametrize("path", [TRAIN, HW])
def test_model_matches_config(path: str) -> None:
    cfg, m = robot_cfg(), load(path)
    assert joint_names(m) == cfg.joint_names  # the MJCF order is the policy order
    assert actuated_joints(m) == cfg.joint_names
    ids = jnt_ids(m)
    expected_range = [SPEC_RANGE[n.split("_")[1]] for n in cfg.joint_names]
    np.testing.assert_allclose(m.jnt_range[ids], expected_range)
    assert m.jnt_limited[ids].all()
    acts = map_joints(m, cfg.joint_names).actuator_ids
    limit = np.array(cfg.torque_limit)
    np.testing.assert_allclose(m.actuator_forcerange[acts], np.stack([-limit, limit], axis=1))
    assert m.actuator_forcelimited[acts].all()
    home = m.key("home")
    qadr = m.jnt_qposadr[ids]
    np.testing.assert_allclose(home.qpos[qadr], cfg.default_joint_pos)
    np.testing.assert_allclose(home.ctrl[acts], cfg.default_joint_pos)
    assert 0.0 < cfg.init_base_height_m - home.qpos[2] <= 0.02
    assert cfg.min_base_height_m < home.qpos[2] - 0.1
    assert m.site(cfg.imu_site).id >= 0
    assert cfg.sim2sim_mjcf == HW and cfg.mjcf == TRAIN
    for body, site in zip(cfg.foot_bodies, cfg.foot_sites, strict=True):  # each foot body: its sphere only
        geoms = np.flatnonzero(m.geom_bodyid == m.body(body).id)
        assert [m.geom(int(g)).name for g in geoms] == [site]
    colliding = {int(m.geom_bodyid[g]) for g in range(m.ngeom) if m.geom_contype[g] and m.geom_bodyid[g]}
    named = {m.body(b).id for b in cfg.foot_bodies + cfg.undesired_contact_bodies}
    assert colliding == named  # every colliding body is either a foot or an undesired contact
    for site in cfg.foot_sites:  # a touch sensor only counts contacts inside its site
        assert m.site_size[m.site(site).id, 0] > m.geom_size[m.geom(site).id, 0] + 0.003


@pytest.mark.parametrize("path", [TRAIN, HW])
def test_home_keyframe_puts_the_feet_on_the_floor(path: str) -> None:
    m = load(path)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_kinematics(m, d)
    feet = geom_ids(m, "foot")
    bottoms = d.geom_xpos[feet, 2] - m.geom_size[feet, 0]
    np.testing.assert_allclose(bottoms, 0.0, atol=1e-3)
    np.testing.assert_allclose(d.site_xpos[[m.site(f"{leg}_foot").id for leg in LEGS]], d.geom_xpos[feet])


def test_hw_variant_differs_only_where_hardware_does() -> None:
    train, hw = load(TRAIN), load(HW)
    # Same robot to the policy: joints, actuators, kinematics, limits.
    assert joint_names(hw) == joint_names(train)
    assert actuated_joints(hw) == actuated_joints(train)
    assert [hw.actuator(i).name for i in range(hw.nu)] == [train.actuator(i).name for i in range(train.nu)]
    for name in (f"{leg}_{part}" for leg in LEGS for part in ("hip", "thigh", "calf", "foot")):
        np.testing.assert_allclose(hw.body(name).pos, train.body(name).pos, err_msg=name)
        assert hw.body(name).mass == pytest.approx(train.body(name).mass), name
    assert hw.body("trunk").mass == pytest.approx(train.body("trunk").mass)
    np.testing.assert_allclose(hw.jnt_range, train.jnt_range)
    np.testing.assert_allclose(hw.actuator_forcerange, train.actuator_forcerange)
    dof_t, dof_h = train.jnt_dofadr[jnt_ids(train)], hw.jnt_dofadr[jnt_ids(hw)]
    # ... but built the way the hardware differs from its training model.
    np.testing.assert_allclose(hw.dof_armature[dof_h], 1.5 * train.dof_armature[dof_t])
    assert (hw.dof_damping[dof_h] > 2 * train.dof_damping[dof_t]).all()
    assert (hw.dof_frictionloss[dof_h] > 2 * train.dof_frictionloss[dof_t]).all()
    assert (hw.geom_size[geom_ids(hw, "foot"), 0] > train.geom_size[geom_ids(train, "foot"), 0]).all()
    assert (hw.geom_size[geom_ids(hw, "calf"), 0] > train.geom_size[geom_ids(train, "calf"), 0]).all()
    for m in (train, hw):  # MuJoCo uses the larger friction of a pair: both sides must change
        feet = geom_ids(m, "foot")
        assert m.geom_friction[feet, 0].max() == m.geom_friction[m.geom("floor").id, 0]
    assert hw.geom_friction[hw.geom("floor").id, 0] == pytest.approx(0.7)
    assert train.geom_friction[train.geom("floor").id, 0] == pytest.approx(1.0)
    assert hw.body_subtreemass[0] - train.body_subtreemass[0] == pytest.approx(0.5)
    assert np.linalg.norm(hw.body("trunk").ipos - train.body("trunk").ipos) > 0.015


def stand(path: str, kp: np.ndarray, kd: np.ndarray) -> dict[str, np.ndarray]:
    """Hold the home pose with the given PD law (imposed as the env does) for STAND_S seconds."""
    cfg, m = robot_cfg(), load(path)
    m.opt.timestep = cfg.sim_dt_s
    joints = map_joints(m, cfg.joint_names)
    apply_pd_gains(m, joints, kp, kd, np.array(cfg.torque_limit))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    d.ctrl[joints.actuator_ids] = cfg.default_joint_pos
    touch = sensor_adr(m, [f"{s}_touch" for s in cfg.foot_sites])
    foot_contact = sensor_adr(m, [f"{b}_contact" for b in cfg.foot_bodies])
    undesired = sensor_adr(m, [f"{b}_contact" for b in cfg.undesired_contact_bodies])
    feet = set(geom_ids(m, "foot"))
    height, tilt, forces, other_contacts, down, bad = [], [], [], [], [], []
    for _ in range(int(round(STAND_S / m.opt.timestep))):
        mujoco.mj_step(m, d)
        height.append(d.qpos[2])
        tilt.append(np.arccos(np.clip(d.xmat[m.body("trunk").id][8], -1.0, 1.0)))
        forces.append(d.sensordata[touch].copy())
        other_contacts.append(sum(not {c.geom1, c.geom2} & feet for c in d.contact[: d.ncon]))
        down.append(d.sensordata[foot_contact] > cfg.contact_threshold_n)
        bad.append(d.sensordata[undesired] > cfg.contact_threshold_n)
    return {
        "z0": m.key("home").qpos[2],
        "height": np.array(height),
        "tilt": np.array(tilt),
        "touch": np.array(forces),
        "other_contacts": np.array(other_contacts),
        "foot_contact": np.array(down),
        "undesired": np.array(bad),
        "weight": m.body_subtreemass[0] * -m.opt.gravity[2],
        "qvel": d.qvel.copy(),
    }


@pytest.mark.parametrize("path", [TRAIN, HW])
def test_stands_at_home_on_its_four_feet(path: str) -> None:
    """Targets held at home with the PD law of the config, three times stiffer (at the config's kp 35
    the 12 kg robot sags ~4 cm, see the next test): standing still, on the feet only."""
    cfg = robot_cfg()
    r = stand(path, 3 * np.array(cfg.kp), 3 * np.array(cfg.kd))
    assert np.abs(r["height"] - r["z0"]).max() < 0.03
    assert r["tilt"].max() < 0.1
    last_s = r["touch"][len(r["touch"]) // 2 :]
    assert (last_s > 1.0).all(), last_s.min(axis=0)  # every foot site sees its contact
    assert (r["other_contacts"] == 0).all()
    # The env's contact sensors agree (from the first step on; the feet start just touching).
    assert r["foot_contact"][1:].all() and not r["undesired"].any()
    # All the weight goes through the four touch sensors: the sites catch every foot contact.
    assert last_s.sum(axis=1) == pytest.approx(r["weight"], rel=0.05)
    assert np.abs(r["qvel"]).max() < 0.05  # at rest


@pytest.mark.parametrize("path", [TRAIN, HW])
def test_config_gains_hold_it_up_where_legged_gyms_do_not(path: str) -> None:
    """With the config's gains (kp 35, kd 0.5) and zero action the robot sags ~4-5 cm but stands on
    its four feet alone; with legged_gym's softer kp 20 it sinks onto its rear knees (the reason for
    the config's choice)."""
    cfg = robot_cfg()
    r = stand(path, np.array(cfg.kp), np.array(cfg.kd))
    assert 0.02 < r["z0"] - r["height"][-1] < 0.06
    assert r["tilt"].max() < 0.15
    half = len(r["touch"]) // 2
    assert r["foot_contact"][half:].all() and not r["undesired"][half:].any()
    assert np.abs(r["qvel"]).max() < 0.05  # it settles
    soft = stand(path, np.full(12, 20.0), np.full(12, 0.5))
    assert soft["undesired"][-1].any() and soft["height"].min() > cfg.min_base_height_m
