"""Training end to end: resume, and the CI learning check (reward must clearly rise)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import curve_mean, small_config

from legged_rl.eval.sim2sim import EvalSettings, evaluate
from legged_rl.export.onnx_export import export_run
from legged_rl.logging.mcap_log import read_run_scalars, run_segments
from legged_rl.train import Runner, latest_checkpoint, load_run_config, make_env, rsl_rl_config, train


def _optimizer_tensors(state: dict) -> list[torch.Tensor]:
    return [t for s in state["state"].values() for t in s.values() if isinstance(t, torch.Tensor)]


@pytest.mark.slow
def test_resume_continues_iterations_optimizer_and_logs(tmp_path: Path) -> None:
    run = tmp_path / "run"
    base = ["algo.num_steps_per_env=4", "algo.save_interval=1", f"run_dir={run}"]
    train(small_config("max_iterations=2", *base))
    first = torch.load(latest_checkpoint(run), weights_only=False)
    assert latest_checkpoint(run).name == "model_1.pt" and first["iterations_done"] == 2

    # Loading restores the optimizer state exactly (Adam moments included) and the iteration count.
    cfg = load_run_config(run)
    env = make_env(cfg)
    runner = Runner(env, rsl_rl_config(cfg), log_dir=str(tmp_path / "scratch"), progress=False)
    runner.load(str(latest_checkpoint(run)))
    assert runner.current_learning_iteration == 2
    loaded = _optimizer_tensors(runner.alg.optimizer.state_dict())
    saved = _optimizer_tensors(first["optimizer_state_dict"])
    assert loaded and all(torch.equal(a, b) for a, b in zip(loaded, saved, strict=True))

    train(load_run_config(run, ["resume=true", "max_iterations=4"]))
    final = torch.load(latest_checkpoint(run), weights_only=False)
    assert latest_checkpoint(run).name == "model_3.pt" and final["iterations_done"] == 4
    assert not all(
        torch.equal(a, b)
        for a, b in zip(final["actor_state_dict"].values(), first["actor_state_dict"].values(), strict=True)
    ), "resumed training did not update the policy"
    # The resume logged to a second segment; together they cover iterations 0..3 once each.
    assert [p.name for p in run_segments(run)] == ["train.mcap", "train.1.mcap"]
    steps = [s for s, _ in read_run_scalars(run_segments(run))["Loss/learning_rate"]]
    assert steps == [0, 1, 2, 3]


def test_resume_keeps_the_terrain_curriculum(tmp_path: Path) -> None:
    grid = ["terrain=rough", "terrain.num_levels=4", "terrain.num_tiles_per_level=2", "terrain.tile_size_m=4"]
    cfg = small_config(*grid, "terrain.border_m=1", "terrain.platform_size_m=2")
    runner = Runner(
        make_env(cfg, num_envs=8), rsl_rl_config(cfg), log_dir=str(tmp_path / "a"), progress=False
    )
    reached = np.array([3, 3, 2, 3, 1, 3, 2, 3])  # rows a long run has climbed to
    runner.env.terrain.curriculum.levels[:] = reached
    runner.save(str(tmp_path / "model_9.pt"))

    resumed = Runner(
        make_env(cfg, num_envs=8), rsl_rl_config(cfg), log_dir=str(tmp_path / "b"), progress=False
    )
    assert not np.array_equal(resumed.env.terrain.curriculum.levels, reached)  # a fresh env starts low
    resumed.load(str(tmp_path / "model_9.pt"))
    assert np.array_equal(resumed.env.terrain.curriculum.levels, reached)
    # The next reset spawns each env on its restored row.
    curriculum = resumed.env.terrain.curriculum
    spawn = resumed.env.terrain.spawn_points(torch.arange(8)).numpy()
    np.testing.assert_allclose(spawn, curriculum.origins[reached, curriculum.columns])
    # Another env count draws from the saved rows.
    wider = Runner(
        make_env(cfg, num_envs=16), rsl_rl_config(cfg), log_dir=str(tmp_path / "c"), progress=False
    )
    wider.load(str(tmp_path / "model_9.pt"))
    assert set(wider.env.terrain.curriculum.levels.tolist()) <= {1, 2, 3}


def test_mixed_precision_reaches_rsl_rl_ppo(tmp_path: Path) -> None:
    for mixed in (False, True):
        cfg = small_config(f"algo.mixed_precision={mixed}")
        runner = Runner(make_env(cfg, num_envs=4), rsl_rl_config(cfg), log_dir=str(tmp_path), progress=False)
        assert runner.alg.use_mixed_precision is mixed


@pytest.mark.slow
@pytest.mark.parametrize("mixed_precision", [False, True], ids=["float32", "bfloat16"])
def test_default_task_learns_then_exports_and_evaluates(tmp_path: Path, mixed_precision: bool) -> None:
    """The CI learning check: ~80 s of PPO on the default task with a fixed seed, with the update in
    float32 and under bfloat16 autocast (`algo.mixed_precision`)."""
    run = tmp_path / "learn"
    overrides = ("num_envs=256", "max_iterations=80", "seed=1", f"algo.mixed_precision={mixed_precision}")
    train(small_config(*overrides, f"run_dir={run}"))
    assert load_run_config(run).algo.mixed_precision is mixed_precision
    curves = read_run_scalars(run_segments(run))
    reward = curves["Train/mean_reward"]
    tracking = curves["Episode_Reward/track_lin_vel_xy"]
    # Measured at this seed (ppo_small, 2026-12-21): mean episode reward -0.9 -> 7.3, tracking term
    # 0.002 -> 0.68 in float32; -0.9 -> 8.0 and 0.002 -> 0.74 under bfloat16 autocast (2026-12-21).
    assert curve_mean(reward[-5:]) > reward[0][1] + 3.0, reward
    assert curve_mean(tracking[-5:]) > 5.0 * tracking[0][1], tracking

    policy = export_run(run)
    report = evaluate(
        policy, run / "eval", settings=EvalSettings(seed=0, episodes=2, duration_s=5.0, video=False)
    )
    assert report["falls"] == 0, report
    assert json.loads((run / "eval" / "report.json").read_text()) == report


@pytest.mark.slow
def test_init_from_starts_a_fresh_run_from_another_runs_weights(tmp_path: Path) -> None:
    base = ["max_iterations=1", "algo.num_steps_per_env=4", "algo.save_interval=1"]
    source = tmp_path / "flat"
    train(small_config(*base, f"run_dir={source}"))
    saved = torch.load(latest_checkpoint(source), weights_only=False)

    # The new run's first checkpoint is one update away from the source's weights, not from a fresh
    # init: the first layer moved far less than a fresh network's distance from them.
    tuned = tmp_path / "tuned"
    train(small_config(*base, "seed=7", f"init_from={source}", f"run_dir={tuned}"))
    fresh = tmp_path / "fresh"
    train(small_config(*base, "seed=7", f"run_dir={fresh}"))
    tuned_ckpt = torch.load(latest_checkpoint(tuned), weights_only=False)
    fresh_ckpt = torch.load(latest_checkpoint(fresh), weights_only=False)
    assert tuned_ckpt["iterations_done"] == 1  # the source's iteration count is not taken
    key = next(k for k in saved["actor_state_dict"] if k.endswith("weight"))
    to_source = (tuned_ckpt["actor_state_dict"][key] - saved["actor_state_dict"][key]).norm()
    fresh_gap = (fresh_ckpt["actor_state_dict"][key] - saved["actor_state_dict"][key]).norm()
    assert to_source < 0.2 * fresh_gap, (to_source, fresh_gap)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["init_from=/no/such/run"], "init_from=/no/such/run: no such run folder or checkpoint"),
        (["init_from=x", "resume=true"], "init_from starts a fresh run"),
    ],
)
def test_init_from_bad_input_is_one_line(tmp_path: Path, overrides: list[str], message: str) -> None:
    from legged_rl.errors import UserError

    with pytest.raises(UserError, match=message):
        train(small_config("max_iterations=1", f"run_dir={tmp_path / 'r'}", *overrides))
