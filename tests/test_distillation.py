"""Teacher-student by DAgger through rsl-rl-lib's DistillationRunner: who acts, who labels, learning."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from conftest import small_config

from legged_rl.config import ObsGroup, ObsTerm
from legged_rl.errors import UserError
from legged_rl.eval.sim2sim import Sim2Sim
from legged_rl.export.onnx_export import export_run
from legged_rl.logging.mcap_log import read_scalars
from legged_rl.train import StudentRunner, latest_checkpoint, load_run_config, make_env, rsl_rl_config, train

# The tiny quadruped: its PPO run is the teacher; the student reads a 3-frame history instead.
STUDENT = ["algo=distillation", "task.history_length=3"]


@pytest.mark.slow
def test_student_acts_and_the_frozen_teacher_labels_the_states_it_visits(
    quad_teacher_run: Path, tmp_path: Path
):
    teacher_cfg = load_run_config(quad_teacher_run)
    cfg = small_config(*STUDENT, f"teacher_run={quad_teacher_run}", "algo.num_steps_per_env=6")
    cfg.task.observations["teacher"] = ObsGroup(terms=teacher_cfg.task.group_terms("policy"))
    env = make_env(cfg)
    runner = StudentRunner(env, rsl_rl_config(cfg, teacher_cfg), log_dir=str(tmp_path), progress=False)
    runner.load_teacher(latest_checkpoint(quad_teacher_run))
    teacher_weights = {k: v.clone() for k, v in runner.alg.teacher.state_dict().items()}
    applied = []
    env_step = env.step
    env.step = lambda actions: (applied.append(actions.clone()), env_step(actions))[1]
    runner.learn(1)

    storage = runner.alg.storage
    applied = torch.stack(applied)
    assert applied.shape == storage.actions.shape == (6, env.num_envs, env.num_actions)
    assert torch.equal(applied, storage.actions), "the envs step with the student's actions"
    with torch.no_grad():
        for t in range(6):  # every stored state labelled by the teacher's mean action on it
            labels = runner.alg.teacher(storage.observations[t])
            torch.testing.assert_close(storage.privileged_actions[t], labels)
    assert (applied - storage.privileged_actions).abs().max() > 1e-3, "student and teacher act differently"
    assert storage.observations["policy_history"].shape[-1] == 3 * storage.observations["policy"].shape[-1]
    for k, v in runner.alg.teacher.state_dict().items():
        assert torch.equal(v, teacher_weights[k]), f"the teacher must stay frozen ({k} moved)"


@pytest.mark.slow
def test_dagger_closes_the_gap_to_the_teacher(quad_teacher_run: Path, tmp_path: Path):
    run_dir = tmp_path / "student"
    train(
        small_config(*STUDENT, f"teacher_run={quad_teacher_run}", "max_iterations=12", f"run_dir={run_dir}")
    )
    losses = [v for _, v in read_scalars(run_dir / "train.mcap")["Loss/behavior"]]
    assert len(losses) == 12
    # Seed 1 measured: 0.03-0.05 in the first two iterations, about 0.003 in the last three.
    assert np.mean(losses[-3:]) < 0.25 * np.mean(losses[:2]), losses


def test_student_without_a_teacher_is_refused(tmp_path: Path):
    with pytest.raises(UserError, match="teacher_run"):
        train(small_config(*STUDENT, "max_iterations=1", f"run_dir={tmp_path / 'x'}"))
    with pytest.raises(UserError, match="not a legged_rl run"):
        train(
            small_config(*STUDENT, f"teacher_run={tmp_path}", "max_iterations=1", f"run_dir={tmp_path / 'y'}")
        )


@pytest.mark.slow
def test_a_teacher_is_scored_in_sim2sim_on_the_privileged_inputs_it_trained_with(tmp_path: Path):
    cfg = small_config("max_iterations=1", "algo.num_steps_per_env=4", f"run_dir={tmp_path / 'teacher'}")
    cfg.task.privileged_policy = True
    cfg.task.observations["policy"].terms += [
        ObsTerm(name="base_lin_vel", scale=2.0),
        ObsTerm(name="foot_contact"),
        ObsTerm(name="height_scan", clip=1.0),
    ]
    export_run(train(cfg))
    env = make_env(load_run_config(tmp_path / "teacher"), num_envs=1)
    env.add_noise = False
    sim = Sim2Sim(tmp_path / "teacher" / "policy.onnx")
    gen = torch.Generator().manual_seed(5)

    def small_action() -> torch.Tensor:  # small, so the robot stays up and env.step never resets
        return 0.3 * (2.0 * torch.rand(1, env.num_actions, generator=gen) - 1.0)

    for _ in range(3):
        env.step(small_action())
    mujoco.mj_setState(sim.model, sim.data, env.backend.state[0], mujoco.mjtState.mjSTATE_INTEGRATION)
    sim.step_count = int(env.episode_length_buf[0])
    contacts_seen = 0
    # In lockstep (`mujoco.batch` is bitwise mj_step) the env's contact sensors and the evaluator's
    # contact forces both describe the state at the start of the last substep.
    for _ in range(10):
        action = small_action()
        obs, _, done, _ = env.step(action)
        sim.step(action[0].double().numpy())
        assert not done.any()
        sim.command[:] = env.commands.command[0].numpy()
        np.testing.assert_allclose(sim.observe(), obs["policy"][0].numpy(), rtol=0, atol=1e-5)
        contacts_seen += int(env.foot_contact.sum())
    assert contacts_seen > 0, "the comparison must include feet on the ground"
