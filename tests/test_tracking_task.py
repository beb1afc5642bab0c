"""The G1 tracking task on a clip the test makes itself (no data folder needed): reference-state
initialisation, the clip's end as a timeout, the adaptive sampler fed by failures, and a short
training whose tracking reward rises with a fixed seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from legged_rl.compose import compose_config
from legged_rl.logging.mcap_log import read_scalars
from legged_rl.motion.clip import from_joint_trajectory
from legged_rl.motion.data import load_model, robot_spec
from legged_rl.train import make_env, train

FPS = 50.0


def synthetic_clip(path: Path, seconds: float = 4.0) -> Path:
    """The G1 standing at its home pose while its arms and hips sway: a clip through our own FK."""
    cfg = compose_config(["task=tracking_g1", "task.motion.clip=unused"])
    spec = robot_spec("g1")
    model = load_model(spec.model)
    t = np.arange(int(seconds * FPS)) / FPS
    home = np.array(cfg.robot.default_joint_pos)
    joints = np.tile(home, (len(t), 1))
    names = list(cfg.robot.joint_names)
    sway = 0.3 * np.sin(2 * np.pi * 0.5 * t)
    for side in ("left", "right"):
        joints[:, names.index(f"{side}_shoulder_pitch_joint")] += sway
        joints[:, names.index(f"{side}_elbow_joint")] -= 0.5 * sway
    root_pos = np.stack([np.zeros_like(t), np.zeros_like(t), np.full_like(t, 0.79)], axis=-1)
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    header = {
        "source": "synthetic",
        "licence": "Apache-2.0",
        "attribution": "legged_rl tests",
        "made_by": "tests/test_tracking_task.py",
        "robot_model": spec.model,
    }
    clip = from_joint_trajectory(model, FPS, root_pos, root_quat, joints, names, header)
    clip.save(path)
    return path


@pytest.fixture(scope="module")
def clip_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return synthetic_clip(tmp_path_factory.mktemp("clip") / "sway.npz")


def tracking_config(clip: Path, *overrides: str):
    return compose_config(
        ["task=tracking_g1", f"task.motion.clip={clip}", "num_envs=8", "progress=false", *overrides]
    )


def test_reference_state_initialisation_starts_each_env_on_the_clip(clip_path: Path) -> None:
    cfg = tracking_config(
        clip_path, "task.motion.init_joint_noise_rad=0", "task.motion.init_base_vel_noise=0"
    )
    env = make_env(cfg)
    m = env.commands
    assert m.frame.unique().numel() > 1, "starts are spread over the clip"
    torch.testing.assert_close(env.joint_pos, m.joint_pos[m.frame])
    torch.testing.assert_close(env.base_pos, m.root_pos[m.frame])
    torch.testing.assert_close(env.joint_vel, m.joint_vel[m.frame])
    # The tracked bodies are where the clip's FK put them (training and clip models differ slightly).
    assert (env.body_pos_w - m.ref_body_pos_w).abs().max() < 0.02


def test_start_mode_always_begins_at_the_first_frame_and_the_clip_end_times_out(clip_path: Path) -> None:
    env = make_env(tracking_config(clip_path, "task.motion.start=start"))
    assert env.commands.frame.tolist() == [0] * env.num_envs
    env.commands.frame[:] = env.commands.num_frames - 1  # the last frame: this step is its last
    env.terminated = lambda: torch.zeros(env.num_envs, dtype=torch.bool)  # isolate the clip's end
    _, _, dones, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert dones.all() and extras["time_outs"].all()


def test_failures_feed_the_adaptive_sampler(clip_path: Path) -> None:
    env = make_env(tracking_config(clip_path))
    m = env.commands
    m.start_bin[:] = 2
    env.terminations[:] = True
    before = m.sampler.state_dict()
    m.reset_state(torch.arange(env.num_envs))
    after = m.sampler.state_dict()
    changed = [
        k for k in before if isinstance(before[k], torch.Tensor) and not torch.equal(before[k], after[k])
    ]
    assert changed, "the sampler's statistics did not change after failed episodes"


@pytest.mark.slow
def test_short_tracking_training_raises_the_tracking_reward(clip_path: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(
        tracking_config(
            clip_path,
            "num_envs=64",
            "max_iterations=25",
            "algo.num_steps_per_env=16",
            "algo.init_noise_std=0.3",
            f"run_dir={run}",
        )
    )
    scalars = read_scalars(run / "train.mcap")
    body = [v for _, v in scalars["Episode_Reward/motion_body_pos"]]
    first, last = np.mean(body[:3]), np.mean(body[-3:])
    assert last > 1.3 * first, f"body-position tracking reward went {first:.4f} -> {last:.4f}"


@pytest.mark.slow
def test_resume_keeps_the_adaptive_samplers_failure_statistics(clip_path: Path, tmp_path: Path) -> None:
    from legged_rl.train import Runner, latest_checkpoint, load_run_config, rsl_rl_config

    run = tmp_path / "run"
    train(tracking_config(clip_path, "max_iterations=2", "algo.num_steps_per_env=8", f"run_dir={run}"))
    saved = torch.load(latest_checkpoint(run), weights_only=True)["env_state"]["commands"]["sampler"]
    cfg = load_run_config(run)
    runner = Runner(make_env(cfg), rsl_rl_config(cfg), log_dir=str(tmp_path / "b"), progress=False)
    fresh = runner.env.commands.sampler.state_dict()
    assert any(not torch.equal(saved[k], fresh[k]) for k in saved if isinstance(saved[k], torch.Tensor))
    runner.load(str(latest_checkpoint(run)))
    restored = runner.env.commands.sampler.state_dict()
    for key, value in saved.items():
        assert (
            torch.equal(value, restored[key]) if isinstance(value, torch.Tensor) else value == restored[key]
        )
