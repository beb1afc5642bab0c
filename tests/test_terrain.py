"""Terrain: tile shapes and difficulty, the grid's layout and height lookup, the MuJoCo height field it
adds (collision agrees with `height_at` on native MuJoCo and on MJX), tracks, and the curriculum."""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from legged_rl.terrain import TILE_FUNCTIONS, TerrainConfig, TerrainCurriculum, TerrainGrid, build_terrain
from legged_rl.terrain import tiles as T
from legged_rl.terrain.grid import layout_columns

REPO = Path(__file__).resolve().parents[1]
CELLS = 80  # an 8 m tile at 0.1 m
CFG = TerrainConfig(kind="grid")


def _rng(seed: int = 3) -> np.random.Generator:
    return np.random.default_rng(seed)


# ----- tiles ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", sorted(TILE_FUNCTIONS))
@pytest.mark.parametrize("difficulty", [0.0, 1.0])
def test_every_tile_builds_with_a_flat_spawn_platform(kind: str, difficulty: float) -> None:
    h = TILE_FUNCTIONS[kind](difficulty, _rng(), CELLS, CFG)
    assert h.shape == (CELLS, CELLS)
    assert np.isfinite(h).all()
    platform = T.platform_mask(CELLS, CFG)
    assert platform[CELLS // 2, CELLS // 2]
    assert platform.sum() == (2 * 10 + 1) ** 2  # 2 m platform: +-10 cells around the centre vertex
    assert np.ptp(h[platform]) == 0.0
    # Heights are whole multiples of the vertical scale.
    q = h / CFG.vertical_scale_m
    np.testing.assert_allclose(q, np.round(q), atol=1e-6)
    assert TILE_FUNCTIONS[kind](difficulty, _rng(), (CELLS, 60), CFG).shape == (CELLS, 60)


def test_tiles_reject_a_difficulty_outside_0_1() -> None:
    with pytest.raises(ValueError, match="difficulty"):
        T.stairs_up(1.5, _rng(), CELLS, CFG)


def _max_step(h: np.ndarray) -> float:
    return max(np.abs(np.diff(h, axis=0)).max(), np.abs(np.diff(h, axis=1)).max())


def test_difficulty_makes_every_type_harder() -> None:
    ds = np.linspace(0.0, 1.0, 6)
    measures = {
        "rough": lambda h: np.ptp(h),
        "blocks": lambda h: np.ptp(h),
        "slope_up": lambda h: h.max(),
        "slope_down": lambda h: -h.min(),
        "stairs_up": _max_step,
        "stairs_down": _max_step,
    }
    for kind, measure in measures.items():
        values = [measure(TILE_FUNCTIONS[kind](d, _rng(), CELLS, CFG)) for d in ds]
        assert np.all(np.diff(values) >= 0), (kind, values)
        assert values[-1] > values[0], (kind, values)
    assert np.ptp(T.flat(1.0, _rng(), CELLS, CFG)) == 0.0


def test_amplitudes_match_the_config() -> None:
    # Rough: peak-to-peak within the configured amplitude, and most of it used.
    for d in (0.0, 1.0):
        amp = T.rough_amplitude_m(d, CFG)
        h = T.rough(d, _rng(), CELLS, CFG)
        assert 0.8 * amp <= np.ptp(h) <= amp + CFG.vertical_scale_m
    assert T.rough_amplitude_m(1.0, CFG) == CFG.rough_max_amplitude_m
    # Slopes: the pyramid rises at tan(angle) from the edge to the platform.
    for d in (0.5, 1.0):
        h = T.slope_up(d, _rng(), CELLS, CFG)
        run_m = (CELLS // 2 - 10) * CFG.horizontal_scale_m
        np.testing.assert_allclose(h.max(), np.tan(T.slope_angle_rad(d, CFG)) * run_m, atol=0.003)
        centre_line = h[: CELLS // 2 - 10, CELLS // 2]  # the -x face, edge to platform
        gradient = np.polyfit(np.arange(centre_line.size) * CFG.horizontal_scale_m, centre_line, 1)[0]
        np.testing.assert_allclose(np.arctan(gradient), T.slope_angle_rad(d, CFG), atol=0.01)
        np.testing.assert_array_equal(T.slope_down(d, _rng(), CELLS, CFG), -h)
    assert T.slope_angle_rad(1.0, CFG) == CFG.slope_max_rad
    # Stairs: every rise is one step height, treads stair_depth_m deep, edge at 0.
    for d in (0.0, 1.0):
        step = T.stair_height_m(d, CFG)
        h = T.stairs_up(d, _rng(), CELLS, CFG)
        rises = np.unique(np.round(np.diff(h[: CELLS // 2 + 1, CELLS // 2]), 9))
        np.testing.assert_allclose(rises, [0.0, step])
        assert h[0, CELLS // 2] == 0.0
        assert h[3, CELLS // 2] == step and h[2, CELLS // 2] == 0.0  # 0.3 m treads
    np.testing.assert_allclose(T.stair_height_m(0.0, CFG), CFG.stair_min_height_m)
    np.testing.assert_allclose(T.stair_height_m(1.0, CFG), CFG.stair_max_height_m)
    # Blocks: heights within +-h, square blocks of block_size_m.
    h = T.blocks(1.0, _rng(), CELLS, CFG)
    assert np.abs(h).max() <= CFG.block_max_height_m + 1e-9
    assert np.ptp(h[0:4, 0:4]) == 0.0 and np.ptp(h[0:5, 0:4]) > 0.0


def test_same_rng_same_tile() -> None:
    for kind in TILE_FUNCTIONS:
        np.testing.assert_array_equal(
            TILE_FUNCTIONS[kind](0.7, _rng(5), CELLS, CFG), TILE_FUNCTIONS[kind](0.7, _rng(5), CELLS, CFG)
        )
    assert not np.array_equal(T.rough(0.7, _rng(5), CELLS, CFG), T.rough(0.7, _rng(6), CELLS, CFG))


# ----- grid -----------------------------------------------------------------------------------------


def test_default_grid_layout_and_origins() -> None:
    grid = TerrainGrid(CFG)
    assert grid.tile_types.shape == grid.tile_difficulty.shape == (10, 10)
    assert grid.heights.shape == (10 * 80 + 2 * 50, 10 * 80 + 2 * 50)
    cols = list(grid.tile_types[0])
    assert cols == layout_columns(CFG)
    assert {k: cols.count(k) for k in set(cols)} == {
        "flat": 1,
        "rough": 2,
        "slope_up": 1,
        "slope_down": 1,
        "stairs_up": 2,
        "stairs_down": 2,
        "blocks": 1,
    }
    assert (grid.tile_types == grid.tile_types[0]).all()  # every level has the same columns
    np.testing.assert_allclose(grid.tile_difficulty[:, 0], np.linspace(0, 1, 10))
    # Tiles centred on the world origin; a spawn point at every tile's centre, on the ground.
    np.testing.assert_allclose(grid.tile_bounds_x, np.arange(-40.0, 40.1, 8.0))
    np.testing.assert_allclose(grid.origins[:, 0, 0], np.arange(-36.0, 37.0, 8.0))
    np.testing.assert_allclose(grid.origins[0, :, 1], np.arange(-36.0, 37.0, 8.0))
    np.testing.assert_allclose(grid.origins[..., 2], grid.height_at(grid.origins[..., :2]), atol=1e-12)
    # The platform around each spawn point is flat: +-0.9 m all reads the spawn height.
    offsets = np.stack(np.meshgrid(np.linspace(-0.9, 0.9, 7), np.linspace(-0.9, 0.9, 7)), -1).reshape(-1, 2)
    around = grid.height_at(grid.origins[:, :, None, :2] + offsets)
    np.testing.assert_allclose(around, np.broadcast_to(grid.origins[..., 2:], around.shape), atol=1e-12)
    stairs = grid.tile_types[-1] == "stairs_up"
    assert (grid.origins[-1, stairs, 2] > 1.5).all()  # hardest stairs: 10 steps of 0.2 m


def test_layout_columns_follows_proportions() -> None:
    cfg = dataclasses.replace(
        CFG, num_tiles_per_level=4, proportions={"flat": 1.0, "stairs_up": 3.0, "blocks": 0}
    )
    assert layout_columns(cfg) == ["flat", "stairs_up", "stairs_up", "stairs_up"]
    with pytest.raises(ValueError, match="unknown terrain types"):
        layout_columns(dataclasses.replace(CFG, proportions={"lava": 1.0}))
    with pytest.raises(ValueError, match="whole number"):
        TerrainGrid(dataclasses.replace(CFG, tile_size_m=2.05))
    assert build_terrain(TerrainConfig()) is None  # kind "flat": keep the scene's floor
    with pytest.raises(ValueError, match="kind"):
        build_terrain(TerrainConfig(kind="moon"))


def test_height_at_interpolates_the_height_map() -> None:
    cfg = dataclasses.replace(CFG, tile_size_m=2.0, border_m=0.5, platform_size_m=0.6)
    grid = TerrainGrid(
        cfg, tile_types=[["rough", "blocks"], ["stairs_up", "slope_down"]], tile_difficulty=1.0
    )
    hs = grid.horizontal_scale
    rng = np.random.default_rng(0)
    ix = rng.integers(0, grid.heights.shape[0] - 1, size=200)
    iy = rng.integers(0, grid.heights.shape[1] - 1, size=200)
    vertex = grid.corner_xy + np.stack([ix, iy], -1) * hs
    h = grid.heights
    np.testing.assert_allclose(grid.height_at(vertex), h[ix, iy], atol=1e-12)
    np.testing.assert_allclose(grid.height_at(vertex, method="bilinear"), h[ix, iy], atol=1e-12)
    # Along a cell edge, both methods blend the two end vertices linearly.
    t = rng.uniform(0, 1, size=200)
    along_x = vertex + np.stack([t * hs, 0 * t], -1)
    expect = (1 - t) * h[ix, iy] + t * h[ix + 1, iy]
    np.testing.assert_allclose(grid.height_at(along_x), expect, atol=1e-12)
    np.testing.assert_allclose(grid.height_at(along_x, method="bilinear"), expect, atol=1e-12)
    # Inside a cell: "mesh" is linear on MuJoCo's triangles (diagonal from (i, j) to (i+1, j+1)),
    # "bilinear" blends the four corners.
    u, v = 0.7, 0.2  # below the diagonal: triangle (00, 10, 11)
    p = vertex + np.array([u, v]) * hs
    h00, h10, h01, h11 = h[ix, iy], h[ix + 1, iy], h[ix, iy + 1], h[ix + 1, iy + 1]
    np.testing.assert_allclose(grid.height_at(p), h00 + u * (h10 - h00) + v * (h11 - h10), atol=1e-12)
    bilinear = (1 - u) * (1 - v) * h00 + u * (1 - v) * h10 + (1 - u) * v * h01 + u * v * h11
    np.testing.assert_allclose(grid.height_at(p, method="bilinear"), bilinear, atol=1e-12)
    p = vertex + np.array([v, u]) * hs  # above it: triangle (00, 11, 01)
    np.testing.assert_allclose(grid.height_at(p), h00 + u * (h01 - h00) + v * (h11 - h01), atol=1e-12)
    # Shape follows the input's leading axes; outside the map: the border's height (0).
    assert grid.height_at(np.zeros((3, 4, 2))).shape == (3, 4)
    assert grid.height_at(np.array([100.0, -100.0])) == 0.0
    assert grid.height_at(np.array([0.0, -2.3])) == 0.0  # in the border


def test_track_difficulty_along_x() -> None:
    cfg = dataclasses.replace(CFG, tile_size_m=4.0)
    track = TerrainGrid.track(cfg, "stairs_up", num_tiles=5, difficulty_range=(0.2, 1.0))
    assert track.tile_types.shape == (5, 1)
    np.testing.assert_allclose(track.tile_difficulty[:, 0], [0.2, 0.4, 0.6, 0.8, 1.0])
    np.testing.assert_allclose(
        track.origins[:, 0, :2], [[4.0 * i, 0.0] for i in range(5)]
    )  # tile 0 at (0, 0)
    np.testing.assert_allclose(track.origins[:, 0, 2], track.height_at(track.origins[:, 0, :2]))
    np.testing.assert_allclose(track.tile_bounds_x, [-2.0, 2.0, 6.0, 10.0, 14.0, 18.0])
    x = np.array([-3.0, 0.0, 1.99, 2.01, 9.0, 17.9, 18.5])
    np.testing.assert_array_equal(track.row_at(x), [-1, 0, 0, 1, 2, 4, 5])
    np.testing.assert_allclose(track.difficulty_at(x), [np.nan, 0.2, 0.2, 0.4, 0.6, 1.0, np.nan])
    np.testing.assert_allclose(track.difficulty_passed(x), [np.nan, np.nan, np.nan, 0.2, 0.4, 0.8, 1.0])
    assert track.difficulty_passed(6.5) == 0.4
    # Heights rise tile after tile: each tile's platform is higher (steps get taller).
    assert np.all(np.diff(track.origins[:, 0, 2]) > 0)
    mixed = TerrainGrid.track(cfg, ["rough", "blocks"], num_tiles=3)
    assert list(mixed.tile_types[:, 0]) == ["rough", "blocks", "rough"]
    np.testing.assert_allclose(mixed.tile_difficulty[:, 0], [0.0, 0.5, 1.0])
    rows, cols = mixed.tile_index(np.array([[0.0, 0.0], [5.0, 1.9], [5.0, 2.1], [-2.1, 0.0]]))
    np.testing.assert_array_equal(rows, [0, 1, -1, -1])
    np.testing.assert_array_equal(cols, [0, 0, -1, -1])


# ----- MuJoCo height field --------------------------------------------------------------------------

SMALL = dataclasses.replace(CFG, tile_size_m=2.0, border_m=0.5, platform_size_m=0.6, seed=1)
SMALL_LAYOUT = [["stairs_up", "slope_down"], ["blocks", "rough"]]  # not symmetric: catches x <-> y mix-ups
RADIUS = 0.05
BOX_HALF = 0.05
DT = 0.005


def _floor_spec(**floor) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.timestep = DT
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], contype=0, conaffinity=1, **floor
    )
    return spec


def test_add_to_spec_replaces_the_floor_and_stores_the_heights() -> None:
    grid = TerrainGrid(SMALL, tile_types=SMALL_LAYOUT, tile_difficulty=1.0)
    spec = _floor_spec(condim=4, friction=[0.8, 0.01, 0.001], solref=[0.01, 0.9], priority=1)
    body = spec.worldbody.add_body(name="ball", pos=[0, 0, 1])
    body.add_freejoint()
    body.add_geom(
        name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[RADIUS, 0, 0], contype=0, conaffinity=0
    )
    spec.add_pair(geomname1="ball", geomname2="floor", condim=3)
    sensor = spec.add_sensor(
        name="touch_floor",
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_GEOM,
        objname="ball",
        reftype=mujoco.mjtObj.mjOBJ_GEOM,
        refname="floor",
    )
    sensor.intprm[0], sensor.intprm[2] = 1, 1  # report "found", one slot
    grid.add_to_spec(spec)
    m = spec.compile()
    assert not (m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE).any()
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor") == -1
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "terrain")
    assert m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_HFIELD
    assert (m.geom_contype[gid], m.geom_conaffinity[gid], m.geom_condim[gid], m.geom_priority[gid]) == (
        0,
        1,
        4,
        1,
    )
    np.testing.assert_allclose(m.geom_friction[gid], [0.8, 0.01, 0.001])
    np.testing.assert_allclose(m.geom_solref[gid], [0.01, 0.9])
    ball = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball")
    assert {m.pair_geom1[0], m.pair_geom2[0]} == {ball, gid} and m.sensor_refid[0] == gid
    # What MuJoCo stores: pos.z + elevation * size[2], rows along y, columns along x.
    hid = m.geom_dataid[gid]
    nrow, ncol = m.hfield_nrow[hid], m.hfield_ncol[hid]
    assert (ncol, nrow) == grid.heights.shape
    stored = m.geom_pos[gid, 2] + m.hfield_data.reshape(nrow, ncol) * m.hfield_size[hid, 2]
    np.testing.assert_allclose(stored.T, grid.heights, atol=1e-6)
    np.testing.assert_allclose(m.hfield_size[hid, :2], (np.array(grid.heights.shape) - 1) * 0.1 / 2)
    np.testing.assert_allclose(m.geom_pos[gid, :2] - m.hfield_size[hid, :2], grid.corner_xy)
    with pytest.raises(ValueError, match="already has"):
        grid.add_to_spec(spec)


def _flat_spot(grid: TerrainGrid, row: int, col: int) -> np.ndarray:
    """World xy of a vertex off height 0 whose 3x3 neighbourhood (+-0.1 m) is level: a stair tread
    or a block top, where a 5 cm sphere rests exactly at height + radius."""
    b, n = grid.border_cells, grid.tile_cells
    h = grid.heights
    for ix in range(b + row * n + 1, b + (row + 1) * n - 1):
        for iy in range(b + col * n + 1, b + (col + 1) * n - 1):
            if h[ix, iy] != 0 and np.ptp(h[ix - 1 : ix + 2, iy - 1 : iy + 2]) == 0:
                return grid.corner_xy + np.array([ix, iy]) * grid.horizontal_scale
    raise AssertionError(f"no level spot on tile ({row}, {col})")


@cache
def _drop_scene() -> tuple[mujoco.MjModel, TerrainGrid, dict[str, tuple[np.ndarray, str]]]:
    """2 x 2 tiles of 2 m at difficulty 1 and free bodies dropped 10 cm above chosen spots. They do
    not collide with each other (contype 1, conaffinity 0), only with the terrain (contype 0,
    conaffinity 1, copied from the floor). Spheres rest on level spots; on the slope, a box (high
    friction: it must not slide) rests on the incline and a sphere rolls down into the pit; on rough
    ground a sphere finds a dip."""
    grid = TerrainGrid(SMALL, tile_types=SMALL_LAYOUT, tile_difficulty=1.0)
    tile = SMALL.tile_size_m
    slope_face = grid.origins[0, 1, :2] + [-0.35 * tile, 0.0]  # on the -x face of the slope_down pit
    drops = {
        "stair_tread": (_flat_spot(grid, 0, 0), "sphere"),
        "block_top": (_flat_spot(grid, 1, 0), "sphere"),
        "pit_platform": (grid.origins[0, 1, :2], "sphere"),
        "slope_box": (slope_face, "box"),
        "slope_ball": (slope_face + [0.0, 0.4], "sphere"),
        "rough": (grid.origins[1, 1, :2] + [0.6, 0.5], "sphere"),
    }
    spec = _floor_spec(friction=[1.0, 0.005, 0.0001])
    slope = T.slope_angle_rad(1.0, SMALL)
    for name, (xy, shape) in drops.items():
        body = spec.worldbody.add_body(
            name=name, pos=[xy[0], xy[1], float(grid.height_at(xy)) + 0.1 + RADIUS]
        )
        body.add_freejoint()
        if shape == "sphere":
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[RADIUS, 0, 0], contype=1, conaffinity=0, mass=0.1
            )
        else:  # tilted like the face it lands on (normal (sin a, 0, cos a)), 1 cm above it
            body.pos[2] = float(grid.height_at(xy)) + BOX_HALF / np.cos(slope) + 0.01
            body.quat = [np.cos(slope / 2), 0.0, np.sin(slope / 2), 0.0]
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[BOX_HALF] * 3,
                contype=1,
                conaffinity=0,
                mass=0.1,
                friction=[1.5, 0.005, 0.0001],
            )
    grid.add_to_spec(spec)
    return spec.compile(), grid, drops


def _check_landing(
    m: mujoco.MjModel, grid: TerrainGrid, drops: dict, xpos: np.ndarray, con_pos: np.ndarray, tol: float
) -> None:
    """Bodies at rest on the surface `height_at` describes; every contact point on that surface."""
    assert len(con_pos) >= len(drops), "every body should be touching the terrain"
    np.testing.assert_allclose(con_pos[:, 2], grid.height_at(con_pos[:, :2]), atol=3e-3)
    slope = T.slope_angle_rad(1.0, SMALL)
    for name, (xy, _) in drops.items():
        pos = xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)]
        ground = float(grid.height_at(pos[:2]))
        if name in ("stair_tread", "block_top", "pit_platform"):
            np.testing.assert_allclose(pos[:2], xy, atol=0.03, err_msg=name)  # stayed put
            np.testing.assert_allclose(pos[2], ground + RADIUS, atol=tol, err_msg=name)
            assert abs(ground - grid.height_at(xy)) < 1e-9, name  # still on the same tread / top
        elif name == "slope_box":  # resting on a 0.4 rad incline: centre at half-height / cos
            np.testing.assert_allclose(pos[:2], xy, atol=0.03, err_msg=name)
            np.testing.assert_allclose(pos[2], ground + BOX_HALF / np.cos(slope), atol=tol, err_msg=name)
        else:  # rolled: above the ground, no deeper than its radius allows
            assert ground + 0.5 * RADIUS < pos[2] < ground + RADIUS / np.cos(slope) + tol, name
    assert xpos[1:, 2].min() > -0.5, "something fell through"


def _steps(seconds: float = 1.5) -> int:
    return round(seconds / DT)


def test_native_collision_matches_height_at() -> None:
    m, grid, drops = _drop_scene()
    d = mujoco.MjData(m)
    for _ in range(_steps()):
        mujoco.mj_step(m, d)
    con_pos = np.array([d.contact[i].pos for i in range(d.ncon) if d.contact[i].dist < 0])
    _check_landing(m, grid, drops, d.xpos.copy(), con_pos, tol=0.01)


@pytest.mark.slow
def test_mjx_collision_matches_height_at() -> None:
    """MJX (mujoco-mjx 3.14) collides height fields with spheres, capsules, boxes and meshes (not
    cylinders or ellipsoids); this checks spheres and a box, the shapes robot feet use."""
    jax = pytest.importorskip("jax")
    from mujoco import mjx

    m, grid, drops = _drop_scene()
    mx = mjx.put_model(m)

    @jax.jit
    def rollout(d):
        return jax.lax.scan(lambda d, _: (mjx.step(mx, d), None), d, None, length=_steps())[0]

    out = rollout(mjx.put_data(m, mujoco.MjData(m)))
    contact = out._impl.contact
    dist = np.asarray(contact.dist)
    con_pos = np.asarray(contact.pos)[dist < 0]
    _check_landing(m, grid, drops, np.asarray(out.xpos, dtype=float), con_pos.astype(float), tol=0.01)


# ----- curriculum -----------------------------------------------------------------------------------


def _origins(levels: int = 4, cols: int = 3) -> np.ndarray:
    o = np.zeros((levels, cols, 3))
    o[..., 0] = np.arange(levels)[:, None] * 10.0
    o[..., 1] = np.arange(cols)[None, :] * 100.0
    o[..., 2] = np.arange(levels)[:, None] * 0.1
    return o


def test_curriculum_initial_assignment() -> None:
    cfg = dataclasses.replace(CFG, max_init_level=1)
    cur = TerrainCurriculum(cfg, _origins(), 300)
    assert set(cur.levels) == {0, 1}
    assert np.bincount(cur.columns).tolist() == [100, 100, 100]
    assert cur.columns[0] == 0 and cur.columns[-1] == 2
    free = TerrainCurriculum(dataclasses.replace(CFG, curriculum=False), _origins(), 300)
    assert set(free.levels) == {0, 1, 2, 3}
    high = TerrainCurriculum(dataclasses.replace(CFG, max_init_level=50), _origins(), 300)
    assert high.levels.max() == 3


def test_curriculum_promotes_demotes_clamps_and_wraps() -> None:
    cfg = dataclasses.replace(CFG, tile_size_m=8.0, promote_fraction=0.5, demote_fraction=0.5)
    cur = TerrainCurriculum(cfg, _origins(levels=4), 6, rng=0)
    cur.levels[:] = [1, 1, 1, 0, 3, 2]
    ids = np.arange(6)
    walked = np.array([4.5, 3.0, 1.0, 0.0, 5.0, 4.0])
    asked = np.array([10.0, 5.0, 5.0, 5.0, 10.0, 20.0])
    new = cur.update(ids, walked, asked)
    # 4.5 > 4 (half a tile): up. 3.0 >= 2.5 (half of 5): stays. 1.0 < 2.5: down. 0 at level 0: stays 0.
    # Level 3 promoted past the top (4 levels): a random level. 4.0 is not > 4, and < 10: down.
    assert new[:4].tolist() == [2, 1, 0, 0]
    assert 0 <= new[4] <= 3
    assert new[5] == 1
    np.testing.assert_array_equal(cur.levels, new)
    # Walking further than half a tile promotes even if far short of the command.
    cur.levels[:] = 0
    cur.update(np.array([2]), np.array([4.1]), np.array([100.0]))
    assert cur.levels.tolist() == [0, 0, 1, 0, 0, 0]
    # Wrapping past the top draws from every level.
    wraps = []
    for _ in range(200):
        cur.levels[0] = 3
        wraps.append(int(cur.update(np.array([0]), np.array([9.0]), np.array([1.0]))[0]))
    assert set(wraps) == {0, 1, 2, 3}
    # Spawn points follow the (level, column).
    cur.levels[:] = [0, 1, 2, 3, 0, 1]
    np.testing.assert_allclose(
        cur.origins_for(np.array([3, 5])), [[30.0, 100.0 * cur.columns[3], 0.3], [10.0, 200.0, 0.1]]
    )
    assert cur.origins_for().shape == (6, 3)
    assert cur.mean_level() == pytest.approx(7 / 6)
    # Without the curriculum, levels never move.
    off = TerrainCurriculum(dataclasses.replace(cfg, curriculum=False), _origins(), 6, rng=0)
    before = off.levels.copy()
    off.update(ids, walked, asked)
    np.testing.assert_array_equal(off.levels, before)


def test_curriculum_over_a_grid() -> None:
    grid = TerrainGrid(SMALL, tile_types=SMALL_LAYOUT)
    cur = TerrainCurriculum(SMALL, grid, 4, np.random.default_rng(7))
    np.testing.assert_allclose(cur.origins_for(), grid.origins[cur.levels, cur.columns])
    assert cur.origins_for().shape == (4, 3)


# ----- configs --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["flat", "rough"])
def test_config_group_files_match_the_dataclass(name: str) -> None:
    data = yaml.safe_load((REPO / "configs" / "terrain" / f"{name}.yaml").read_text())
    known = {f.name for f in dataclasses.fields(TerrainConfig)}
    assert set(data) <= known, set(data) - known
    cfg = TerrainConfig(**data)
    assert cfg.name == name
    grid = build_terrain(cfg)
    assert (grid is None) == (name == "flat")
    if grid is not None:
        assert grid.heights.shape == (900, 900)
