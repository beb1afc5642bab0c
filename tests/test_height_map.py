"""The deployable elevation map (`height_map`, `height_map_mask`): its grid, the evaluator's MuJoCo
rays against hand-computed heights, the env's map equal to the evaluator's on the same state, the
training errors (latency, drift, dropout, noise), the contract block and the one-line refusals."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from legged_rl.compose import compose_config
from legged_rl.config import ObsTerm
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import Contract
from legged_rl.errors import UserError
from legged_rl.eval.height_map import MapCaster
from legged_rl.eval.robot import Robot
from legged_rl.export.onnx_export import build_contract
from legged_rl.terms.height_map import grid_points, grid_shape
from legged_rl.terms.observations import TERMS
from legged_rl.train import make_env

MAP = ["task.height_map.size_x_m=0.8", "task.height_map.size_y_m=0.4", "task.height_map.resolution_m=0.2"]
"""A 5 x 3 map: x -0.4 .. 0.4 (forward), y -0.2 .. 0.2 (left)."""


def map_config(*overrides: str, terrain: bool = True):
    grid = [
        "terrain.num_levels=3",
        "terrain.num_tiles_per_level=3",
        "terrain.tile_size_m=4",
        "terrain.border_m=1",
    ]
    cfg = compose_config(
        ["task=velocity_rough_quadruped", "num_envs=6", *(grid if terrain else []), *MAP, *overrides]
    )
    terms = [
        *cfg.task.observations["policy"].terms,
        ObsTerm(name="height_map"),
        ObsTerm(name="height_map_mask"),
    ]
    policy = dataclasses.replace(cfg.task.observations["policy"], terms=terms)
    return dataclasses.replace(
        cfg, task=dataclasses.replace(cfg.task, observations={**cfg.task.observations, "policy": policy})
    )


def test_the_grid_is_row_by_row_along_the_heading() -> None:
    points = grid_points(0.8, 0.4, 0.2, center_x_m=0.3)
    assert grid_shape(0.8, 0.4, 0.2) == (5, 3) and points.shape == (15, 2)
    np.testing.assert_allclose(points[:3], [[-0.1, -0.2], [-0.1, 0.0], [-0.1, 0.2]], atol=1e-12)
    np.testing.assert_allclose(points[-1], [0.7, 0.2], atol=1e-12)


SCENE = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <geom name="step" type="box" pos="0.5 0 0.05" size="0.2 1 0.05"/>
    <body name="robot" pos="0 0 0.4">
      <freejoint/>
      <geom type="sphere" size="0.15"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_the_evaluator_casts_mujoco_rays_on_the_world_and_not_on_the_robot() -> None:
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    points = grid_points(1.2, 0.2, 0.2, center_x_m=0.2)  # x -0.4 .. 0.8, y -0.1, 0.1
    block = {"points": points.tolist(), "ray_start_m": 0.5, "max_range_m": 2.0}
    base, quat = np.array([0.0, 0.0, 0.4]), np.array([1.0, 0.0, 0.0, 0.0])
    surface, hit = MapCaster(model, block).cast(data, base, quat)
    # The step's top (z = 0.1) covers x in [0.3, 0.7]; elsewhere the floor; the sphere under the
    # base (rays at x = 0 meet it at z = 0.55 if it were seen) is not in the map.
    on_step = (points[:, 0] > 0.3) & (points[:, 0] < 0.7)
    assert hit.all()
    np.testing.assert_allclose(surface, np.where(on_step, 0.1, 0.0), atol=1e-9)
    # Turned 90 degrees left, the grid's x runs along world y: no point is on the step any more.
    turned = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    surface, _ = MapCaster(model, block).cast(data, base, turned)
    np.testing.assert_allclose(surface, 0.0, atol=1e-9)
    # A range that reaches the step's top (0.8 m below the ray starts) but not the floor (0.9 m).
    surface, hit = MapCaster(model, {**block, "max_range_m": 0.85}).cast(data, base, quat)
    np.testing.assert_array_equal(hit, on_step)


def _poses_over_the_terrain(env, seed: int = 0) -> None:
    """Every env at a random place and heading over the tile grid, 0.3 m above the ground there."""
    g = torch.Generator().manual_seed(seed)
    n = env.num_envs
    lo, hi = (
        torch.from_numpy(env.terrain.grid.corner_xy),
        torch.from_numpy(env.terrain.grid.corner_xy + env.terrain.grid.extent_xy),
    )
    xy = lo + (hi - lo) * (0.2 + 0.6 * torch.rand(n, 2, generator=g, dtype=torch.float64))
    qpos, qvel = env.qpos.clone(), torch.zeros_like(env.qvel)
    qpos[:, env.root_qpos : env.root_qpos + 2] = xy
    qpos[:, env.root_qpos + 2] = env.terrain.height_at(xy) + 0.3
    yaw = torch.rand(n, generator=g, dtype=torch.float64) * 2 * torch.pi
    qpos[:, env.root_qpos + 3] = torch.cos(yaw / 2)
    qpos[:, env.root_qpos + 4 : env.root_qpos + 6] = 0.0
    qpos[:, env.root_qpos + 6] = torch.sin(yaw / 2)
    env.reset_to_state(torch.arange(n), qpos, qvel)


MAP_LOCKSTEP_TERMS = {"height_map", "height_map_mask"}
"""The shared terms this file's lockstep covers (tests/test_tracking_eval.py counts them)."""


def test_the_envs_map_is_the_evaluators_on_the_same_state() -> None:
    """Lockstep: the env's map (the height field looked up under each ray) equals the evaluator's
    (MuJoCo's rays on its own model of the same terrain), heights and mask, with some rays out of
    range so that the mask is mixed."""
    cfg = map_config("task.height_map.max_range_m=0.85", "task.height_map.offset_m=0.3")
    env = make_env(cfg)
    _poses_over_the_terrain(env)
    contract = build_contract(cfg, env)
    robot = Robot(contract, terrain=env.terrain.grid)
    assert robot.data.qpos.shape == env.qpos[0].shape
    masks, heights = [], []
    for n in range(env.num_envs):
        robot.data.qpos[:] = env.qpos[n].numpy()
        mujoco.mj_kinematics(robot.model, robot.data)
        state = robot.state()
        for name in MAP_LOCKSTEP_TERMS:
            np.testing.assert_allclose(
                TERMS[name](state), TERMS[name](env)[n].numpy(), rtol=0, atol=1e-6, err_msg=name
            )
        masks.append(TERMS["height_map_mask"](state))
        heights.append(TERMS["height_map"](state)[masks[-1] == 1])
    assert 0.0 < np.mean(masks) < 1.0, np.mean(masks)  # some rays found no ground within 0.85 m
    assert np.ptp(np.concatenate(heights)) > 0.05  # over stairs, slopes and blocks, not flat ground


def test_the_training_map_lags_drifts_and_drops_points() -> None:
    lag = map_config("task.height_map.latency_steps=[2,2]", terrain=False)
    env = make_env(lag)
    history = []
    for _ in range(4):
        history.append(TERMS["height_map"](env).clone())  # the map as cast, each step
        env.step(
            0.5
            * torch.randn(
                env.num_envs, env.num_actions, generator=torch.Generator().manual_seed(len(history))
            )
        )
    history.append(TERMS["height_map"](env).clone())
    torch.testing.assert_close(env.height_map.reading("height_map"), history[-3], rtol=0, atol=1e-12)

    drift = make_env(map_config("task.height_map.drift_z_m=0.05", terrain=False))
    offset = drift.height_map.reading("height_map") - TERMS["height_map"](drift)
    assert torch.allclose(offset, offset[:, :1].expand_as(offset))  # one offset per env's map
    assert (offset.abs() <= 0.05).all() and offset.abs().max() > 0.0

    drop = make_env(map_config("task.height_map.dropout=0.3", "task.height_map.noise_m=0.01", terrain=False))
    mask = drop.height_map.reading("height_map_mask")
    assert 0.5 < mask.mean() < 0.9  # 15 points x 6 envs, each kept with probability 0.7
    heights, true = drop.height_map.reading("height_map"), TERMS["height_map"](drop)
    assert (heights[mask == 0] == 0.0).all()  # an unknown point reads the fill value
    assert ((heights - true)[mask == 1].abs() <= 0.01 + 1e-12).all()
    # The noise-free observation is the map as cast; the policy's (noise on) is the reading.
    obs_true = drop.observe_group("policy", noise=False)
    assert torch.equal(obs_true[:, -15:], TERMS["height_map_mask"](drop).float())


def test_the_contract_carries_the_map_and_refuses_a_bad_one() -> None:
    cfg = map_config("task.height_map.center_x_m=0.2")
    env = make_env(cfg)
    contract = build_contract(cfg, env)
    block = contract.height_map
    assert block["shape"] == [5, 3] and len(block["points"]) == 15
    assert Contract.from_metadata(contract.to_metadata()).height_map == block
    for bad, match in [
        ({**block, "shape": [4, 3]}, "height_map.points"),
        ({k: v for k, v in block.items() if k != "fill_m"}, "contract 'height_map' is"),
        ({**block, "max_range_m": 0}, "height_map.max_range_m"),
        ({**block, "points": [[float("nan"), 0.0], *block["points"][1:]]}, "height_map.points"),
        ({**block, "shape": [10**9, 10**9]}, "height_map.points"),
        ({}, "observes \\['height_map', 'height_map_mask'\\] but has no 'height_map' block"),
    ]:
        with pytest.raises(ContractError, match=match) as err:
            dataclasses.replace(contract, height_map=bad).validate()
        assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("task.height_map.dropout=1.0", "task.height_map.dropout must be in \\[0, 1\\)"),
        ("task.height_map.latency_steps=[3,1]", "latency_steps must be \\[lo, hi\\]"),
        ("task.height_map.resolution_m=0", "task.height_map.resolution_m must be > 0"),
        ("task.height_map.max_range_m=0.4", "must exceed ray_start_m"),
    ],
)
def test_a_bad_map_config_is_one_line(override: str, match: str) -> None:
    with pytest.raises(UserError, match=match) as err:
        compose_config(["task=velocity_rough_quadruped", override])
    assert "\n" not in str(err.value)


def test_the_evaluators_map_errors_drift_drop_and_perturb_and_are_seeded_per_episode() -> None:
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    points = grid_points(2.0, 2.0, 0.1, center_x_m=-1.5)  # 21 x 21 points, all over the floor
    block = {"points": points.tolist(), "ray_start_m": 0.5, "max_range_m": 2.0}
    base, quat = np.array([0.0, 0.0, 0.4]), np.array([1.0, 0.0, 0.0, 0.0])
    drift = MapCaster(model, block, drift_m=0.05)
    surface, hit = drift.cast(data, base, quat)
    assert hit.all() and np.ptp(surface) < 1e-12 and 0.0 < abs(surface[0]) <= 0.05  # one offset
    drop = MapCaster(model, block, dropout=0.3, noise_m=0.01)
    surface, hit = drop.cast(data, base, quat)
    assert 0.6 < hit.mean() < 0.8 and np.abs(surface).max() <= 0.01
    drop.reset(7)
    first = drop.cast(data, base, quat)
    drop.reset(7)
    again = drop.cast(data, base, quat)
    np.testing.assert_array_equal(first[1], again[1])  # the same episode seed, the same map
    assert not np.array_equal(first[1], drop.cast(data, base, quat)[1])  # each step its own draw


def test_map_errors_on_a_policy_without_a_map_are_refused() -> None:
    from legged_rl.eval.perturbation import Perturbation, PerturbationError

    cfg = map_config(terrain=False)
    env = make_env(cfg)
    blind = dataclasses.replace(build_contract(cfg, env), height_map={})
    blind = dataclasses.replace(
        blind, observation=[t for t in blind.observation if not t["name"].startswith("height_map")]
    )
    with pytest.raises(PerturbationError, match="need a policy that reads an elevation map"):
        Robot(blind, perturbation=Perturbation(map_dropout=0.1))
    with pytest.raises(PerturbationError, match="map_dropout is 1.5"):
        Perturbation(map_dropout=1.5)
