"""The algorithm registry: lookup, a new algorithm trained through train.py unchanged, and the env
state a checkpoint keeps (old checkpoints included)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from conftest import small_config

from legged_rl import algorithms
from legged_rl.algorithms import Algorithm, PolicyExport, algorithm_names, get_algorithm, register
from legged_rl.checkpoint import load_checkpoint
from legged_rl.compose import compose_config
from legged_rl.config import AlgoConfig
from legged_rl.errors import UserError
from legged_rl.export.onnx_export import export_run
from legged_rl.train import CONFIG_FILE, Runner, load_run_config, make_env, rsl_rl_config, train

ROUGH = [
    "terrain=rough",
    "terrain.num_levels=4",
    "terrain.num_tiles_per_level=2",
    "terrain.tile_size_m=4",
    "terrain.border_m=1",
    "terrain.platform_size_m=2",
]


def test_the_rsl_rl_algorithms_are_registered() -> None:
    assert algorithm_names()[:3] == ["ppo", "dreamwaq", "distillation"]
    for name in ("ppo", "dreamwaq", "distillation"):
        assert algorithms.algo_schema(name) is AlgoConfig
    assert get_algorithm("ppo").policy_export().role == "actor"
    assert get_algorithm("distillation").policy_export().role == "student"
    assert get_algorithm("dreamwaq").policy_export().estimates
    with pytest.raises(ValueError, match="already registered"):
        register(get_algorithm("ppo"))


def _one_line_unknown(err: pytest.ExceptionInfo[UserError]) -> None:
    message = str(err.value)
    assert "\n" not in message and "unknown algo 'bogus'" in message
    assert "ppo, dreamwaq, distillation" in message


def test_an_unknown_algorithm_is_a_one_line_user_error(tmp_path: Path) -> None:
    with pytest.raises(UserError) as err:
        get_algorithm("bogus")
    _one_line_unknown(err)
    with pytest.raises(UserError) as err:
        compose_config(["algo.name=bogus"])
    _one_line_unknown(err)
    cfg = small_config(f"run_dir={tmp_path / 'run'}")
    with pytest.raises(UserError) as err:
        train(dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, name="bogus")))
    _one_line_unknown(err)


# ----- a new algorithm: its own schema and runner, no edit to train.py -----
@dataclasses.dataclass
class DummyAlgoConfig:
    name: str = "dummy"
    horizon: int = 3


class FakeRunner:
    """Records what train.py asks of it."""

    def __init__(self, cfg, env, run_dir: Path, progress: bool) -> None:
        self.built_with = (cfg, env, run_dir, progress)
        self.current_learning_iteration = 0
        self.loaded: list[str] = []
        self.learned: list[int] = []

    def load(self, path: str) -> None:
        self.loaded.append(path)
        self.current_learning_iteration = 1

    def learn(self, num_learning_iterations: int) -> None:
        self.learned.append(num_learning_iterations)


@pytest.fixture
def dummy_algorithm():
    built: list[FakeRunner] = []

    def build_runner(cfg, env, run_dir, progress):
        built.append(FakeRunner(cfg, env, run_dir, progress))
        return built[-1]

    def prepare(cfg):
        return dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, horizon=cfg.algo.horizon + 1))

    register(Algorithm(name="dummy", schema=DummyAlgoConfig, build_runner=build_runner, prepare=prepare))
    yield built
    algorithms.unregister("dummy")


def test_a_registered_algorithm_trains_and_resumes_through_train(dummy_algorithm, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    cfg = dataclasses.replace(small_config("max_iterations=1", f"run_dir={run_dir}"), algo=DummyAlgoConfig())
    assert train(cfg) == run_dir
    (runner,) = dummy_algorithm
    built_cfg, env, built_dir, progress = runner.built_with
    assert built_cfg.algo == DummyAlgoConfig(horizon=4), "prepare ran before the runner was built"
    assert env.num_envs == 16 and built_dir == run_dir and progress is False
    assert runner.learned == [1] and runner.loaded == []

    # The run's config is read back with the algorithm's own schema, picked by its name.
    saved = load_run_config(run_dir)
    assert saved.algo == DummyAlgoConfig(horizon=4)
    with pytest.raises(UserError, match="algo.horizon"):
        load_run_config(run_dir, ["algo.horizon=abc"])
    with pytest.raises(UserError, match="not in 'DummyAlgoConfig'"):
        load_run_config(run_dir, ["algo.num_steps_per_env=4"])

    (run_dir / "model_0.pt").write_bytes(b"")  # the fake's checkpoint: train only finds it
    train(load_run_config(run_dir, ["resume=true", "max_iterations=3"]))
    resumed = dummy_algorithm[-1]
    assert resumed.loaded == [str(run_dir / "model_0.pt")] and resumed.learned == [2]


def test_an_algorithm_without_an_export_says_so(dummy_algorithm, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    train(dataclasses.replace(small_config("max_iterations=1", f"run_dir={run_dir}"), algo=DummyAlgoConfig()))
    (run_dir / "model_0.pt").write_bytes(b"")
    with pytest.raises(UserError, match="algo=dummy has no ONNX export"):
        export_run(run_dir)


def test_a_schema_must_be_a_dataclass_with_a_name() -> None:
    bad = Algorithm(name="bad", schema=dict, build_runner=FakeRunner)
    with pytest.raises(TypeError, match="dataclass with a `name` field"):
        bad.config_schema()
    # Hooks may be `module:attr` strings, resolved when first used.
    lazy = PolicyExport(role="actor", model_config="legged_rl.train:mlp_actor_config")
    assert lazy.model(small_config())["class_name"] == "MLPModel"


# ----- env state in checkpoints -----
def test_env_state_round_trips_the_terrain_curriculum() -> None:
    cfg = small_config(*ROUGH)
    env = make_env(cfg, num_envs=8)
    reached = np.array([3, 3, 2, 3, 1, 3, 2, 3])
    env.terrain.curriculum.levels[:] = reached
    state = env.state_dict()
    assert set(state) == {"terrain_levels"}, "a velocity command keeps no state"

    fresh = make_env(cfg, num_envs=8)
    fresh.load_state_dict(state)
    assert np.array_equal(fresh.terrain.curriculum.levels, reached)
    wider = make_env(cfg, num_envs=16)
    wider.load_state_dict(state)
    assert set(wider.terrain.curriculum.levels.tolist()) <= {1, 2, 3}
    assert make_env(small_config(), num_envs=4).state_dict() == {}, "flat ground has no curriculum"


def test_runner_checkpoints_keep_env_state_and_read_the_old_layout(tmp_path: Path) -> None:
    cfg = small_config(*ROUGH)
    runner = Runner(
        make_env(cfg, num_envs=8), rsl_rl_config(cfg), log_dir=str(tmp_path / "a"), progress=False
    )
    reached = np.array([3, 3, 2, 3, 1, 3, 2, 3])
    runner.env.terrain.curriculum.levels[:] = reached
    runner.save(str(tmp_path / "model_4.pt"))
    saved = load_checkpoint(tmp_path / "model_4.pt")  # the safe loader reads it
    assert np.array_equal(saved["env_state"]["terrain_levels"].numpy(), reached)
    assert "terrain_levels" not in saved

    # Checkpoints written before `env_state` kept the levels (and command state) at top level.
    old = {k: v for k, v in saved.items() if k != "env_state"}
    old["terrain_levels"] = saved["env_state"]["terrain_levels"]
    torch.save(old, tmp_path / "model_old.pt")
    resumed = Runner(
        make_env(cfg, num_envs=8), rsl_rl_config(cfg), log_dir=str(tmp_path / "b"), progress=False
    )
    assert not np.array_equal(resumed.env.terrain.curriculum.levels, reached)
    resumed.load(str(tmp_path / "model_old.pt"))
    assert np.array_equal(resumed.env.terrain.curriculum.levels, reached)
    assert resumed.current_learning_iteration == saved["iterations_done"]


def test_a_checkpoint_of_another_algorithm_is_refused(tmp_path: Path) -> None:
    cfg = small_config()
    runner = Runner(
        make_env(cfg, num_envs=4), rsl_rl_config(cfg), log_dir=str(tmp_path / "a"), progress=False
    )
    runner.save(str(tmp_path / "model_0.pt"))
    state = load_checkpoint(tmp_path / "model_0.pt")
    state["student_state_dict"] = state.pop("actor_state_dict")
    torch.save(state, tmp_path / "model_1.pt")
    with pytest.raises(UserError, match="does not fit algo=ppo: it has no actor_state_dict"):
        runner.load(str(tmp_path / "model_1.pt"))


@pytest.mark.slow
def test_saved_config_names_its_algorithm(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    train(small_config("max_iterations=1", "algo.num_steps_per_env=4", f"run_dir={run_dir}"))
    assert yaml.safe_load((run_dir / CONFIG_FILE).read_text())["algo"]["name"] == "ppo"
    assert isinstance(load_run_config(run_dir).algo, AlgoConfig)
