"""Teacher-student's last stage, algo=ppo_bc: PPO fine-tuning a distilled student with an annealed
behaviour-cloning term toward the frozen teacher (legged_rl.algos.ppo_bc). On the tiny quadruped:
the schedule and loss by hand, where the fine-tune starts, that the term holds the policy near the
teacher, resume, export, and the refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch
from conftest import small_config

from legged_rl.algos.ppo_bc import bc_loss, bc_weight_at
from legged_rl.errors import UserError
from legged_rl.export.onnx_export import export_run
from legged_rl.logging.mcap_log import read_scalars
from legged_rl.train import latest_checkpoint, train

STUDENT = ["task.history_length=3"]
SHORT = ["algo.num_steps_per_env=8", "seed=1"]


def test_the_weight_falls_linearly_to_zero_and_stays_there() -> None:
    assert [bc_weight_at(k, 2.0, 4) for k in range(6)] == [2.0, 1.5, 1.0, 0.5, 0.0, 0.0]
    assert bc_weight_at(1000, 0.7, 0) == 0.7, "anneal_iterations=0 keeps the weight"


def test_the_loss_is_the_mean_squared_action_difference() -> None:
    student = torch.tensor([[0.0, 1.0], [2.0, -1.0]])
    teacher = torch.tensor([[1.0, 1.0], [0.0, 0.0]])
    assert bc_loss(student, teacher).item() == pytest.approx((1.0 + 0.0 + 4.0 + 1.0) / 4)


@pytest.fixture(scope="module")
def student_run(quad_teacher_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("student") / "run"
    overrides = ["algo=distillation", *STUDENT, f"teacher_run={quad_teacher_run}", "max_iterations=4"]
    train(small_config(*overrides, f"run_dir={run_dir}"))
    return run_dir


def finetune(teacher: Path, student: Path, run_dir: Path, *overrides: str) -> Path:
    base = ["algo=ppo_bc", *STUDENT, *SHORT, f"teacher_run={teacher}", f"run_dir={run_dir}"]
    return train(small_config(*base, f"init_from={student}", *overrides))


def bc_losses(run_dir: Path, log: str = "train.mcap") -> list[float]:
    return [v for _, v in read_scalars(run_dir / log)["Loss/behaviour_cloning"]]


@pytest.mark.slow
def test_the_fine_tune_starts_as_the_student_next_to_the_frozen_teacher(
    quad_teacher_run: Path, student_run: Path, tmp_path: Path
) -> None:
    run = finetune(quad_teacher_run, student_run, tmp_path / "ft", "max_iterations=1", "algo.learning_rate=0")
    tuned = torch.load(latest_checkpoint(run), weights_only=False)
    student = torch.load(latest_checkpoint(student_run), weights_only=False)["student_state_dict"]
    teacher = torch.load(latest_checkpoint(quad_teacher_run), weights_only=False)["actor_state_dict"]
    for key, value in student.items():
        if key == "distribution.std_param":  # the fine-tune explores with its own noise
            assert torch.allclose(tuned["actor_state_dict"][key], torch.full_like(value, 0.3))
        elif "normalizer" not in key:  # (the normaliser goes on counting the fine-tune's states)
            assert torch.equal(tuned["actor_state_dict"][key], value), f"{key} is not the student's"
    for key, value in teacher.items():
        assert torch.equal(tuned["teacher_state_dict"][key], value), f"teacher {key} moved or differs"


@pytest.mark.slow
def test_the_term_holds_the_policy_near_the_teacher(
    quad_teacher_run: Path, student_run: Path, tmp_path: Path
) -> None:
    # The same fine-tune (seed, student, rollouts' first iteration) with and without the term.
    free = bc_losses(
        finetune(quad_teacher_run, student_run, tmp_path / "free", "max_iterations=8", "algo.bc_weight=0")
    )
    held = bc_losses(
        finetune(
            quad_teacher_run,
            student_run,
            tmp_path / "held",
            "max_iterations=8",
            "algo.bc_weight=5",
            "algo.bc_anneal_iterations=0",
        )
    )
    assert free[0] == pytest.approx(held[0], rel=0.2), "both start from the same student"
    # Seed 1 measured: without the term the gap to the teacher grows, 0.034 -> 0.038-0.043 (PPO on a
    # fresh critic pulls the student away); with it, it shrinks, 0.033 -> 0.018-0.019.
    assert np.mean(held[-2:]) < 0.7 * held[0], held
    assert np.mean(held[-2:]) < 0.6 * np.mean(free[-2:]), (free, held)


@pytest.mark.slow
def test_a_resumed_fine_tune_keeps_its_place_on_the_schedule_and_exports_its_actor(
    quad_teacher_run: Path, student_run: Path, tmp_path: Path
) -> None:
    run = finetune(
        quad_teacher_run, student_run, tmp_path / "ft", "max_iterations=2", "algo.bc_anneal_iterations=4"
    )
    base = ["algo=ppo_bc", *STUDENT, *SHORT, f"teacher_run={quad_teacher_run}", f"run_dir={run}"]
    train(small_config(*base, "max_iterations=4", "algo.bc_anneal_iterations=4", "resume=true"))
    weights = [v for _, v in read_scalars(run / "train.mcap")["BC/weight"]]
    weights += [v for _, v in read_scalars(run / "train.1.mcap")["BC/weight"]]
    assert weights == [1.0, 0.75, 0.5, 0.25]

    # The export is the fine-tuned actor (a velocity policy like any other), not the student it began as.
    tuned, started = (ort.InferenceSession(str(export_run(r))) for r in (run, student_run))
    feed = tuned.get_inputs()[0]
    assert started.get_inputs()[0].shape == feed.shape
    obs = np.random.default_rng(0).normal(size=(4, feed.shape[-1])).astype(np.float32)
    difference = np.abs(tuned.run(None, {feed.name: obs})[0] - started.run(None, {feed.name: obs})[0])
    assert difference.max() > 1e-4


@pytest.mark.slow
def test_a_fine_tune_needs_a_student_that_fits(quad_teacher_run: Path, tmp_path: Path) -> None:
    base = ["algo=ppo_bc", *STUDENT, *SHORT, "max_iterations=1", f"teacher_run={quad_teacher_run}"]
    with pytest.raises(UserError, match="init_from=<its distillation run>"):
        train(small_config(*base, f"run_dir={tmp_path / 'a'}"))
    # The teacher's one-frame actor is no student of a 3-frame history.
    with pytest.raises(UserError, match="does not fit this run"):
        train(small_config(*base, f"run_dir={tmp_path / 'b'}", f"init_from={quad_teacher_run}"))
    with pytest.raises(UserError, match="algo=ppo_bc needs teacher_run"):
        train(small_config("algo=ppo_bc", *STUDENT, f"run_dir={tmp_path / 'c'}", f"init_from={tmp_path}"))
