"""Sparse terrain: stepping stones, balance beams, gaps, hurdles and high steps as height-field tiles
(their geometry by hand at a known scale, difficulty, validation, grids and tracks of them, the
config files) and the track walk over them (physical sizes, the step off into a pit)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from legged_rl.errors import UserError
from legged_rl.eval import track as TR
from legged_rl.eval.episode import Episode
from legged_rl.terrain import TILE_FUNCTIONS, TerrainConfig, TerrainGrid, build_terrain
from legged_rl.terrain import tiles as T

REPO = Path(__file__).resolve().parents[1]
SPARSE = ["stepping_stones", "balance_beams", "gaps", "hurdles", "high_steps"]
# A track's tile: 4 m at 2.5 cm, a 1 m platform: vertices 0..159, centre 80, platform 60..100.
FINE = TerrainConfig(kind="grid", tile_size_m=4.0, platform_size_m=1.0, horizontal_scale_m=0.025)
N, C, P = 160, 80, 20
DEPTH = -FINE.gap_depth_m


def _rng(seed: int = 3) -> np.random.Generator:
    return np.random.default_rng(seed)


def _runs(mask: np.ndarray) -> list[int]:
    """Lengths of the runs of True in a 1-D mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1))


# ----- every sparse type --------------------------------------------------------------------------


def test_sparse_types_are_registered_with_solid_edges_and_platform() -> None:
    assert set(SPARSE) <= set(TILE_FUNCTIONS)
    assert {"stepping_stones", "balance_beams", "gaps"} == T.PIT_TYPES
    for kind in SPARSE:
        for d in (0.0, 0.5, 1.0):
            h = TILE_FUNCTIONS[kind](d, _rng(), N, FINE)
            assert h.shape == (N, N)
            assert (h[T.platform_mask(N, FINE)] == 0.0).all(), kind
            q = h / FINE.vertical_scale_m
            np.testing.assert_allclose(q, np.round(q), atol=1e-6)
            # Pits are exactly gap_depth deep; everything else is ground at 0 or above it (stone tops
            # within the noise).
            low = h < -FINE.stone_height_noise_m - 1e-9
            assert (h[low] == DEPTH).all(), kind
            assert low.any() == (kind in T.PIT_TYPES), kind
            # Tiles meet on solid ground: the edge vertices along x are never pits.
            assert (h[[0, -1], :] > DEPTH).all() or kind == "balance_beams", kind
        assert TILE_FUNCTIONS[kind](0.3, _rng(), (N, 90), FINE).shape == (N, 90)


def test_same_rng_same_tile_and_the_grid_is_deterministic() -> None:
    for kind in SPARSE:
        np.testing.assert_array_equal(
            TILE_FUNCTIONS[kind](0.6, _rng(5), N, FINE), TILE_FUNCTIONS[kind](0.6, _rng(5), N, FINE)
        )
    a, b = T.stepping_stones(0.6, _rng(5), N, FINE), T.stepping_stones(0.6, _rng(6), N, FINE)
    assert not np.array_equal(a, b)  # other stone heights...
    np.testing.assert_array_equal(a == DEPTH, b == DEPTH)  # ... same stones


# ----- stepping stones ----------------------------------------------------------------------------


def test_stone_sizes_follow_the_config_rounded_to_whole_spacings() -> None:
    # 0.025 m: 50 cm stones / 5 cm gaps at difficulty 0, 20 / 15 at 0.8, 12.5 / 17.5 at 1.
    for d, side, gap in ((0.0, 0.5, 0.05), (0.8, 0.2, 0.15), (1.0, 0.125, 0.175)):
        assert T.stone_side_m(d, FINE) == side
        assert T.stone_gap_m(d, FINE) == gap
    # 0.1 m: 12.5 cm rounds to 1 spacing (0.1 m); a 17.5 cm gap to 2 (0.2 m); a 5 cm gap is at least 2.
    coarse = TerrainConfig()
    assert (T.stone_side_m(1.0, coarse), T.stone_gap_m(1.0, coarse)) == (0.1, 0.2)
    assert T.stone_gap_m(0.0, coarse) == 0.2
    with pytest.raises(ValueError, match="difficulty"):
        T.stone_side_m(1.2, FINE)


def test_stepping_stones_geometry_by_hand() -> None:
    # Difficulty 0.8: stones 9 vertices (8 spacings = 0.2 m top), gaps 5 vertices (6 spacings = 0.15 m
    # opening), period 14. Along x a gap starts right past the platform's +x edge (vertex 101); along
    # y a gap is centred on the centre line (vertices 78..82), stones from 83.
    h = T.stepping_stones(0.8, _rng(), N, FINE)
    row = h[:, 83]  # along x, over the first row of stones on the +y side
    assert (row[101:106] == DEPTH).all() and (row[115:120] == DEPTH).all()
    assert np.ptp(row[106:115]) == 0.0 and abs(row[106]) <= FINE.stone_height_noise_m
    assert row[105] == DEPTH and row[115] == DEPTH  # a stone is exactly 106..114
    col = h[110, :]  # along y, over the first column of stones past the platform
    assert (col[78:83] == DEPTH).all() and col[77] > DEPTH and col[83] > DEPTH
    assert (col[83:92] > DEPTH).all() and col[92] == DEPTH
    assert (h[101:106, :][:, 40:120] == DEPTH).all()  # a whole gap across, past the platform
    # Stone tops scatter within +-noise (one height per stone), on the vertical scale.
    tops = h[h > DEPTH]
    assert np.abs(tops).max() <= FINE.stone_height_noise_m and np.ptp(tops) > 0.01
    # Along any line through stones (x or y, the -x side and the tile's edges included) no gap is
    # wider than 5 vertices.
    stone_rows = [i for i in range(N) if (i - 78) % 14 >= 5]
    stone_cols = [i for i in range(N) if (i - 101) % 14 >= 5]
    for line in [*h[:, stone_rows].T, *h[stone_cols]]:
        assert max(_runs(line == DEPTH), default=0) <= 5
    # The outer ring is ground at 0; the edge strips take what is left of a period.
    assert (h[[0, -1], :] == 0.0).all() and (h[:, [0, -1]] == 0.0).all()


def test_stepping_stones_get_smaller_and_further_apart_with_difficulty() -> None:
    ds = np.linspace(0.0, 1.0, 11)
    sides = [T.stone_side_m(d, FINE) for d in ds]
    gaps_m = [T.stone_gap_m(d, FINE) for d in ds]
    assert np.all(np.diff(sides) <= 0) and sides[-1] < sides[0]
    assert np.all(np.diff(gaps_m) >= 0) and gaps_m[-1] > gaps_m[0]
    pit_share = [(T.stepping_stones(d, _rng(), N, FINE) == DEPTH).mean() for d in ds]
    assert pit_share[-1] > 3 * pit_share[0]


# ----- balance beams, gaps, hurdles, high steps ---------------------------------------------------


def test_pits_deepen_with_difficulty_from_gap_min_depth() -> None:
    # 5 cm deep at difficulty 0 (a crack to stumble into), 1 m at 1, linear between; the solid tops
    # and the pits' layout do not change. Unset (0), every pit is 1 m deep.
    ramp = dataclasses.replace(FINE, gap_min_depth_m=0.05, stone_height_noise_m=0.0)
    for kind in sorted(T.PIT_TYPES):
        for difficulty, depth in [(0.0, 0.05), (0.5, 0.525), (1.0, 1.0)]:
            assert T.pit_depth_m(difficulty, ramp) == pytest.approx(depth)
            heights = TILE_FUNCTIONS[kind](difficulty, _rng(), N, ramp)
            deep = TILE_FUNCTIONS[kind](difficulty, _rng(), N, dataclasses.replace(ramp, gap_min_depth_m=0.0))
            assert heights.min() == pytest.approx(-depth)
            np.testing.assert_array_equal(heights < -0.01, deep < -0.01)
            np.testing.assert_array_equal(heights[heights > -0.01], deep[deep > -0.01])
    assert T.pit_depth_m(0.0, FINE) == FINE.gap_depth_m


def test_balance_beams_geometry_by_hand() -> None:
    assert [T.beam_width_m(d, FINE) for d in (0.0, 1.0)] == [0.6, 0.15]
    # Difficulty 1: 7 vertices (0.15 m top) centred on vertex 80, more every 40 vertices (1 m).
    h = T.balance_beams(1.0, _rng(), N, FINE)
    for x in (10, 110, 159):  # off the platform: the beam's cross-section
        line = h[x]
        assert (line[77:84] == 0.0).all() and line[76] == DEPTH and line[84] == DEPTH
        assert (line[37:44] == 0.0).all() and (line[117:124] == 0.0).all()
        assert _runs(line == 0.0) == [7, 7, 7]
    np.testing.assert_array_equal(h[10], h[150])  # beams run along x: the same section off the platform
    widths = [max(_runs(T.balance_beams(d, _rng(), N, FINE)[10] == 0.0)) for d in np.linspace(0, 1, 6)]
    assert np.all(np.diff(widths) <= 0) and widths[0] == 25 and widths[-1] == 7


def test_gaps_geometry_by_hand() -> None:
    assert [T.gap_width_m(d, FINE) for d in (0.0, 0.5, 1.0)] == [0.05, 0.225, 0.4]
    # Difficulty 0.5: a 0.225 m opening (8 pit vertices), then a 0.6 m strip (25 vertices); period 33.
    # +x: pit at 101..108, strip 109..133; the next period would end past vertex 158: solid.
    h = T.gaps(0.5, _rng(), N, FINE)
    assert (h == h[:, :1]).all()  # transverse: the same along y
    line = h[:, 0]
    assert (line[101:109] == DEPTH).all() and line[100] == 0.0 and (line[109:] == 0.0).all()
    # -x mirrors +x: pit at 52..59 (past the platform's edge at 60), solid beyond.
    np.testing.assert_array_equal(np.flatnonzero(line == DEPTH), [*range(52, 60), *range(101, 109)])
    # On an 8 m tile at 0.1 m (2 m platform, half 10): difficulty 1 is 0.4 m (3 pit vertices) then
    # 0.6 m (7 vertices): per side, 2 whole periods of 10 in 28 vertices.
    coarse = TerrainConfig(kind="grid")
    line = T.gaps(1.0, _rng(), 80, coarse)[:, 40]
    # (-x: past the platform's edge at vertex 29, mirrored).
    assert np.flatnonzero(line < 0).tolist() == [
        *range(17, 20),
        *range(27, 30),
        *range(51, 54),
        *range(61, 64),
    ]
    widths = [T.gap_width_m(d, FINE) for d in np.linspace(0, 1, 11)]
    assert np.all(np.diff(widths) >= 0) and widths[-1] > widths[0]


def test_hurdles_geometry_by_hand() -> None:
    assert T.hurdle_height_m(0.0, FINE) == 0.02 and T.hurdle_height_m(1.0, FINE) == 0.2
    # Bars with a 0.05 m top (3 vertices) at the end of each 0.7 m period (28 vertices) outward from
    # the platform: +x at 126..128 and 154..156, -x mirrored at 32..34 and 4..6.
    h = T.hurdles(1.0, _rng(), N, FINE)
    assert (h == h[:, :1]).all()
    line = h[:, 0]
    bars = [*range(4, 7), *range(32, 35), *range(126, 129), *range(154, 157)]
    np.testing.assert_array_equal(np.flatnonzero(line), bars)
    assert (line[bars] == 0.2).all()
    heights = [T.hurdles(d, _rng(), N, FINE).max() for d in np.linspace(0, 1, 6)]
    assert np.all(np.diff(heights) > 0)


def test_high_steps_geometry_by_hand() -> None:
    assert T.high_step_height_m(0.5, FINE) == 0.175
    # A 1 m top (41 vertices) centred in the 58 vertices between the platform and the +x edge vertex
    # (8 flat before, 9 after) and in the 59 on the -x side: 109..149 and 10..50.
    h = T.high_steps(0.5, _rng(), N, FINE)
    assert (h == h[:, :1]).all()
    line = h[:, 0]
    np.testing.assert_array_equal(np.flatnonzero(line), [*range(10, 51), *range(109, 150)])
    assert (line[line > 0] == 0.175).all()
    assert np.abs(np.diff(line)).max() == 0.175  # one step up, one down: a single large stair
    # A tile too small for the plateau shortens it, keeping a flat vertex on both sides.
    small = dataclasses.replace(FINE, tile_size_m=2.0, high_step_depth_m=5.0)
    line = T.high_steps(1.0, _rng(), 80, small)[:, 0]
    assert line[0] == line[-1] == 0.0 and line[1] == 0.0 and line[-2] == 0.0 and line.max() == 0.3
    heights = [T.high_step_height_m(d, FINE) for d in np.linspace(0, 1, 6)]
    assert np.all(np.diff(heights) > 0)


# ----- validation ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kind", "change", "needle"),
    [
        ("stepping_stones", {"stone_min_side_m": 0.6}, "stone_min_side_m"),
        ("stepping_stones", {"stone_min_gap_m": 0.0}, "stone_min_gap_m"),
        ("stepping_stones", {"gap_depth_m": 0.0}, "gap_depth_m"),
        ("stepping_stones", {"stone_height_noise_m": 1.5}, "stone_height_noise_m"),
        ("stepping_stones", {"gap_min_depth_m": 1.5}, "gap_min_depth_m"),
        ("gaps", {"gap_min_depth_m": -0.1}, "gap_min_depth_m"),
        ("stepping_stones", {"gap_min_depth_m": 0.05, "stone_height_noise_m": 0.06}, "stone_height_noise_m"),
        ("stepping_stones", {"stone_max_side_m": float("nan")}, "stone_max_side_m"),
        ("balance_beams", {"beam_spacing_m": 0.5}, "beam_spacing_m"),
        ("balance_beams", {"beam_min_width_m": -0.1}, "beam_min_width_m"),
        ("gaps", {"gap_max_width_m": 0.01}, "gap_max_width_m"),
        ("gaps", {"gap_spacing_m": 0.0}, "gap_spacing_m"),
        ("hurdles", {"hurdle_min_height_m": -0.01}, "hurdle_min_height_m"),
        ("hurdles", {"hurdle_spacing_m": 0.05}, "hurdle_spacing_m"),
        ("hurdles", {"hurdle_thickness_m": -1.0}, "hurdle_thickness_m"),
        ("high_steps", {"high_step_depth_m": 0.0}, "high_step_depth_m"),
        ("high_steps", {"high_step_max_height_m": 0.01}, "high_step_max_height_m"),
    ],
)
def test_bad_sparse_settings_are_refused(kind: str, change: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        TILE_FUNCTIONS[kind](0.5, _rng(), N, dataclasses.replace(FINE, **change))
    with pytest.raises(ValueError, match=needle):
        TerrainGrid.track(dataclasses.replace(FINE, **change), kind, num_tiles=2)


def test_defaults_are_valid_and_bad_difficulty_is_refused() -> None:
    cfg = TerrainConfig()
    for kind in SPARSE:
        TILE_FUNCTIONS[kind](1.0, _rng(), 80, cfg)
        with pytest.raises(ValueError, match="difficulty"):
            TILE_FUNCTIONS[kind](-0.1, _rng(), 80, cfg)


# ----- grids, tracks and configs ------------------------------------------------------------------


def test_a_grid_of_sparse_tiles_and_height_at() -> None:
    cfg = dataclasses.replace(FINE, border_m=0.5)
    grid = TerrainGrid(
        cfg, tile_types=[["stepping_stones", "gaps"], ["balance_beams", "hurdles"]], tile_difficulty=0.8
    )
    b, hs = grid.border_cells, grid.horizontal_scale
    assert grid.heights.shape == (2 * N + 2 * b, 2 * N + 2 * b)
    np.testing.assert_allclose(grid.origins[..., 2], 0.0)

    def world(row: int, col: int, ix: float, iy: float) -> np.ndarray:
        return grid.corner_xy + (b + np.array([row * N + ix, col * N + iy])) * hs

    # Stepping stones (tile 0, 0): a stone spans vertices 106..114 x 83..91; its centre reads its top,
    # a point half a spacing into the gap before it the pit's bottom.
    stone = grid.heights[b + 110, b + 87]
    assert abs(stone) <= cfg.stone_height_noise_m
    assert grid.height_at(world(0, 0, 110, 87)) == pytest.approx(stone)
    assert grid.height_at(world(0, 0, 110.5, 87.5)) == pytest.approx(stone)  # flat top between vertices
    assert grid.height_at(world(0, 0, 103.5, 87.0)) == pytest.approx(DEPTH)
    assert grid.height_at(world(0, 0, 110.0, 80.0)) == pytest.approx(DEPTH)  # the centre-line gap
    # Gaps (tile 0, 1) at 0.8: 0.33 m (12 pit vertices) from 101; the strip after it at 0.
    assert grid.height_at(world(0, 1, 106.0, 40.3)) == pytest.approx(DEPTH)
    assert grid.height_at(world(0, 1, 120.0, 40.3)) == pytest.approx(0.0)
    # Beams (tile 1, 0): on the centre beam 0, beside it the pit.
    assert grid.height_at(world(1, 0, 130.0, 80.0)) == pytest.approx(0.0)
    assert grid.height_at(world(1, 0, 130.0, 95.0)) == pytest.approx(DEPTH)
    # Hurdles (tile 1, 1): a bar's top.
    assert grid.height_at(world(1, 1, 127.0, 50.0)) == pytest.approx(T.hurdle_height_m(0.8, cfg))


def test_track_of_stepping_stones_builds() -> None:
    settings = TR.TrackSettings(types=["stepping_stones"], num_tiles=6)
    cfg = TR.track_config("stepping_stones", settings)
    assert cfg.horizontal_scale_m == TR.FINE_SCALE_M and cfg.platform_size_m == 1.0
    assert TR.track_config("rough", settings).horizontal_scale_m == 0.1  # the others as before
    grid = TerrainGrid.track(cfg, "stepping_stones", num_tiles=6)
    assert grid.tile_types.shape == (6, 1) and grid.heights.shape == (6 * 160 + 400, 160 + 400)
    np.testing.assert_allclose(grid.origins[:, 0, :2], [[4.0 * i, 0.0] for i in range(6)])
    np.testing.assert_allclose(grid.origins[:, 0, 2], 0.0)
    assert grid.heights.min() == DEPTH
    # Along the line of the +y stones, the walk meets no gap wider than its tile's.
    line = grid.heights[:, grid.border_cells + 80 + 5]
    assert max(_runs(line == DEPTH)) <= round(T.stone_gap_m(1.0, cfg) / cfg.horizontal_scale_m) - 1
    # The MuJoCo height field stores it.
    spec = mujoco.MjSpec()
    grid.add_to_spec(spec)
    m = spec.compile()
    assert (m.hfield_ncol[0], m.hfield_nrow[0]) == grid.heights.shape
    for kind in SPARSE:
        TerrainGrid.track(TR.track_config(kind, settings), kind, num_tiles=2)


@pytest.mark.parametrize(("name", "shape"), [("stepping_stones", (2560, 2080)), ("sparse", (2560, 2560))])
def test_sparse_config_files_build(name: str, shape: tuple[int, int]) -> None:
    data = yaml.safe_load((REPO / "configs" / "terrain" / f"{name}.yaml").read_text())
    known = {f.name for f in dataclasses.fields(TerrainConfig)}
    assert set(data) <= known, set(data) - known
    cfg = TerrainConfig(**data)
    assert cfg.name == name and cfg.horizontal_scale_m == 0.025
    grid = build_terrain(cfg)
    assert grid.heights.shape == shape
    columns = list(grid.tile_types[0])
    if name == "stepping_stones":
        assert columns.count("stepping_stones") == 6 and columns.count("flat") == 2
    else:
        assert set(columns) == {"flat", *SPARSE}
    # Level 7 of 10 (difficulty 0.78): the 20 cm stones with 15 cm gaps.
    d = grid.tile_difficulty[7, 0]
    assert (T.stone_side_m(d, cfg), T.stone_gap_m(d, cfg)) == (0.2, 0.15)


# ----- the track walk -----------------------------------------------------------------------------


def test_physical_difficulty_of_the_sparse_types() -> None:
    cfg = FINE
    assert TR.physical_difficulty(cfg, "stepping_stones", 0.8) == {"stone_side_m": 0.2, "stone_gap_m": 0.15}
    assert TR.physical_difficulty(cfg, "balance_beams", 1.0) == {"beam_width_m": 0.15}
    assert TR.physical_difficulty(cfg, "gaps", 0.5) == {"gap_width_m": 0.225}
    assert TR.physical_difficulty(cfg, "hurdles", 1.0) == {"hurdle_height_m": 0.2}
    assert TR.physical_difficulty(cfg, "high_steps", 0.5) == {"step_height_m": 0.175}
    assert TR.physical_difficulty(cfg, "stairs_up", 1.0) == {"step_height_m": pytest.approx(0.2)}


def test_track_settings_refuse_unknown_types_and_huge_fine_tracks() -> None:
    with pytest.raises(UserError, match="unknown track types"):
        TR.TrackSettings(types=["lava"])
    big = {"num_tiles": 100, "tile_size_m": 20.0, "speed_mps": 2.0}
    TR.TrackSettings(types=["rough"], **big)  # the largest coarse track
    with pytest.raises(UserError, match="height samples"):
        TR.TrackSettings(types=["stepping_stones"], **big)
    TR.TrackSettings(types=SPARSE)  # the default 6 tiles of 4 m are fine


class _Body:
    """The little a track scorer reads of a robot: a model, its data and the base position."""

    def __init__(self, terrain: TerrainGrid) -> None:
        spec = mujoco.MjSpec()
        spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
        body = spec.worldbody.add_body(name="base", pos=[0, 0, 0.3])
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.05, 0.05], contype=1, conaffinity=0)
        foot = body.add_body(name="foot", pos=[0.1, 0.0, -0.25])
        foot.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0], contype=1, conaffinity=0)
        # A visual geom far below the base: not a collision geom, so never a step off.
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], pos=[0, 0, -2], contype=0, conaffinity=0
        )
        terrain.add_to_spec(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)

    def place(self, x: float, z: float) -> None:
        self.data.qpos[:3] = [x, 0.0, z]
        mujoco.mj_forward(self.model, self.data)

    def base_position(self) -> np.ndarray:
        return self.data.qpos[:3].copy()


def _episode(outcome: str) -> Episode:
    return Episode(index=0, steps=10, outcome=outcome, pushes=0, survival_time_s=0.2)


def test_a_step_into_a_pit_ends_the_walk_as_a_fall() -> None:
    settings = TR.TrackSettings(types=["gaps"], num_tiles=2)
    cfg = TR.track_config("gaps", settings)
    grid = TerrainGrid.track(cfg, "gaps", num_tiles=2)
    robot = _Body(grid)
    progress = TR.TrackProgressScorer(grid, cfg, "gaps")
    schedule = TR.TrackSchedule(progress, 0.5, 1.0, float(grid.tile_bounds_x[-1]))
    robot.place(0.0, 0.3)
    progress.reset(robot)
    assert progress.step_off_z_m == pytest.approx(-(cfg.stone_height_noise_m + TR.STEP_OFF_DEPTH_M))
    # Standing (the foot's centre 5 cm up), or a foot dipped 4 cm below the top: still walking.
    for z in (0.3, 0.3 - 0.04 - 0.05):
        robot.place(0.4, z)
        progress.after_step(robot, 0)
        assert not progress.stepped_off and not schedule.done(robot)
    # The foot's centre 8 cm below the top: stepped off; the schedule ends the walk, scored a fall.
    robot.place(0.45, 0.3 - 0.05 - 0.08)
    progress.after_step(robot, 1)
    assert progress.stepped_off and schedule.done(robot)
    score = progress.score(_episode("finished"))
    assert score["outcome"] == "fell" and score["stepped_off"] and score["distance_m"] == pytest.approx(0.45)
    # Once seen it stays; a reset clears it.
    robot.place(0.5, 0.3)
    progress.after_step(robot, 2)
    assert progress.stepped_off
    progress.reset(robot)
    assert not progress.stepped_off
    assert progress.score(_episode("finished"))["outcome"] == "finished"
    # Types without pits never step off (the same low foot on hurdles is just low).
    hurdles = TR.TrackProgressScorer(grid, cfg, "hurdles")
    hurdles.reset(robot)
    robot.place(0.45, 0.3 - 0.05 - 0.3)
    hurdles.after_step(robot, 0)
    assert hurdles.step_off_z_m is None and not hurdles.stepped_off
    assert len(TR.colliding_robot_geoms(robot.model)) == 2  # the box and the foot, not the visual one


def test_a_course_of_one_stone_size_has_those_stones_on_every_tile() -> None:
    """`course_terrain` with equal difficulty ends: every tile has the same side and gap (the
    stones' success table at one size); the sizes' refusals are one line each."""
    settings = TR.TrackSettings(
        types=["stepping_stones"],
        num_tiles=3,
        difficulty_range=(0.0, 0.0),
        terrain=TR.course_terrain(0.2, 0.15),
    )
    cfg = TR.track_config("stepping_stones", settings)
    assert TR.physical_difficulty(cfg, "stepping_stones", 0.0) == {"stone_side_m": 0.2, "stone_gap_m": 0.15}
    grid = TerrainGrid.track(cfg, "stepping_stones", num_tiles=3, difficulty_range=(0.0, 0.0))
    tile = round(cfg.tile_size_m / cfg.horizontal_scale_m)
    rows = [grid.heights[grid.border_cells + i * tile : grid.border_cells + (i + 1) * tile] for i in range(3)]
    pits = [r == DEPTH for r in rows]  # the same 15 cm gaps around 20 cm stones on every tile
    assert pits[0].any() and all(np.array_equal(p, pits[0]) for p in pits[1:])
    for bad, words in (
        ({"difficulty_range": (0.5, 0.2)}, "difficulty range"),
        ({"difficulty_range": (0.0, 2.0)}, "difficulty range"),
        ({"terrain": {"stone_size": 0.2}}, "not a size of the terrain"),
        ({"terrain": {"tile_size_m": 9.0}}, "not a size of the terrain"),  # the track's own
        ({"terrain": {"stone_min_side_m": -0.1}}, "must be a finite number >= 0"),
    ):
        with pytest.raises(UserError, match=words) as err:
            TR.TrackSettings(types=["stepping_stones"], **bad)
        assert "\n" not in str(err.value)
    inverted = TR.TrackSettings(types=["stepping_stones"], terrain={"stone_min_side_m": 0.6})  # min > max
    with pytest.raises(UserError, match="the stepping_stones track cannot be built: stone_min_side_m"):
        TR.walk_track(
            REPO / "assets/policies/velocity_flat_quadruped/policy.onnx", None, "stepping_stones", inverted
        )


def test_a_flat_ground_policy_steps_off_the_stepping_stones() -> None:
    """End to end on the shipped blind flat-ground quadruped: it wedges a foot into the first 5 cm
    cracks, and the walk ends right there as a fall (not at the time limit)."""
    policy = REPO / "assets/policies/velocity_flat_quadruped/policy.onnx"
    settings = TR.TrackSettings(types=["stepping_stones"], num_tiles=2)
    walk = TR.walk_track(policy, None, "stepping_stones", settings)
    assert walk["terrain"] == "stepping_stones" and walk["stepped_off"] and walk["outcome"] == "fell"
    assert not walk["crossed"]
    assert walk["distance_m"] < 4.0 and walk["difficulty_passed"] is None
