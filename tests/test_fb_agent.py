"""FBAgent: shapes and bounds, the z mix, checkpoint round trips, ONNX export, and a learning test on a
2-D point mass (FB must learn: a reward prompt and a goal prompt beat random z's)."""

from __future__ import annotations

import time
import warnings

import numpy as np
import onnxruntime as ort
import pytest
import torch

from legged_rl.algos.fb import AuxConfig, CPRConfig, FBAgent, FBAlgoConfig, ReplayBuffer, RolloutZ
from legged_rl.algos.fb.networks import ObsNormalizer

OBS, ACT, D = 5, 3, 8


def small_config(cpr: bool = False, aux: float = 0.0, **kwargs) -> FBAlgoConfig:
    cpr_cfg = CPRConfig(enabled=cpr, discriminator_hidden_dims=[32, 32], critic_hidden_dims=[32, 32])
    kwargs.setdefault("aux", AuxConfig(weight=aux, critic_hidden_dims=[32, 32]))
    return FBAlgoConfig(
        z_dim=D,
        forward_hidden_dims=[32, 32],
        backward_hidden_dims=[16, 16],
        actor_hidden_dims=[32, 32],
        batch_size=16,
        cpr=cpr_cfg,
        **kwargs,
    )


def random_batch(seed: int, n: int = 16) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "obs": torch.randn(n, OBS, generator=g) * 3 + 1,
        "action": torch.rand(n, ACT, generator=g) * 2 - 1,
        "next_obs": torch.randn(n, OBS, generator=g) * 3 + 1,
        "terminated": (torch.rand(n, generator=g) < 0.2).float(),
        "reward": -torch.rand(n, generator=g),
    }


def expert_batch(seed: int) -> dict[str, torch.Tensor]:
    return {"obs": torch.randn(4, 8, OBS, generator=torch.Generator().manual_seed(seed))}


def test_act_backward_and_prompts_shapes_and_bounds():
    agent = FBAgent(small_config(), OBS, ACT, seed=0)
    obs = torch.randn(10, OBS) * 100  # far outside anything seen: still bounded
    z = agent.sample_z(10)
    assert z.shape == (10, D)
    torch.testing.assert_close(z.norm(dim=-1), torch.full((10,), D**0.5))
    for explore in (False, True):
        action = agent.act(obs, z, explore=explore, generator=torch.Generator().manual_seed(0))
        assert action.shape == (10, ACT) and action.abs().max() <= 1.0
    assert agent.act(obs, z[0]).shape == (10, ACT)  # one z for every observation
    b = agent.backward(obs)
    torch.testing.assert_close(b.norm(dim=-1), torch.full((10,), D**0.5))
    torch.testing.assert_close(agent.goal_prompt(obs[0]), b[0])
    rewards = torch.rand(10)
    expected = (rewards[:, None] * b).sum(0)
    torch.testing.assert_close(agent.reward_prompt(obs, rewards), expected / expected.norm() * D**0.5)


def test_sample_z_mix():
    agent = FBAgent(small_config(z_goal_ratio=1.0), OBS, ACT, seed=0)
    goals = torch.randn(32, OBS)
    z = agent.sample_z(32, goal_obs=goals)
    b = agent.backward(goals)
    # Every z is B of a goal, and the goals were shuffled without repeats (32 of 32).
    match = torch.cdist(z, b, compute_mode="donot_use_mm_for_euclid_dist").argmin(-1)
    torch.testing.assert_close(z, b[match])
    assert sorted(match.tolist()) == list(range(32))
    assert not torch.equal(match, torch.arange(32))

    cpr = FBAgent(small_config(cpr=True), OBS, ACT, seed=0)  # goal 0.2, expert 0.6, uniform 0.2
    windows = torch.randn(6, 8, OBS)
    z = cpr.sample_z(4000, goal_obs=goals, expert_windows=windows)
    expert = cpr.expert_z(windows)
    torch.testing.assert_close(
        expert, (m := cpr.backward(windows).mean(1)) / m.norm(dim=-1, keepdim=True) * D**0.5
    )
    exact = "donot_use_mm_for_euclid_dist"
    is_goal = torch.cdist(z, cpr.backward(goals), compute_mode=exact).min(-1).values < 1e-5
    is_expert = torch.cdist(z, expert, compute_mode=exact).min(-1).values < 1e-5
    assert abs(is_goal.float().mean().item() - 0.2) < 0.03
    assert abs(is_expert.float().mean().item() - 0.6) < 0.03
    assert not (is_goal & is_expert).any()


def test_update_trains_every_network_and_normalizer():
    for cpr in (False, True):
        agent = FBAgent(small_config(cpr=cpr), OBS, ACT, seed=0)
        nets = [agent.forward_net, agent.backward_net, agent.actor] + (
            [agent.discriminator, agent.critic] if cpr else []
        )
        params = [[p.clone() for p in net.parameters()] for net in nets]
        metrics = agent.update(random_batch(0), expert_batch(0) if cpr else None)
        assert all(isinstance(v, float) and np.isfinite(v) for v in metrics.values())
        expected = {"fb_loss", "fb_offdiag", "fb_diag", "ortho_loss", "q_fb", "actor_loss"}
        if cpr:
            expected |= {"discriminator_loss", "gradient_penalty", "critic_loss", "cpr_reward", "q_critic"}
        assert expected <= set(metrics)
        for net, old in zip(nets, params, strict=True):
            assert any(not torch.equal(p, q) for p, q in zip(net.parameters(), old, strict=True)), net
        assert not torch.equal(agent.normalizer.mean, torch.zeros(OBS))
        assert agent.forward_target.normalizer is agent.normalizer  # targets share the online stats
        assert agent.backward_target.normalizer is agent.normalizer
        assert agent.num_updates == 1
    with pytest.raises(ValueError):
        FBAgent(small_config(cpr=True), OBS, ACT).update(random_batch(0))


def test_a_goal_space_other_than_the_observations():
    """B reads goal rows (goal_dim != obs_dim): goal z's and the FB loss's B(s+) use next_goal, and B
    normalises with its own statistics."""
    goal_dim = OBS + 2
    for cpr in (False, True):
        agent = FBAgent(small_config(cpr=cpr), OBS, ACT, goal_dim=goal_dim, seed=0)
        batch = random_batch(0)
        batch["next_goal"] = torch.randn(16, goal_dim, generator=torch.Generator().manual_seed(1)) * 2 - 3
        windows = {"obs": torch.randn(4, 8, goal_dim)} if cpr else None
        before = [p.clone() for p in agent.backward_net.parameters()]
        metrics = agent.update(batch, windows)
        assert all(np.isfinite(v) for v in metrics.values())
        assert any(
            not torch.equal(p, q) for p, q in zip(agent.backward_net.parameters(), before, strict=True)
        )
        assert agent.goal_normalizer is not agent.normalizer
        torch.testing.assert_close(agent.goal_normalizer.mean, batch["next_goal"].mean(0))
        torch.testing.assert_close(agent.normalizer.mean, batch["obs"].mean(0))
        goals = torch.randn(6, goal_dim)
        assert agent.backward(goals).shape == agent.goal_prompt(goals).shape == (6, D)
        assert agent.reward_prompt(goals, torch.rand(6)).shape == (D,)
        assert agent.sample_z(6, goal_obs=goals).shape == (6, D)
        assert agent.act(torch.randn(6, OBS), agent.sample_z(6)).shape == (6, ACT)
        with pytest.raises(RuntimeError):  # observations are not goals
            agent.backward(torch.randn(6, OBS))
        resumed = FBAgent(small_config(cpr=cpr), OBS, ACT, goal_dim=goal_dim, seed=5)
        resumed.load_state_dict(agent.state_dict())
        assert torch.equal(resumed.goal_normalizer.mean, agent.goal_normalizer.mean)
        torch.testing.assert_close(resumed.backward(goals), agent.backward(goals), rtol=0, atol=0)


def test_obs_normalization_off_is_an_exact_identity():
    agent = FBAgent(small_config(obs_normalization=False), OBS, ACT, seed=0)
    agent.update(random_batch(0))
    obs = torch.randn(4, OBS) * 50
    assert torch.equal(agent.normalizer(obs), obs)


def test_targets_move_by_polyak_averaging():
    agent = FBAgent(small_config(tau=0.25), OBS, ACT, seed=0)
    online_before = [p.clone() for p in agent.backward_net.parameters()]
    target_before = [p.clone() for p in agent.backward_target.parameters()]
    torch.testing.assert_close(online_before, target_before)
    agent.update(random_batch(0))
    pairs = zip(agent.backward_target.parameters(), agent.backward_net.parameters(), strict=True)
    for t0, (t1, o1) in zip(target_before, pairs, strict=True):
        torch.testing.assert_close(t1, 0.75 * t0 + 0.25 * o1)


def test_terminated_transitions_do_not_bootstrap():
    """With every transition terminated the FB loss cannot depend on the target networks."""
    batch = random_batch(0)
    batch["terminated"] = torch.ones(16)
    losses = []
    for scale in (1.0, 100.0):
        agent = FBAgent(small_config(), OBS, ACT, seed=0)
        with torch.no_grad():
            for p in agent.forward_target.parameters():
                p.mul_(scale)
        losses.append(agent.update(batch, generator=torch.Generator().manual_seed(1))["fb_loss"])
    assert losses[0] == losses[1]


@pytest.mark.slow
def test_aux_critic_learns_the_env_reward_and_the_actor_follows_it(one_thread):
    """The auxiliary critic's TD target is the batch's reward (no bootstrap where terminated), and
    its value enters the actor's loss: with weight 0 the actor's update is the plain FB one."""
    batch = random_batch(0, n=64)
    batch["terminated"] = torch.ones(64)
    batch["reward"] = batch["action"][:, 0].clone()  # reward the first action component
    agent = FBAgent(small_config(aux=1.0, actor_lr=1e-3), OBS, ACT, seed=0)
    first = agent.update(batch)
    for _ in range(300):
        last = agent.update(batch)
    assert last["aux_critic_loss"] < 0.05 * first["aux_critic_loss"]
    obs = batch["obs"]
    z = agent.sample_z(64, generator=torch.Generator().manual_seed(3))
    plain = FBAgent(small_config(actor_lr=1e-3), OBS, ACT, seed=0)
    for _ in range(301):
        plain.update(batch)
    # The shaped actor pushes the rewarded component up, beyond where FB alone leaves it.
    assert agent.act(obs, z)[:, 0].mean() > plain.act(obs, z)[:, 0].mean() + 0.3
    with pytest.raises(ValueError, match="'reward'"):
        agent.update({k: v for k, v in batch.items() if k != "reward"})


@pytest.mark.parametrize("cpr", [False, True])
def test_state_dict_round_trip_is_bitwise(cpr: bool, tmp_path):
    cfg = small_config(cpr=cpr, aux=0.5 if cpr else 0.0)
    source = FBAgent(cfg, OBS, ACT, seed=0)
    for i in range(3):
        source.update(random_batch(i), expert_batch(i) if cpr else None)
    torch.save(source.state_dict(), tmp_path / "agent.pt")
    resumed = FBAgent(cfg, OBS, ACT, seed=123)  # different init and RNG: all must come from the state
    resumed.load_state_dict(torch.load(tmp_path / "agent.pt", weights_only=True))
    for i in range(3, 5):
        a = source.update(random_batch(i), expert_batch(i) if cpr else None)
        b = resumed.update(random_batch(i), expert_batch(i) if cpr else None)
        assert a == b  # bitwise-equal floats
    g1, g2 = torch.Generator().manual_seed(7), torch.Generator().manual_seed(7)
    a = source.update(random_batch(9), expert_batch(9) if cpr else None, generator=g1)
    b = resumed.update(random_batch(9), expert_batch(9) if cpr else None, generator=g2)
    assert a == b
    for (ka, va), (kb, vb) in zip(source.state_dict().items(), resumed.state_dict().items(), strict=True):
        assert ka == kb
        if isinstance(va, dict) and "state" not in va:
            assert all(torch.equal(va[k], vb[k]) for k in va), ka


def test_rollout_z_resamples_every_n_steps_and_at_resets():
    agent = FBAgent(small_config(z_resample_steps=3), OBS, ACT, seed=0)
    rollout = RolloutZ(agent, num_envs=2, generator=torch.Generator().manual_seed(0))
    first = rollout.z.clone()
    z1 = rollout.step(torch.tensor([False, True])).clone()  # env 1 reset
    assert torch.equal(z1[0], first[0]) and not torch.equal(z1[1], first[1])
    z2 = rollout.step(torch.tensor([False, False])).clone()
    assert torch.equal(z2, z1)
    z3 = rollout.step(torch.tensor([False, False])).clone()  # env 0's third step: renewed
    assert not torch.equal(z3[0], z2[0]) and torch.equal(z3[1], z2[1])


def test_actor_exports_to_onnx_with_its_normalizer(tmp_path):
    agent = FBAgent(small_config(), OBS, ACT, seed=0)
    agent.update(random_batch(0))  # non-trivial normaliser statistics
    assert isinstance(agent.actor.normalizer, ObsNormalizer)
    obs, z = torch.randn(7, OBS) * 3 + 1, agent.sample_z(7)
    batch = torch.export.Dim("batch")
    path = tmp_path / "actor.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            agent.actor.eval(),
            (obs, z),
            str(path),
            input_names=["obs", "z"],
            dynamic_shapes={"obs": {0: batch}, "z": {0: batch}},
            dynamo=True,
            verbose=False,
        )
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (out,) = session.run(None, {"obs": obs.numpy(), "z": z.numpy()})
    np.testing.assert_allclose(out, agent.act(obs, z).numpy(), atol=1e-5)


# ---- learning: a 2-D point mass, state in [-1, 1]^2, action = a bounded velocity step -------------

STEP, HORIZON = 0.1, 50
TARGETS = [(0.5, 0.5), (-0.6, 0.3), (0.0, -0.7)]


def point_mass_step(state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    return torch.clamp(state + STEP * action, -1.0, 1.0)


def collect_random(num_episodes: int, g: torch.Generator) -> ReplayBuffer:
    """Reward-free data: uniformly random starts and uniformly random actions, HORIZON steps each."""
    buffer = ReplayBuffer(num_episodes * HORIZON, obs_dim=2, act_dim=2)
    state = torch.rand(num_episodes, 2, generator=g) * 2 - 1
    for _ in range(HORIZON):
        action = torch.rand(num_episodes, 2, generator=g) * 2 - 1
        next_state = point_mass_step(state, action)
        buffer.add(state, action, next_state, torch.zeros(num_episodes))  # time limits only
        state = next_state
    return buffer


def rollout(agent: FBAgent, z: torch.Tensor, starts: torch.Tensor) -> torch.Tensor:
    """States visited by the deterministic policy pi(., z) from each start: (HORIZON, K, 2)."""
    state, visited = starts, []
    for _ in range(HORIZON):
        state = point_mass_step(state, agent.act(state, z))
        visited.append(state)
    return torch.stack(visited)


@pytest.fixture
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.mark.slow
def test_fb_learns_zero_shot_rewards_and_goals_on_a_point_mass(one_thread):
    g = torch.Generator().manual_seed(0)
    buffer = collect_random(200, g)  # 10k transitions
    cfg = FBAlgoConfig(
        z_dim=16,
        forward_hidden_dims=[128, 128],
        backward_hidden_dims=[64, 64],
        actor_hidden_dims=[128, 128],
        batch_size=256,
        gamma=0.9,
        forward_lr=3e-4,
        backward_lr=3e-4,
        actor_lr=3e-4,
        ortho_coef=10.0,
    )
    agent = FBAgent(cfg, obs_dim=2, act_dim=2, seed=0)
    start = time.perf_counter()
    for _ in range(1000):
        metrics = agent.update(buffer.sample(cfg.batch_size, g))
    train_seconds = time.perf_counter() - start
    assert all(np.isfinite(v) for v in metrics.values())

    starts = torch.rand(32, 2, generator=g) * 2 - 1
    samples = buffer.sample(2000, g)["next_obs"]
    prompted, random_mean, goal_dist, random_dist = [], [], [], []
    for target in map(torch.tensor, TARGETS):

        def reward(s: torch.Tensor, target=target) -> torch.Tensor:
            return -(s - target).norm(dim=-1)

        z_reward = agent.reward_prompt(samples, reward(samples))
        prompted.append(reward(rollout(agent, z_reward, starts)).sum(0).mean().item())
        random_z = agent.sample_z(8, generator=g)  # uniform on the sphere (no goals given)
        random_runs = [rollout(agent, z, starts) for z in random_z]
        random_mean.append(float(np.mean([reward(r).sum(0).mean().item() for r in random_runs])))
        final = rollout(agent, agent.goal_prompt(target), starts)[-1]
        goal_dist.append((final - target).norm(dim=-1).mean().item())
        random_dist.append(float(np.mean([(r[-1] - target).norm(dim=-1).mean().item() for r in random_runs])))
    report = (
        f"trained {train_seconds:.1f}s; returns: prompted {prompted}, random z {random_mean}; "
        f"final goal distance: prompted {goal_dist}, random z {random_dist}"
    )
    print(report)  # shown with pytest -s or -rP
    # Every reward prompt beats random z's, and on average loses less than 70% of what they lose.
    assert all(p > r for p, r in zip(prompted, random_mean, strict=True)), report
    assert np.mean(prompted) > 0.7 * np.mean(random_mean), report
    # Goal prompts end at less than half the distance random z's end at.
    assert np.mean(goal_dist) < 0.5 * np.mean(random_dist), report


@pytest.mark.slow
def test_cpr_discriminator_separates_expert_windows_from_buffer_states(one_thread):
    """Experts sweep along the line y = 0.8; buffer states are uniform. After a short training the
    discriminator (and so the critic's reward) scores expert (s, z) pairs above buffer ones."""
    g = torch.Generator().manual_seed(0)
    buffer = collect_random(40, g)
    # A 2-D toy needs a sharper discriminator than the humanoid's penalty weight 10 allows.
    cpr = CPRConfig(
        enabled=True,
        discriminator_hidden_dims=[64, 64],
        critic_hidden_dims=[64, 64],
        discriminator_lr=1e-3,
        gradient_penalty=0.1,
    )
    cfg = FBAlgoConfig(
        z_dim=8,
        forward_hidden_dims=[64, 64],
        backward_hidden_dims=[32, 32],
        actor_hidden_dims=[64, 64],
        batch_size=128,
        cpr=cpr,
    )
    agent = FBAgent(cfg, obs_dim=2, act_dim=2, seed=0)

    def expert_windows(n: int) -> dict[str, torch.Tensor]:
        x0 = torch.rand(n, 1, generator=g) * 1.2 - 0.8
        x = x0 + 0.05 * torch.arange(cpr.expert_window).view(1, -1)
        return {"obs": torch.stack([x, torch.full_like(x, 0.8)], -1)}  # (n, 8, 2)

    for _ in range(300):
        metrics = agent.update(buffer.sample(cfg.batch_size, g), expert_windows(16))
    assert metrics["expert_logit"] > metrics["policy_logit"] + 1.0, metrics
    windows = expert_windows(64)["obs"]
    z = agent.expert_z(windows)
    with torch.no_grad():
        expert = agent.discriminator(windows[:, 0], z)
        policy = agent.discriminator(buffer.sample(64, g)["next_obs"], z)
    assert (expert.mean() - policy.mean()).item() > 1.0
