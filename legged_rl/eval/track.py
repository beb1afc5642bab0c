"""The rough-terrain sim2sim check: walk a seeded track of rising difficulty, report how far it got.

For each terrain type a track of tiles along +x, difficulty rising from 0 to 1, replaces the target
model's floor; the policy walks forward at a fixed speed while a heading controller holds it on +x
(as a joystick user would): the shared rollout loop with a `HeadingSchedule`, pushes, and the
scorers below. Velocity policies only. Reported: the highest difficulty among the tiles fully
crossed, and what that difficulty means physically (step height, slope, bump amplitude).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legged_rl.contract.rules import is_int, is_number
from legged_rl.errors import UserError
from legged_rl.eval.episode import Episode
from legged_rl.eval.kinds import require_kind
from legged_rl.eval.robot import Robot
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
from legged_rl.terrain import TerrainConfig, TerrainGrid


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

    def __post_init__(self) -> None:
        """Refuse in one line what would crash the walk, never end it, or build a huge height field."""
        check_seed(self.seed)
        if not (isinstance(self.types, list) and self.types and all(isinstance(t, str) for t in self.types)):
            raise UserError(f"track types are {self.types!r}; they must be a list of terrain type names")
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

    @property
    def time_limit_s(self) -> float:
        """A walk times out at twice the time the whole track takes at the commanded speed."""
        return 2.0 * self.num_tiles * self.tile_size_m / self.speed_mps


MAX_TILES = 100
MAX_TILE_SIZE_M = 20.0
"""Bounds on the track: its height field has (tiles x size / 0.1 m) x (size / 0.1 m) cells."""


def physical_difficulty(cfg: TerrainConfig, kind: str, difficulty: float) -> dict[str, float]:
    """What a difficulty value means for one terrain type, in physical units."""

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
    return {}


class TrackProgressScorer(Scorer):
    """How far along the track a walk got: the highest difficulty among the tiles fully crossed,
    and what that difficulty means physically."""

    def __init__(self, grid: TerrainGrid, cfg: TerrainConfig, kind: str) -> None:
        self.grid, self.cfg, self.kind = grid, cfg, kind
        self.x_m = 0.0

    def reset(self, robot: Robot) -> None:
        self.x_m = float(robot.base_position()[0])

    def after_step(self, robot: Robot, step: int) -> None:
        self.x_m = float(robot.base_position()[0])

    def score(self, episode: Episode) -> dict:
        passed = float(self.grid.difficulty_passed(self.x_m))
        return {
            "terrain": self.kind,
            "outcome": episode.outcome,
            "distance_m": self.x_m,
            "difficulty_passed": None if np.isnan(passed) else passed,
            "passed_means": {} if np.isnan(passed) else physical_difficulty(self.cfg, self.kind, passed),
        }


def walk_track(policy: Path, model: str | Path | None, kind: str, settings: TrackSettings) -> dict:
    """One walk along a track of `kind` tiles; the furthest difficulty passed and why it stopped."""
    cfg = TerrainConfig(
        kind="grid", tile_size_m=settings.tile_size_m, platform_size_m=1.0, seed=settings.seed
    )
    grid = TerrainGrid.track(cfg, kind, num_tiles=settings.num_tiles)
    sim = Sim2Sim(policy, model, terrain=grid)
    require_kind(sim.contract.command_kind, "velocity", "the track walk")
    dt = sim.contract.control_dt_s
    push_every = int(round(settings.push_interval_s / dt)) if settings.push_interval_s > 0 else 0
    pushes = (
        Pushes(push_every, settings.push_speed_mps, np.random.default_rng(settings.seed))
        if push_every
        else None
    )
    end_x = float(grid.tile_bounds_x[-1])
    schedule = HeadingSchedule(settings.speed_mps, settings.heading_gain, end_x)
    scorers = [TrackProgressScorer(grid, cfg, kind), VelocityScorer(), EstimateScorer()]
    [walk] = rollout(
        sim.policy,
        sim.robot,
        schedule,
        scorers,
        episodes=1,
        seed=settings.seed,
        max_steps=max(1, int(round(2.0 * (end_x / settings.speed_mps) / dt))),  # no walk of 0 steps
        pushes=pushes,
    )
    progress, velocity, estimate = walk.scores
    return {**progress, "lin_vel_rmse_mps": velocity["lin_vel_rmse_mps"], "pushes": walk.pushes, **estimate}


def evaluate_track(
    policy: Path, out_dir: Path, model: str | Path | None = None, settings: TrackSettings | None = None
) -> dict:
    """Walk every track type; write track_report.json next to the other reports."""
    settings = settings or TrackSettings()
    check_out_dir(out_dir)
    walks = [walk_track(policy, model, kind, settings) for kind in settings.types]
    make_out_dir(out_dir)
    report = {
        "policy": report_name(policy, out_dir),
        "model": report_name(model, out_dir) if model else None,
        "settings": settings.__dict__,
        "tracks": walks,
    }
    write_report(report, out_dir, name="track_report.json")
    return report
