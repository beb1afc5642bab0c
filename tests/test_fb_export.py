"""An FB run to ONNX and into the sim2sim evaluator: the actor and B match torch, the contract carries
the prompts, and `eval --prompt` scores a reward prompt exactly as the training env rewards it.

The run is a tiny FBAgent with random weights (non-trivial normaliser statistics) saved as a runner
checkpoint, in a run folder whose config is composed from task=fb_tiny_quad."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime as ort
import pytest
import torch
import yaml
from omegaconf import OmegaConf
from test_export import SCHEMA, _decoded, schema_errors

from legged_rl.algos.fb import FBAgent
from legged_rl.checkpoint import atomic_torch_save
from legged_rl.cli import main
from legged_rl.compose import compose_config
from legged_rl.config import REPO_ROOT, RandomizationConfig
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import KEY_PREFIX, OPTIONAL_FIELDS, Contract
from legged_rl.errors import UserError
from legged_rl.eval import observations as eval_obs
from legged_rl.eval.policy import load_policy
from legged_rl.eval.prompt import PromptScorer, backward_features, prompt_params, reward_function
from legged_rl.eval.sim2sim import Sim2Sim
from legged_rl.export.fb_export import export_run
from legged_rl.export.onnx_export import export_run as export_any_run
from legged_rl.export.onnx_export import read_metadata
from legged_rl.train import CONFIG_FILE, atomic_write_text, load_run_config, make_env

INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
VELOCITY_POLICY = REPO_ROOT / "tests/data/velocity_flat_quadruped_v2.onnx"
Z_DIM, ACTION_BOUND = 8, 0.5


@dataclasses.dataclass
class FBRun:
    path: Path
    agent: FBAgent
    policy: Path
    prompts: dict[str, dict]
    """What RUN/prompts/*.json held, by name."""


def _write_run(run: Path) -> tuple[FBAgent, dict[str, dict]]:
    cfg = compose_config(
        [
            "task=fb_tiny_quad",
            "algo=fb",
            "num_envs=1",
            "progress=false",
            f"algo.z_dim={Z_DIM}",
            "algo.forward_hidden_dims=[32,32]",
            "algo.backward_hidden_dims=[16,16]",
            "algo.actor_hidden_dims=[32,32]",
            f"algo.action_bound={ACTION_BOUND}",
        ]
    )
    cfg.task.randomization = RandomizationConfig()  # the evaluator's model is the unrandomised one
    run.mkdir(parents=True)
    atomic_write_text(run / CONFIG_FILE, yaml.safe_dump(OmegaConf.to_container(OmegaConf.structured(cfg))))
    env = make_env(cfg, num_envs=1)
    obs_dim = env.get_observations()["policy"].shape[-1]
    goal_dim = env.backward_observation().shape[-1]
    agent = FBAgent(cfg.algo, obs_dim, env.num_actions, goal_dim=goal_dim, seed=0)
    g = torch.Generator().manual_seed(0)
    agent.normalizer.update(torch.randn(64, obs_dim, generator=g) * 2 + 0.5)
    agent.goal_normalizer.update(torch.randn(64, goal_dim, generator=g) * 0.3 + 0.1)
    atomic_torch_save({"agent": agent.state_dict(), "iterations_done": 1}, run / "model_1.pt")
    goals = torch.randn(32, goal_dim, generator=g) * 0.3
    prompts = {
        "walk": {
            "name": "walk",
            "kind": "reward",
            "z": agent.reward_prompt(goals, torch.rand(32, generator=g)),
        },
        "stand_up": {
            "name": "stand_up",
            "kind": "goal",
            "z": agent.goal_prompt(env.backward_observation()[0]),
        },
    }
    (run / "prompts").mkdir()
    for name, prompt in prompts.items():
        prompt.update(z=prompt["z"].tolist(), source={"test": name})
        (run / "prompts" / f"{name}.json").write_text(json.dumps(prompt))
    return agent, prompts


@pytest.fixture(scope="module")
def fb_run(tmp_path_factory: pytest.TempPathFactory) -> FBRun:
    run = tmp_path_factory.mktemp("fb") / "run"
    agent, prompts = _write_run(run)
    return FBRun(run, agent, export_run(run), prompts)


def test_export_writes_the_actor_and_b_matching_torch(fb_run: FBRun) -> None:
    assert fb_run.policy == fb_run.path / "policy.onnx"
    backward = fb_run.path / "policy_backward.onnx"
    assert backward.is_file()
    assert not list(fb_run.path.glob(".*.tmp")), "no partial writes left behind"
    agent, rng = fb_run.agent, np.random.default_rng(1)

    actor = ort.InferenceSession(str(fb_run.policy), providers=["CPUExecutionProvider"])
    assert [(i.name, i.shape[-1]) for i in actor.get_inputs()] == [("obs", agent.obs_dim), ("z", Z_DIM)]
    assert [o.name for o in actor.get_outputs()] == ["actions"]
    obs = rng.normal(0.5, 2.0, (5, agent.obs_dim)).astype(np.float32)
    z = agent.sample_z(5).numpy()
    (actions,) = actor.run(None, {"obs": obs, "z": z})
    expected = agent.act(torch.from_numpy(obs), torch.from_numpy(z)).numpy() * ACTION_BOUND
    np.testing.assert_allclose(actions, expected, atol=1e-5, rtol=0)
    assert np.abs(actions - expected / ACTION_BOUND).max() > 1e-3, "the action bound must be in the graph"

    b_session = ort.InferenceSession(str(backward), providers=["CPUExecutionProvider"])
    assert [(i.name, i.shape[-1]) for i in b_session.get_inputs()] == [("obs", agent.goal_dim)]
    goals = rng.normal(0.1, 0.5, (7, agent.goal_dim)).astype(np.float32)
    (b,) = b_session.run(None, {"obs": goals})
    np.testing.assert_allclose(b, agent.backward(torch.from_numpy(goals)).numpy(), atol=1e-5, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(b, axis=-1), math.sqrt(Z_DIM), rtol=1e-5)


def test_legged_rl_export_dispatches_to_the_fb_exporter(fb_run: FBRun, tmp_path: Path) -> None:
    out = export_any_run(fb_run.path, tmp_path / "fb.onnx")
    assert out == tmp_path / "fb.onnx" and (tmp_path / "fb_backward.onnx").is_file()
    assert load_policy(out)[1].backward["file"] == "fb_backward.onnx"


def test_contract_carries_b_and_the_prompts_and_round_trips(fb_run: FBRun) -> None:
    contract = load_policy(fb_run.policy)[1]
    cfg = load_run_config(fb_run.path)
    assert contract.command == {"kind": "prompt", "params": {}}
    assert contract.backward["file"] == "policy_backward.onnx"
    assert [t["name"] for t in contract.backward["observation"]] == [
        t.name for t in cfg.task.group_terms("backward")
    ]
    assert sum(t["size"] for t in contract.backward["observation"]) == fb_run.agent.goal_dim
    assert set(contract.prompts) == {"walk", "stand_up"}
    walk, goal = contract.prompts["walk"], contract.prompts["stand_up"]
    assert walk["kind"] == "reward" and walk["reward"] == {"function": "walk", "params": {"vx": 0.5}}
    assert goal["kind"] == "goal" and "reward" not in goal
    for name, saved in fb_run.prompts.items():
        assert contract.prompts[name]["z"] == saved["z"] and contract.prompts[name]["source"] == {
            "test": name
        }
    assert Contract.from_metadata(contract.to_metadata()) == contract
    assert schema_errors(_decoded(read_metadata(fb_run.policy)), SCHEMA) == []


def test_files_without_the_fb_fields_still_load() -> None:
    velocity = load_policy(VELOCITY_POLICY)[1]  # a v2 file, upgraded
    assert velocity.backward == {} and velocity.prompts == {}
    meta = velocity.to_metadata()
    for name in OPTIONAL_FIELDS:  # a v5 file written before them
        del meta[KEY_PREFIX + name]
    assert Contract.from_metadata(meta) == velocity


BAD_PROMPT_CONTRACTS = {
    "prompts on a velocity policy": ("velocity", lambda c: c["prompts"], "for prompt policies"),
    "a prompt of an unknown kind": ("prompt", lambda c: c["prompts"]["walk"].update(kind="dance"), "kind"),
    "a reward prompt without its reward": ("prompt", lambda c: c["prompts"]["walk"].pop("reward"), "exactly"),
    "z's of two lengths": ("prompt", lambda c: c["prompts"]["walk"]["z"].pop(), "differ in length"),
    "prompts without B": ("prompt", lambda c: c.update(backward={}), "needs a 'backward' block"),
}


@pytest.mark.parametrize("case", BAD_PROMPT_CONTRACTS.values(), ids=BAD_PROMPT_CONTRACTS.keys())
def test_bad_prompt_contract_is_refused_in_one_line(fb_run: FBRun, case) -> None:
    kind, break_it, message = case
    fields = dataclasses.asdict(load_policy(fb_run.policy)[1])
    if kind == "velocity":
        fields = {**dataclasses.asdict(load_policy(VELOCITY_POLICY)[1]), "prompts": fields["prompts"]}
        fields["backward"] = load_policy(fb_run.policy)[1].backward
    break_it(fields)
    with pytest.raises(ContractError, match=message) as err:
        Contract(**fields).validate()
    assert "\n" not in str(err.value)


def _lockstep_env_and_evaluator(fb_run: FBRun):
    env = make_env(load_run_config(fb_run.path), num_envs=1)
    env.add_noise = False
    sim = Sim2Sim(fb_run.policy)
    assert sim.model.nq == env.model.nq and sim.model.nv == env.model.nv
    return env, sim


def _copy_env_state(env, sim: Sim2Sim) -> None:
    sim.data.qpos[:] = env.qpos[0].numpy()
    sim.data.qvel[:] = env.qvel[0].numpy()
    mujoco.mj_setState(sim.model, sim.data, env.backend.state[0], INTEGRATION)
    sim.last_action[:] = env.last_action[0].numpy()


def test_evaluator_observes_and_rewards_prompts_as_the_training_env(fb_run: FBRun) -> None:
    env, sim = _lockstep_env_and_evaluator(fb_run)
    gen = torch.Generator().manual_seed(5)

    def small_action() -> torch.Tensor:  # small, so the robot stays up and env.step never resets
        return 0.3 * (2.0 * torch.rand(1, env.num_actions, generator=gen) - 1.0)

    for _ in range(5):
        _, _, done, _ = env.step(small_action())
        assert not done.any()
    _copy_env_state(env, sim)
    terms = sim.contract.backward["observation"]
    assert {"base_height", "base_lin_vel"} <= {t["name"] for t in terms}, "the state-only terms are compared"
    prompts = env.task_cfg.prompts
    rewards = {
        name: reward_function(
            name, {"function": p.reward, "params": dict(p.params)}, [t["name"] for t in terms]
        )
        for name, p in prompts.items()
    }
    scorer = PromptScorer(prompt_params(sim.contract, fb_run.policy, "walk", 0.5))
    scorer.reset(sim.robot)
    seen = {name: [] for name in prompts}
    for _ in range(8):
        np.testing.assert_allclose(
            sim.observe(), env.get_observations()["policy"][0].numpy(), rtol=0, atol=1e-6
        )
        backward = eval_obs.build_observation(terms, sim.state())
        np.testing.assert_allclose(backward, env.backward_observation()[0].numpy(), rtol=0, atol=1e-6)
        action = small_action()
        env.step(action)
        step = sim.robot.step_count
        sim.step(action[0].double().numpy())
        scorer.after_step(sim.robot, step)
        features = backward_features(terms, sim.state())
        for name, fn in rewards.items():
            expected = env.prompt_reward(name)[0].item()
            assert float(fn(features)) == pytest.approx(expected, abs=1e-6), name
            seen[name].append(expected)
        assert scorer.values[-1] == pytest.approx(env.prompt_reward("walk")[0].item(), abs=1e-6)
    assert all(max(v) > 1e-3 for v in seen.values()), f"every prompt's reward must be non-trivial: {seen}"
    assert np.ptp(seen["crouch"]) > 0, "the comparison must cover a changing state"


def test_goal_z_distance_is_measured_in_z_space(fb_run: FBRun) -> None:
    sim = Sim2Sim(fb_run.policy)
    sim.reset()
    params = prompt_params(sim.contract, fb_run.policy, "stand_up", 0.5)
    backward = eval_obs.build_observation(params["backward"]["observation"], sim.state())
    at_goal = fb_run.agent.backward(torch.from_numpy(backward)).tolist()
    distances = []
    for z in (at_goal, fb_run.prompts["walk"]["z"]):
        scorer = PromptScorer({**params, "prompt": {**params["prompt"], "z": z}})
        scorer.reset(sim.robot)
        scorer.after_step(sim.robot, 0)  # scores the robot's current state
        distances.append(scorer.values[-1])
    assert distances[0] < 1e-5, "B(s) of the goal state itself is at distance 0"
    expected = np.linalg.norm(np.array(at_goal) - np.array(fb_run.prompts["walk"]["z"])) / math.sqrt(Z_DIM)
    assert distances[1] == pytest.approx(expected, abs=1e-5) and distances[1] > 0.1


def _eval(policy: Path, out: Path, *extra: str) -> int:
    return main(
        ["eval", str(policy), "--episodes", "1", "--duration", "0.4", "--no-video", "--out", str(out), *extra]
    )


def test_eval_prompt_cli_writes_reports(fb_run: FBRun, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert _eval(fb_run.policy, tmp_path / "walk", "--prompt", "walk") == 0
    assert "prompt walk: reward" in capsys.readouterr().out
    report = json.loads((tmp_path / "walk" / "report.json").read_text())
    assert report["prompt"] == "walk" and report["prompt_kind"] == "reward"
    assert report["episodes"] == 1 and len(report["per_episode"]) == 1 and "falls" in report
    assert 0.0 <= report["prompt_reward_mean"] <= 1.0
    survival = report["survival_time_s"]
    assert report["prompt_return"] == pytest.approx(report["prompt_reward_mean"] * survival)

    assert _eval(fb_run.policy, tmp_path / "goal", "--prompt", "stand_up") == 0
    report = json.loads((tmp_path / "goal" / "report.json").read_text())
    assert report["prompt_kind"] == "goal"
    assert 0.0 <= report["goal_z_distance_min"] <= report["goal_z_distance_mean"] <= 2.0
    assert isinstance(report["goal_reached"], int) and report["goal_threshold"] == 0.5
    assert (report["time_to_goal_s"] is None) == (report["goal_reached"] == 0)


@pytest.mark.parametrize(
    "policy, extra, message",
    [
        ("fb", ["--prompt", "jump"], "unknown prompt 'jump' (this policy's prompts: stand_up, walk)"),
        ("fb", [], "--prompt NAME (its prompts: stand_up, walk)"),
        (
            "velocity",
            ["--prompt", "walk"],
            "--prompt needs an FB policy; this policy's command kind is 'velocity'",
        ),
    ],
)
def test_eval_prompt_bad_input_is_one_line_and_exit_2(
    fb_run: FBRun, tmp_path: Path, capsys: pytest.CaptureFixture, policy: str, extra: list[str], message: str
) -> None:
    path = fb_run.policy if policy == "fb" else VELOCITY_POLICY
    assert _eval(path, tmp_path / "eval", *extra) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_export_refuses_bad_prompt_files(fb_run: FBRun, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _write_run(run)
    bad = run / "prompts" / "walk.json"
    saved = json.loads(bad.read_text())
    bad.write_text(json.dumps({**saved, "z": saved["z"][:-1]}))
    with pytest.raises(UserError, match=f"z must be {Z_DIM} finite numbers"):
        export_run(run)
    bad.write_text(json.dumps({**saved, "name": "fly"}))
    with pytest.raises(UserError, match="reward prompt 'fly' is not in the run's task.prompts"):
        export_run(run)
    assert not list(run.glob("*.onnx")) and not list(run.glob(".*.tmp"))


SHIPPED_FB = REPO_ROOT / "assets" / "policies" / "fb_quadruped"


@pytest.mark.slow
@pytest.mark.parametrize("prompt", ["stand_still", "crouch"])
def test_shipped_fb_policy_reproduces_its_report(prompt: str, tmp_path: Path) -> None:
    """The shipped FB actor, prompted, scores what its eval_report.json says on the hardware-like
    quadruped (and stays up), from the contract's z alone."""
    model = "assets/robots/quadruped/quadruped_hw.xml"
    shipped = json.loads((SHIPPED_FB / "eval_report.json").read_text())
    row = next(r for r in shipped["rows"] if r["prompt"] == prompt and r["model"] == model)
    args = ["eval", str(SHIPPED_FB / "policy.onnx"), "--prompt", prompt, "--episodes", "10"]
    args += ["--duration", "10", "--no-video", "--model", str(REPO_ROOT / model), "--out", str(tmp_path)]
    assert main(args) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["falls"] == row["falls"] == 0
    assert report["prompt_reward_mean"] == pytest.approx(row["prompt_reward_mean"], rel=1e-3)
