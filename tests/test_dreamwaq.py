"""DreamWaq: estimator shapes, the KL term, the history buffer's resets, losses, export with history."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime as ort
import pytest
import torch
from conftest import small_config

from legged_rl.algos.dreamwaq import estimator_losses, gaussian_kl
from legged_rl.envs.history import ObservationHistory
from legged_rl.eval.sim2sim import Sim2Sim
from legged_rl.export.onnx_export import export_run, load_actor
from legged_rl.logging.mcap_log import read_scalars
from legged_rl.models.dreamwaq import DreamWaqActor
from legged_rl.train import actor_config, latest_checkpoint, load_run_config, make_env, train

# DreamWaq on the tiny quadruped (the cheap robot): 5 frames, the base velocity as the estimate.
DREAMWAQ = [
    "algo=dreamwaq",
    "task.history_length=5",
    "task.estimator_obs=[{name: base_lin_vel, scale: 1.0}]",
]
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


@pytest.fixture(scope="module")
def dreamwaq_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("dreamwaq") / "run"
    train(small_config(*DREAMWAQ, "max_iterations=2", "algo.num_steps_per_env=8", f"run_dir={run_dir}"))
    export_run(run_dir)
    return run_dir


def _actor(cfg, env) -> DreamWaqActor:
    spec = actor_config(cfg)
    spec.pop("class_name")
    return DreamWaqActor(
        env.get_observations(), {"actor": ["policy_history"]}, "actor", env.num_actions, **spec
    )


def test_estimator_shapes():
    cfg = small_config(*DREAMWAQ)
    env = make_env(cfg, num_envs=7)
    obs = env.get_observations()
    frame = obs["policy"].shape[1]
    assert obs["policy_history"].shape == (7, 5 * frame)
    assert obs["estimator_target"].shape == (7, 3)
    actor = _actor(cfg, env)
    estimate, mean, log_var = actor.encode(obs)
    assert estimate.shape == (7, 3) and mean.shape == log_var.shape == (7, 16)
    assert actor.get_latent(obs).shape == (7, frame + 3 + 16)
    assert actor.decode(estimate, mean).shape == (7, frame)
    assert actor(obs, stochastic_output=True).shape == (7, env.num_actions)


def test_policy_reads_the_estimate_detached_and_the_latent_mean():
    cfg = small_config(*DREAMWAQ)
    env = make_env(cfg, num_envs=4)
    obs = env.get_observations()
    actor = _actor(cfg, env).train()
    actor(obs).sum().backward()
    assert all(p.grad is None for p in actor.encoder.parameters()), "PPO must not train the encoder"
    # The same input at rollout and at update time, so PPO's ratio measures only policy change.
    estimate, mean, _ = actor.encode(obs)
    frame = actor.frame_dim
    latent = actor.get_latent(obs)
    assert torch.equal(latent, actor.get_latent(obs))
    assert torch.equal(latent[:, frame:], torch.cat([estimate, mean], dim=-1))
    torch.manual_seed(0)
    a = estimator_losses(actor, obs, obs["policy"], torch.ones(4, dtype=torch.bool))["reconstruction"]
    b = estimator_losses(actor, obs, obs["policy"], torch.ones(4, dtype=torch.bool))["reconstruction"]
    assert a != b, "the VAE loss samples z (reparameterised)"


def test_kl_term_matches_hand_numbers_and_torch():
    mean = torch.tensor([[1.0, 0.0]])
    log_var = torch.tensor([[0.0, math.log(2.0)]])
    # 0.5 * sum(mu^2 + sigma^2 - 1 - log sigma^2) = 0.5 * (1 + 0) + 0.5 * (0 + 2 - 1 - ln 2)
    expected = 0.5 + 0.5 * (1.0 - math.log(2.0))
    assert gaussian_kl(mean, log_var).item() == pytest.approx(expected, abs=1e-6)
    q = torch.distributions.Normal(mean, torch.exp(0.5 * log_var))
    p = torch.distributions.Normal(torch.zeros(2), torch.ones(2))
    assert gaussian_kl(mean, log_var).item() == pytest.approx(
        torch.distributions.kl_divergence(q, p).sum().item()
    )
    assert gaussian_kl(torch.zeros(3, 4), torch.zeros(3, 4)).abs().max().item() == 0.0


def test_reconstruction_ignores_steps_whose_next_frame_is_a_new_episode():
    cfg = small_config(*DREAMWAQ)
    env = make_env(cfg, num_envs=6)
    obs = env.get_observations()
    actor = _actor(cfg, env)
    target = torch.randn(6, obs["policy"].shape[1])
    valid = torch.tensor([True, True, True, False, False, False])
    garbage = target.where(valid[:, None], 1000.0)  # where the episode ended: must not count
    torch.manual_seed(0)
    a = estimator_losses(actor, obs, garbage, valid)["reconstruction"]
    torch.manual_seed(0)
    b = estimator_losses(actor, obs, target, valid)["reconstruction"]
    assert a.item() == pytest.approx(b.item()) and a.item() < 100.0


def test_history_buffer_refills_a_reset_env_with_its_first_frame():
    history = ObservationHistory(num_envs=2, length=3, frame_dim=2)
    history.push(torch.tensor([[1.0, 1.0], [10.0, 10.0]]))
    assert torch.equal(history.frames[0], torch.ones(3, 2))  # a fresh env: all slots its first frame
    history.push(torch.tensor([[2.0, 2.0], [20.0, 20.0]]))
    history.reset(torch.tensor([1]))
    history.push(torch.tensor([[3.0, 3.0], [30.0, 30.0]]))
    assert history.flat()[0].tolist() == [1.0, 1.0, 2.0, 2.0, 3.0, 3.0]  # oldest first
    assert history.flat()[1].tolist() == [30.0] * 6  # nothing of the previous episode


def test_env_history_after_a_reset_holds_only_the_new_episode():
    env = make_env(small_config(*DREAMWAQ), num_envs=3)
    for _ in range(6):
        env.step(torch.zeros(3, env.num_actions))
    before = env.get_observations()["policy_history"].reshape(3, 5, -1)
    assert not torch.equal(before[0, 0], before[0, -1]), "a running episode's frames differ"
    env.episode_length_buf[1] = env.max_episode_length - 1  # env 1 times out on the next step
    obs, _, done, _ = env.step(torch.zeros(3, env.num_actions))
    assert done.tolist() == [0.0, 1.0, 0.0]
    frames = obs["policy_history"].reshape(3, 5, -1)
    assert torch.equal(frames[1], obs["policy"][1].expand(5, -1))
    assert torch.equal(frames[0, -1], obs["policy"][0]) and torch.equal(frames[0, :-1], before[0, 1:])


@pytest.mark.slow
def test_training_logs_each_estimator_term(dreamwaq_run: Path):
    scalars = read_scalars(dreamwaq_run / "train.mcap")
    for term in ("velocity", "reconstruction", "kl"):
        values = [v for _, v in scalars[f"Loss/estimator_{term}"]]
        assert len(values) == 2 and all(np.isfinite(values))


@pytest.mark.slow
def test_export_reproduces_torch_policy_and_estimate_on_the_env_history(dreamwaq_run: Path):
    cfg = load_run_config(dreamwaq_run)
    env = make_env(cfg, num_envs=4)
    for _ in range(3):
        env.step(0.3 * torch.ones(4, env.num_actions))
    obs = env.get_observations()
    actor = load_actor(cfg, latest_checkpoint(dreamwaq_run), env)
    session = ort.InferenceSession(str(dreamwaq_run / "policy.onnx"), providers=["CPUExecutionProvider"])
    actions, estimate = session.run(None, {"obs": obs["policy_history"].numpy()})
    with torch.no_grad():
        np.testing.assert_allclose(actions, actor(obs).numpy(), rtol=0, atol=1e-5)
        np.testing.assert_allclose(estimate, actor.encode(obs)[0].numpy(), rtol=0, atol=1e-5)


@pytest.mark.slow
def test_evaluator_keeps_the_history_the_way_the_env_does(dreamwaq_run: Path):
    env = make_env(load_run_config(dreamwaq_run), num_envs=1)
    env.add_noise = False
    env.reset_all()
    env.histories["policy"].reset(torch.tensor([0]))
    env.histories["policy"].push(env.get_observations()["policy"])
    sim = Sim2Sim(dreamwaq_run / "policy.onnx")
    sim.reset()
    mujoco.mj_setState(sim.model, sim.data, env.backend.state[0], INTEGRATION)
    sim.command[:] = env.commands.command[0].numpy()
    assert sim.contract.history_length == 5 and sim.contract.estimates[0]["name"] == "base_lin_vel"
    np.testing.assert_allclose(sim.observe(), env.get_observations()["policy_history"][0], atol=1e-6)
    gen = torch.Generator().manual_seed(3)
    for _ in range(6):
        action = 0.3 * (2.0 * torch.rand(1, env.num_actions, generator=gen) - 1.0)
        obs, _, done, _ = env.step(action)
        sim.step(action[0].double().numpy())
        assert not done.any()
        sim.command[:] = env.commands.command[0].numpy()
        np.testing.assert_allclose(sim.observe(), obs["policy_history"][0], rtol=0, atol=1e-6)
    sim.act(sim.observe())
    truth = env.get_observations()["estimator_target"][0].numpy()
    np.testing.assert_allclose(sim.true_estimates(), truth, atol=1e-6)
    sim.reset()
    frames = sim.observe().reshape(5, -1)
    assert all(np.array_equal(f, frames[0]) for f in frames), "a reset evaluator forgets the old episode"
