"""The rough-terrain sim2sim check: walk a seeded track of rising difficulty, report how far it got.

For each terrain type a track of tiles along +x, difficulty rising from 0 to 1, replaces the target
model's floor; the policy walks forward at a fixed speed while a heading controller holds it on +x
(as a joystick user would): the shared rollout loop with a `HeadingSchedule`, pushes, and the
scorers below. Velocity policies only. Reported: the highest difficulty among the tiles fully
crossed, and what that difficulty means physically (step height, slope, bump amplitude, stone side
and gap, beam width, gap width, hurdle height), as built on the track.

The sparse types (stepping stones, balance beams, gaps, hurdles, high steps) are built at a finer
horizontal scale (`FINE_SCALE_M`) than the others. On the types with pits (stones, beams, gaps) a
walk also ends once the robot steps off into a pit (`STEP_OFF_DEPTH_M`): a fall, whether or not the
base height or tilt says so (over a pit a base reads tall: its height is taken above the pit's bottom).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import mujoco
import numpy as np

from legged_rl.contract.rules import is_int, is_number
from legged_rl.errors import UserError
from legged_rl.eval.episode import Episode
from legged_rl.eval.kinds import require_kind
from legged_rl.eval.perturbation import Perturbation, PerturbationError
from legged_rl.eval.robot import Robot, root_body
from legged_rl.eval.rollout import Pushes, rollout
from legged_rl.eval.scorers import EstimateScorer, Scorer
from legged_rl.eval.sim2sim import (
    Sim2Sim,
    check_duration,
    check_out_dir,
    check_seed,
    make_out_dir,
    report_name,
    write_report,
)
from legged_rl.eval.velocity import HeadingSchedule, VelocityScorer
from legged_rl.eval.video import VideoRecorder, aborted_on_error, map_attention_markers
from legged_rl.terrain import TILE_FUNCTIONS, TerrainConfig, TerrainGrid, tiles


def _default_types() -> list[str]:
    return ["rough", "slope_up", "stairs_up", "stairs_down", "blocks"]


@dataclass
class TrackSettings:
    types: list[str] = field(default_factory=_default_types)
    num_tiles: int = 6
    """Tiles per track; difficulty rises linearly from 0 (first) to 1 (last)."""
    tile_size_m: float = 4.0
    speed_mps: float = 0.5
    heading_gain: float = 1.0
    """Yaw-rate command per radian of heading error (clipped to +-1 rad/s)."""
    seed: int = 0
    push_interval_s: float = 0.0
    """Seconds between base-velocity kicks; 0 turns them off."""
    push_speed_mps: float = 0.5
    """Size of each kick: this planar speed added to the base, in a seeded random direction."""
    map_noise_m: float = 0.0
    map_dropout: float = 0.0
    map_drift_m: float = 0.0
    """An elevation-map policy's map errors on the walk (`Perturbation`'s): the robustness of the map."""
    difficulty_range: tuple[float, float] = (0.0, 1.0)
    """The first and last tiles' difficulty; equal ends give a course of one difficulty."""
    terrain: dict[str, float] = field(default_factory=dict)
    video: bool = False
    """Film each walk (`track_<type>.mp4` beside the report), an attention policy's map weights drawn."""
    """TerrainConfig sizes for the track, e.g. a stone side and gap of its own (the same min and max:
    `course_terrain`) for a success rate at one stone size."""

    def __post_init__(self) -> None:
        """Refuse in one line what would crash the walk, never end it, or build a huge height field."""
        check_seed(self.seed)
        if not (isinstance(self.types, list) and self.types and all(isinstance(t, str) for t in self.types)):
            raise UserError(f"track types are {self.types!r}; they must be a list of terrain type names")
        unknown = sorted(set(self.types) - set(TILE_FUNCTIONS))
        if unknown:
            raise UserError(f"unknown track types {unknown}; known: {', '.join(sorted(TILE_FUNCTIONS))}")
        if not (is_int(self.num_tiles) and 1 <= self.num_tiles <= MAX_TILES):
            raise UserError(
                f"track num_tiles is {self.num_tiles!r}; it must be a whole number in [1, {MAX_TILES}]"
            )
        if not (is_number(self.tile_size_m) and 0 < self.tile_size_m <= MAX_TILE_SIZE_M):
            raise UserError(
                f"track tile size is {self.tile_size_m!r} m; it must be in (0, {MAX_TILE_SIZE_M:g}] m"
            )
        if not (is_number(self.speed_mps) and self.speed_mps > 0):
            raise UserError(f"track speed is {self.speed_mps!r} m/s; it must be a finite number > 0")
        for name in ("heading_gain", "push_interval_s", "push_speed_mps"):
            if not (is_number(getattr(self, name)) and getattr(self, name) >= 0):
                raise UserError(f"track {name} is {getattr(self, name)!r}; it must be a finite number >= 0")
        check_duration(self.time_limit_s, "the walk's time limit (twice the track's length over the speed)")
        lo_hi = self.difficulty_range
        if not (
            isinstance(lo_hi, (tuple, list))
            and len(lo_hi) == 2
            and all(is_number(d) for d in lo_hi)
            and 0 <= lo_hi[0] <= lo_hi[1] <= 1
        ):
            raise UserError(
                f"track difficulty range is {lo_hi!r}; it must be [lo, hi] with 0 <= lo <= hi <= 1"
            )
        sizes = {f.name for f in fields(TerrainConfig) if f.type == "float"} - TRACK_OWN_FIELDS
        if not isinstance(self.terrain, dict):
            raise UserError(f"track terrain is {self.terrain!r}; it must map terrain sizes to numbers")
        for key, value in self.terrain.items():
            if key not in sizes:
                raise UserError(
                    f"track terrain key {key!r} is not a size of the terrain; known: {sorted(sizes)}"
                )
            if not (is_number(value) and value >= 0):
                raise UserError(f"track terrain {key} is {value!r}; it must be a finite number >= 0")
        for kind in self.types:
            check_track_size(kind, self)
        try:
            Perturbation(
                map_noise_m=self.map_noise_m, map_dropout=self.map_dropout, map_drift_m=self.map_drift_m
            )
        except PerturbationError as err:
            raise UserError(f"track {err}") from err

    @property
    def time_limit_s(self) -> float:
        """A walk times out at twice the time the whole track takes at the commanded speed."""
        return 2.0 * self.num_tiles * self.tile_size_m / self.speed_mps


MAX_TILES = 100
MAX_TILE_SIZE_M = 20.0
MAX_TRACK_VERTICES = (MAX_TILES * 200 + 100) * (200 + 100)
"""Bounds on the track: its height field has (tiles x size + 2 x 5 m border) / scale x (size + 10 m)
/ scale vertices; at most what 100 tiles of 20 m at TerrainConfig's 0.1 m scale have (6 million;
at the fine scale, fewer or smaller tiles)."""
TRACK_OWN_FIELDS = frozenset(
    {"tile_size_m", "horizontal_scale_m", "platform_size_m", "promote_fraction", "demote_fraction"}
)
"""TerrainConfig numbers a track sets itself (or that only a training curriculum reads)."""
FINE_SCALE_M = 0.025
"""Spacing of the height samples on a track of a `FINE_TYPES` type: the stepping stones' 12.5 cm to
50 cm and the gaps' 5 cm (their default ranges) are whole multiples of it, and a pit's wall, which
slopes over one spacing, stands nearly vertical (1 m deep over 2.5 cm)."""
FINE_TYPES = frozenset({"stepping_stones", "balance_beams", "gaps", "hurdles", "high_steps"})
"""The sparse types, built at `FINE_SCALE_M`; the others keep TerrainConfig's 0.1 m."""
STEP_OFF_DEPTH_M = 0.05
"""On a type with pits (`tiles.PIT_TYPES`), a walk has stepped off into a gap once the centre of one
of the robot's colliding geoms is this far below the lowest solid top (0 minus the stones' height
noise): a foot on a top or pressed against its edge never is (its centre is at most its radius below
the top); one that slipped off a stone or into a crack soon is."""


def track_config(kind: str, settings: TrackSettings) -> TerrainConfig:
    """The terrain of a `kind` track: TerrainConfig's difficulty ranges, the settings' tile size and
    seed, a 1 m spawn platform, and the fine scale for a sparse type."""
    scale = FINE_SCALE_M if kind in FINE_TYPES else TerrainConfig.horizontal_scale_m
    return TerrainConfig(
        kind="grid",
        tile_size_m=settings.tile_size_m,
        platform_size_m=1.0,
        seed=settings.seed,
        horizontal_scale_m=scale,
        **{k: float(v) for k, v in settings.terrain.items()},
    )


def course_terrain(stone_side_m: float, stone_gap_m: float) -> dict[str, float]:
    """`TrackSettings.terrain` for stepping stones of one side and gap on every tile."""
    return {
        "stone_min_side_m": stone_side_m,
        "stone_max_side_m": stone_side_m,
        "stone_min_gap_m": stone_gap_m,
        "stone_max_gap_m": stone_gap_m,
    }


def check_track_size(kind: str, settings: TrackSettings) -> None:
    """Refuse a track whose height field would be larger than `MAX_TRACK_VERTICES`."""
    cfg = track_config(kind, settings)
    tile, border = cfg.tile_size_m / cfg.horizontal_scale_m, 2 * cfg.border_m / cfg.horizontal_scale_m
    vertices = (settings.num_tiles * tile + border) * (tile + border)
    if vertices > MAX_TRACK_VERTICES:
        raise UserError(
            f"a {kind} track of {settings.num_tiles} tiles of {settings.tile_size_m:g} m at a "
            f"{cfg.horizontal_scale_m:g} m scale would have {vertices:.3g} height samples; at most "
            f"{MAX_TRACK_VERTICES:.3g}: use fewer or smaller tiles"
        )


def physical_difficulty(cfg: TerrainConfig, kind: str, difficulty: float) -> dict[str, float]:
    """What a difficulty value means for one terrain type, in physical units (a sparse type's sizes
    as built at `cfg`'s scale, rounded to whole vertex spacings)."""

    def lerp(lo: float, hi: float) -> float:
        return lo + difficulty * (hi - lo)

    if kind == "rough":
        return {"bump_amplitude_m": lerp(cfg.rough_min_amplitude_m, cfg.rough_max_amplitude_m)}
    if kind.startswith("slope"):
        return {"slope_deg": float(np.degrees(lerp(cfg.slope_min_rad, cfg.slope_max_rad)))}
    if kind.startswith("stairs"):
        return {"step_height_m": lerp(cfg.stair_min_height_m, cfg.stair_max_height_m)}
    if kind == "blocks":
        return {"block_height_m": lerp(cfg.block_min_height_m, cfg.block_max_height_m)}
    if kind == "stepping_stones":
        return {
            "stone_side_m": tiles.stone_side_m(difficulty, cfg),
            "stone_gap_m": tiles.stone_gap_m(difficulty, cfg),
        }
    if kind == "balance_beams":
        return {"beam_width_m": tiles.beam_width_m(difficulty, cfg)}
    if kind == "gaps":
        return {"gap_width_m": tiles.gap_width_m(difficulty, cfg)}
    if kind == "hurdles":
        return {"hurdle_height_m": tiles.hurdle_height_m(difficulty, cfg)}
    if kind == "high_steps":
        return {"step_height_m": tiles.high_step_height_m(difficulty, cfg)}
    return {}


def colliding_robot_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms of the robot (the floating base's kinematic tree) that collide with anything."""
    robot = model.body_rootid[model.geom_bodyid] == root_body(model)
    colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    return np.flatnonzero(robot & colliding)


class TrackProgressScorer(Scorer):
    """How far along the track a walk got: the highest difficulty among the tiles fully crossed,
    and what that difficulty means physically. On a type with pits it also watches for a step off
    into one (`STEP_OFF_DEPTH_M`); the walk's schedule then ends it, and it is scored a fall there."""

    def __init__(self, grid: TerrainGrid, cfg: TerrainConfig, kind: str) -> None:
        self.grid, self.cfg, self.kind = grid, cfg, kind
        self.x_m = 0.0
        self.step_off_z_m = (
            -(cfg.stone_height_noise_m + STEP_OFF_DEPTH_M) if kind in tiles.PIT_TYPES else None
        )
        """World height below which a robot geom's centre is in a pit; None: the type has none."""
        self.stepped_off = False
        self.geoms = np.zeros(0, dtype=int)

    def reset(self, robot: Robot) -> None:
        self.x_m = float(robot.base_position()[0])
        self.stepped_off = False
        self.geoms = colliding_robot_geoms(robot.model)

    def after_step(self, robot: Robot, step: int) -> None:
        self.x_m = float(robot.base_position()[0])
        if self.step_off_z_m is not None and not self.stepped_off and self.geoms.size:
            self.stepped_off = bool(robot.data.geom_xpos[self.geoms, 2].min() < self.step_off_z_m)

    def score(self, episode: Episode) -> dict:
        passed = float(self.grid.difficulty_passed(self.x_m))
        outcome = "fell" if self.stepped_off else episode.outcome
        return {
            "terrain": self.kind,
            "outcome": outcome,
            "crossed": outcome == "finished",  # the end reached, with no fall or step off
            "stepped_off": self.stepped_off,
            "distance_m": self.x_m,
            "difficulty_passed": None if np.isnan(passed) else passed,
            "passed_means": {} if np.isnan(passed) else physical_difficulty(self.cfg, self.kind, passed),
        }


class TrackSchedule(HeadingSchedule):
    """The heading walk, which also ends at a step off into a pit that `progress` saw (the rollout
    calls that "finished"; the progress scorer scores it a fall)."""

    def __init__(self, progress: TrackProgressScorer, speed_mps: float, heading_gain: float, end_x_m: float):
        super().__init__(speed_mps, heading_gain, end_x_m)
        self.progress = progress

    def done(self, robot: Robot) -> bool:
        return self.progress.stepped_off or super().done(robot)


def walk_track(
    policy: Path, model: str | Path | None, kind: str, settings: TrackSettings, video_path: Path | None = None
) -> dict:
    """One walk along a track of `kind` tiles; the furthest difficulty passed and why it stopped;
    filmed to `video_path` if given."""
    if kind not in TILE_FUNCTIONS:
        raise UserError(f"unknown track type '{kind}'; known: {', '.join(sorted(TILE_FUNCTIONS))}")
    check_track_size(kind, settings)
    cfg = track_config(kind, settings)
    try:
        grid = TerrainGrid.track(
            cfg, kind, num_tiles=settings.num_tiles, difficulty_range=tuple(settings.difficulty_range)
        )
    except ValueError as err:  # the tile functions' own checks on the sizes
        raise UserError(f"the {kind} track cannot be built: {err}") from err
    errors = Perturbation(
        map_noise_m=settings.map_noise_m, map_dropout=settings.map_dropout, map_drift_m=settings.map_drift_m
    )
    sim = Sim2Sim(policy, model, terrain=grid, perturbation=errors)
    require_kind(sim.contract.command_kind, "velocity", "the track walk")
    dt = sim.contract.control_dt_s
    push_every = int(round(settings.push_interval_s / dt)) if settings.push_interval_s > 0 else 0
    pushes = (
        Pushes(push_every, settings.push_speed_mps, np.random.default_rng(settings.seed))
        if push_every
        else None
    )
    end_x = float(grid.tile_bounds_x[-1])
    progress = TrackProgressScorer(grid, cfg, kind)
    schedule = TrackSchedule(progress, settings.speed_mps, settings.heading_gain, end_x)
    scorers = [progress, VelocityScorer(), EstimateScorer()]
    markers = map_attention_markers(sim.policy, sim.robot)
    video = VideoRecorder(sim.robot, video_path, 30, markers=markers) if video_path is not None else None
    with aborted_on_error(video):
        [walk] = rollout(
            sim.policy,
            sim.robot,
            schedule,
            scorers,
            episodes=1,
            seed=settings.seed,
            max_steps=max(1, int(round(2.0 * (end_x / settings.speed_mps) / dt))),  # no walk of 0 steps
            pushes=pushes,
            video=video,
        )
    progress, velocity, estimate = walk.scores
    filmed = {}
    if video is not None:
        done = video.finish()
        filmed = {"video": done.name if done else None, "video_note": video.note}
    return {
        **progress,
        "lin_vel_rmse_mps": velocity["lin_vel_rmse_mps"],
        "pushes": walk.pushes,
        **estimate,
        **filmed,
    }


def evaluate_track(
    policy: Path, out_dir: Path, model: str | Path | None = None, settings: TrackSettings | None = None
) -> dict:
    """Walk every track type; write track_report.json next to the other reports."""
    settings = settings or TrackSettings()
    check_out_dir(out_dir)
    if settings.video:
        make_out_dir(out_dir)
    walks = [
        walk_track(policy, model, kind, settings, out_dir / f"track_{kind}.mp4" if settings.video else None)
        for kind in settings.types
    ]
    make_out_dir(out_dir)
    report = {
        "policy": report_name(policy, out_dir),
        "model": report_name(model, out_dir) if model else None,
        "settings": settings.__dict__,
        "tracks": walks,
    }
    write_report(report, out_dir, name="track_report.json")
    return report
