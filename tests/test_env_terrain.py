"""Terrain in the env: spawning on tiles, heights, the curriculum's moves, and both backends."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import small_config

from legged_rl.envs import observations as obs_terms
from legged_rl.envs.terrain import EnvTerrain
from legged_rl.terrain import TerrainConfig
from legged_rl.train import make_env

SMALL_GRID = [
    "terrain=rough",
    "terrain.num_levels=3",
    "terrain.num_tiles_per_level=3",
    "terrain.tile_size_m=4",
    "terrain.border_m=1",
    "terrain.platform_size_m=2",
]


@pytest.mark.parametrize("backend", ["native", pytest.param("mjx", marks=pytest.mark.slow)])  # MJX compiles
def test_robots_spawn_on_their_tiles_and_stand_on_the_height_field(backend: str) -> None:
    cfg = small_config(
        "task=velocity_flat_quadruped",
        "task.randomization.push_interval_s=0",
        *SMALL_GRID,
        f"backend={backend}",
    )
    env = make_env(cfg, num_envs=8)
    assert env.model.nhfield == 1
    assert not (env.model.geom_type == 0).any(), "the plane floor was replaced by the terrain"
    spawn = env.terrain.origin
    np.testing.assert_allclose(env.base_pos[:, :2], spawn[:, :2], atol=1e-9)
    np.testing.assert_allclose(env.base_pos[:, 2], spawn[:, 2] + cfg.robot.init_base_height_m, atol=1e-9)
    for _ in range(15):
        env.step(torch.zeros(env.num_envs, env.num_actions))
    # Robots still on their first episode stand on their tiles: (nearly) every foot presses on the
    # terrain, at the foot radius above height_at (the site is at the foot sphere's centre, r 2.2 cm).
    first_episode = env.episode_length_buf == 15
    assert first_episode.sum() >= 5
    down = env.foot_contact[first_episode]
    assert down.float().mean() >= 0.75
    assert (env.foot_height[first_episode][down] - 0.022).abs().max() < 0.01
    # The height scan reads base height above the terrain under each sample point.
    scan = obs_terms.height_scan(env)
    centre = env.terrain.height_at(env.base_pos[:, :2])
    nearest = (env.height_scan_points.norm(dim=-1)).argmin()
    expected = env.base_pos[:, 2] - centre - cfg.task.height_scan.offset_m
    np.testing.assert_allclose(scan[:, nearest], expected, atol=1e-9)


def test_a_robot_standing_in_a_pit_has_not_fallen() -> None:
    # Stairs-down tiles put their floor below z = 0: the fall check and the base-height terms must
    # measure from the ground under the base, or every robot spawned there "falls" at once.
    cfg = small_config(
        "task=velocity_rough_quadruped",
        "task.randomization.push_interval_s=0",
        *SMALL_GRID,
        "terrain.proportions={flat:0,rough:0,slope_up:0,slope_down:0,stairs_up:0,stairs_down:1,blocks:0}",
        "terrain.max_init_level=2",
    )
    env = make_env(cfg, num_envs=8)
    assert (env.terrain.origin[:, 2] < -cfg.robot.init_base_height_m + cfg.robot.min_base_height_m).any()
    for _ in range(10):
        env.step(torch.zeros(env.num_envs, env.num_actions))
    assert (env.episode_length_buf == 10).all(), "a robot standing on its tile was terminated"
    above = env.base_pos[:, 2] - env.terrain.height_at(env.base_pos[:, :2])
    np.testing.assert_allclose(obs_terms.base_height(env)[:, 0], above, atol=1e-12)
    assert (above > cfg.robot.min_base_height_m).all()


def test_curriculum_promotes_far_walkers_and_demotes_idlers() -> None:
    cfg = TerrainConfig(kind="grid", num_levels=4, num_tiles_per_level=2, tile_size_m=4.0, max_init_level=1)
    terrain = EnvTerrain(cfg, num_envs=3, generator=torch.Generator().manual_seed(0))
    ids = torch.arange(3)
    terrain.curriculum.levels[:] = [1, 1, 0]
    spawn = terrain.spawn_points(ids)
    np.testing.assert_allclose(spawn.numpy(), terrain.curriculum.origins_for(np.arange(3)))
    walked = spawn[:, :2] + torch.tensor([[2.5, 0.0], [0.5, 0.0], [0.5, 0.0]], dtype=torch.float64)
    command = torch.tensor([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]], dtype=torch.float64)
    # Env 0 walked 2.5 m > half a 4 m tile: up. Envs 1, 2 walked 0.5 m of the 20 m asked: down
    # (env 2 stays at level 0).
    terrain.update_curriculum(ids, walked, command, episode_s=20.0)
    assert terrain.curriculum.levels.tolist() == [2, 0, 0]
    # The next spawn is on the new level's tiles.
    spawn = terrain.spawn_points(ids)
    np.testing.assert_allclose(spawn.numpy(), terrain.curriculum.origins_for(np.arange(3)))


def test_first_reset_does_not_move_envs() -> None:
    cfg = TerrainConfig(kind="grid", num_levels=4, num_tiles_per_level=2, tile_size_m=4.0)
    terrain = EnvTerrain(cfg, num_envs=2, generator=torch.Generator().manual_seed(0))
    before = terrain.curriculum.levels.copy()
    far = torch.full((2, 2), 100.0, dtype=torch.float64)
    terrain.update_curriculum(torch.arange(2), far, torch.zeros(2, 2, dtype=torch.float64), episode_s=20.0)
    assert (terrain.curriculum.levels == before).all(), "no episode has been walked before the first spawn"
