"""Bad input gets one clear line on stderr and exit code 2: never a traceback, never lost work.

Every CLI case runs the real `legged-rl` entry point in a subprocess, as a user would.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import onnx
import pytest
import torch
import yaml
from conftest import small_config

from legged_rl import registry
from legged_rl.train import make_env

EXIT_USAGE = 2
TINY_TRAIN = ["num_envs=4", "max_iterations=1", "algo.num_steps_per_env=4", "progress=false"]


def run_cli(*args: str | Path, cwd: Path, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "legged_rl.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def assert_one_line_error(result: subprocess.CompletedProcess[str], command: str, *fragments: str) -> str:
    """Exit 2, no traceback, exactly one non-empty stderr line `legged-rl <command>: error: ...`."""
    output = f"--- stdout\n{result.stdout}\n--- stderr\n{result.stderr}"
    assert "Traceback" not in result.stdout + result.stderr, output
    assert result.returncode == EXIT_USAGE, output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected exactly one stderr line\n{output}"
    line = lines[0]
    assert line.startswith(f"legged-rl {command}: error:"), line
    for fragment in fragments:
        assert fragment in line, f"{fragment!r} not in {line!r}"
    return line


def train_error(tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess[str]:
    return run_cli("train", *TINY_TRAIN, f"run_dir={tmp_path / 'run'}", *overrides, cwd=tmp_path)


def latest_checkpoint(run_dir: Path) -> Path:
    return max(run_dir.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))


def snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def run_copy(tiny_run: Path, tmp_path: Path) -> Path:
    """A private copy of the session's tiny trained + exported run, free to damage."""
    return Path(shutil.copytree(tiny_run, tmp_path / "run"))


def corrupt_latest_checkpoint(run_dir: Path) -> Path:
    checkpoint = latest_checkpoint(run_dir)
    checkpoint.write_bytes(b"this is not a torch checkpoint\n" * 8)
    return checkpoint


# ----- train: config input -----


@pytest.mark.slow
def test_unknown_task_lists_close_match_and_all_tasks(tmp_path: Path) -> None:
    line = assert_one_line_error(
        train_error(tmp_path, "task=velocity_flat_tiny"),
        "train",
        "velocity_flat_tiny",
        "velocity_flat_tiny_quad",
    )
    assert "did you mean" in line.lower()
    available = line.lower().split("available tasks", 1)
    assert len(available) == 2, line
    for name in registry.task_names():
        assert name in available[1], f"task {name!r} missing from the list in {line!r}"
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_unknown_config_key(tmp_path: Path) -> None:
    assert_one_line_error(train_error(tmp_path, "foo=1"), "train", "foo")
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_config_the_env_rejects_is_a_one_line_error(tmp_path: Path) -> None:
    # Hydra accepts a new reward key; the env knows no such term and says which ones exist.
    result = train_error(tmp_path, "+task.rewards.foo=1.0")
    assert_one_line_error(result, "train", "unknown reward terms ['foo']", "track_lin_vel_xy")


@pytest.mark.slow
def test_wrong_type_names_key_value_and_expected_type(tmp_path: Path) -> None:
    line = assert_one_line_error(train_error(tmp_path, "num_envs=abc"), "train", "num_envs", "abc")
    assert "int" in line.lower(), f"the expected type is not named: {line!r}"


@pytest.mark.slow
@pytest.mark.parametrize("override", ["num_envs", "=3", "num_envs=[1,"])
def test_malformed_override_is_quoted(tmp_path: Path, override: str) -> None:
    assert_one_line_error(train_error(tmp_path, override), "train", override)
    assert not (tmp_path / "run").exists()


# ----- train: resume -----


@pytest.mark.slow
def test_resume_without_run_dir(tmp_path: Path) -> None:
    result = run_cli("train", *TINY_TRAIN, "resume=true", cwd=tmp_path)
    assert_one_line_error(result, "train", "resume", "run_dir")


@pytest.mark.slow
def test_resume_with_corrupt_checkpoint(run_copy: Path, tmp_path: Path) -> None:
    checkpoint = corrupt_latest_checkpoint(run_copy)
    result = run_cli(
        "train", "resume=true", f"run_dir={run_copy}", "max_iterations=3", "progress=false", cwd=tmp_path
    )
    assert_one_line_error(result, "train", checkpoint.name, "corrupt")


@pytest.mark.slow
def test_resume_with_config_that_does_not_fit_checkpoint(run_copy: Path, tmp_path: Path) -> None:
    result = run_cli(
        "train",
        "resume=true",
        f"run_dir={run_copy}",
        "algo.actor_hidden_dims=[64]",
        "max_iterations=3",
        "progress=false",
        cwd=tmp_path,
    )
    assert_one_line_error(result, "train", latest_checkpoint(run_copy).name, "does not fit")


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["corrupt_checkpoint", "override_does_not_fit"])
def test_failed_resume_leaves_the_run_untouched(run_copy: Path, tmp_path: Path, damage: str) -> None:
    """A resume that cannot start must not rewrite the run (config.yaml included): never lost work."""
    extra = []
    if damage == "corrupt_checkpoint":
        corrupt_latest_checkpoint(run_copy)
    else:
        extra = ["algo.actor_hidden_dims=[64]"]
    before = snapshot(run_copy)
    result = run_cli(
        "train",
        "resume=true",
        f"run_dir={run_copy}",
        "max_iterations=3",
        "progress=false",
        *extra,
        cwd=tmp_path,
    )
    assert result.returncode == EXIT_USAGE, result.stderr
    after = snapshot(run_copy)
    changed = sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))
    assert not changed, f"a failed resume changed {changed}"


# ----- export -----


@pytest.mark.slow
def test_export_folder_that_is_not_a_run(tmp_path: Path) -> None:
    folder = tmp_path / "not_a_run"
    folder.mkdir()
    (folder / "notes.txt").write_text("hello\n")
    assert_one_line_error(
        run_cli("export", folder, cwd=tmp_path), "export", str(folder), "not a legged_rl run"
    )
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_export_missing_folder(tmp_path: Path) -> None:
    folder = tmp_path / "no_such_run"
    assert_one_line_error(run_cli("export", folder, cwd=tmp_path), "export", str(folder))
    assert not folder.exists()


@pytest.mark.slow
def test_export_run_without_checkpoint(run_copy: Path, tmp_path: Path) -> None:
    for checkpoint in run_copy.glob("model_*.pt"):
        checkpoint.unlink()
    onnx_before = (run_copy / "policy.onnx").read_bytes()
    assert_one_line_error(run_cli("export", run_copy, cwd=tmp_path), "export", "no checkpoint", str(run_copy))
    assert (run_copy / "policy.onnx").read_bytes() == onnx_before


@pytest.mark.slow
def test_export_corrupt_checkpoint_keeps_existing_onnx(run_copy: Path, tmp_path: Path) -> None:
    onnx_before = (run_copy / "policy.onnx").read_bytes()
    checkpoint = corrupt_latest_checkpoint(run_copy)
    assert_one_line_error(run_cli("export", run_copy, cwd=tmp_path), "export", checkpoint.name, "corrupt")
    assert (run_copy / "policy.onnx").read_bytes() == onnx_before
    assert not list(run_copy.glob(".*.tmp")), "a failed export left a temporary file"


@pytest.mark.slow
def test_export_checkpoint_that_does_not_fit_config(run_copy: Path, tmp_path: Path) -> None:
    config_path = run_copy / "config.yaml"
    config = yaml.safe_load(config_path.read_text())
    config["algo"]["actor_hidden_dims"] = [64]
    config_path.write_text(yaml.safe_dump(config))
    onnx_before = (run_copy / "policy.onnx").read_bytes()
    line = run_cli("export", run_copy, cwd=tmp_path)
    assert_one_line_error(line, "export", latest_checkpoint(run_copy).name, "does not fit")
    assert (run_copy / "policy.onnx").read_bytes() == onnx_before


# ----- eval -----


def eval_cli(policy: Path, tmp_path: Path, *extra: str | Path) -> subprocess.CompletedProcess[str]:
    args = ("--episodes", "1", "--duration", "0.1", "--no-video", "--out", tmp_path / "eval", *extra)
    return run_cli("eval", policy, *args, cwd=tmp_path)


def edited_policy(tiny_run: Path, out: Path, key: str, edit) -> Path:
    """A copy of the tiny run's ONNX with metadata entry `key` passed through `edit` (None drops it)."""
    model = onnx.load(str(tiny_run / "policy.onnx"))
    props = model.metadata_props
    index = next(i for i, p in enumerate(props) if p.key == key)
    if edit is None:
        del props[index]
    else:
        props[index].value = json.dumps(edit(json.loads(props[index].value)))
    onnx.save(model, str(out))
    return out


@pytest.mark.slow
def test_eval_missing_policy(tmp_path: Path) -> None:
    policy = tmp_path / "missing.onnx"
    assert_one_line_error(eval_cli(policy, tmp_path), "eval", str(policy), "not found")
    assert not (tmp_path / "eval").exists()


@pytest.mark.slow
def test_eval_file_that_is_not_onnx(tmp_path: Path) -> None:
    policy = tmp_path / "policy.onnx"
    policy.write_bytes(b"definitely not a protobuf\n")
    line = assert_one_line_error(eval_cli(policy, tmp_path), "eval", str(policy))
    assert "onnx" in line.lower().replace(str(policy).lower(), "")


@pytest.mark.slow
def test_eval_policy_missing_a_contract_key(tiny_run: Path, tmp_path: Path) -> None:
    keys = [p.key for p in onnx.load(str(tiny_run / "policy.onnx")).metadata_props]
    key = next(k for k in keys if k.startswith("legged_rl.") and k != "legged_rl.version")
    policy = edited_policy(tiny_run, tmp_path / "no_key.onnx", key, None)
    assert_one_line_error(eval_cli(policy, tmp_path), "eval", key)


@pytest.mark.slow
def test_eval_contract_joint_not_in_model(tiny_run: Path, tmp_path: Path) -> None:
    def rename_first(names: list[str]) -> list[str]:
        return ["no_such_joint", *names[1:]]

    policy = edited_policy(tiny_run, tmp_path / "bad_joint.onnx", "legged_rl.joint_names", rename_first)
    assert_one_line_error(eval_cli(policy, tmp_path), "eval", "no_such_joint")


@pytest.mark.slow
def test_eval_observation_layout_does_not_match_input(tiny_run: Path, tmp_path: Path) -> None:
    def grow_first_term(terms: list[dict]) -> list[dict]:
        terms[0]["size"] += 1
        return terms

    policy = edited_policy(tiny_run, tmp_path / "bad_obs.onnx", "legged_rl.observation", grow_first_term)
    in_dim = onnx.load(str(policy)).graph.input[0].type.tensor_type.shape.dim[-1].dim_value
    assert_one_line_error(eval_cli(policy, tmp_path), "eval", str(in_dim), str(in_dim + 1))


@pytest.mark.slow
def test_eval_model_that_does_not_parse(tiny_run: Path, tmp_path: Path) -> None:
    mjcf = tmp_path / "broken.xml"
    mjcf.write_text("<mujoco>\n  <worldbody>\n    <body name='torso'>\n</mujoco>\n")
    result = eval_cli(tiny_run / "policy.onnx", tmp_path, "--model", mjcf)
    assert_one_line_error(result, "eval", str(mjcf), "does not load")


@pytest.mark.slow
def test_eval_missing_model(tiny_run: Path, tmp_path: Path) -> None:
    mjcf = tmp_path / "missing.xml"
    result = eval_cli(tiny_run / "policy.onnx", tmp_path, "--model", mjcf)
    assert_one_line_error(result, "eval", str(mjcf), "not found")


# ----- plot -----


@pytest.mark.slow
def test_plot_missing_run(tmp_path: Path) -> None:
    run = tmp_path / "no_such_run"
    assert_one_line_error(run_cli("plot", run, cwd=tmp_path), "plot", str(run), "does not exist")
    assert not run.exists()


def _logged_run(run: Path) -> Path:
    from legged_rl.logging.rsl_writer import McapLogWriter

    writer = McapLogWriter(run)
    writer.add_scalar("Train/mean_reward", 1.0, 0)
    writer.stop()
    return run


@pytest.mark.slow
def test_plot_several_runs_need_out_and_known_tags(tmp_path: Path) -> None:
    a, b = _logged_run(tmp_path / "a"), _logged_run(tmp_path / "b")
    assert_one_line_error(run_cli("plot", a, b, cwd=tmp_path), "plot", "--out")
    result = run_cli("plot", a, "--tags", "Train/nope", cwd=tmp_path)
    assert_one_line_error(result, "plot", "Train/nope", "Train/mean_reward")
    other_a = _logged_run(tmp_path / "c" / "a")  # another run folder also named "a"
    result = run_cli("plot", a, f"x={b}", other_a, "--out", tmp_path / "p", cwd=tmp_path)
    assert_one_line_error(result, "plot", "share a label")
    assert not (tmp_path / "p").exists()


# ----- in process: an exploded simulation is reset and counted, not fatal -----


@pytest.mark.parametrize(
    "bad_value", [float("nan"), float("inf"), 1e4, 1e9], ids=["nan", "inf", "1e4", "1e9"]
)
def test_exploded_env_is_reset_and_counted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, bad_value: float
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working folder on warnings
    env = make_env(small_config())
    env.qvel[0] = bad_value  # zero-copy view over the simulator's state
    obs, rewards, dones, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    for group, values in obs.items():
        assert torch.isfinite(values).all(), group
    assert torch.isfinite(rewards).all(), rewards
    assert dones[0] == 1.0, "the exploded env was not reported done"
    assert env.exploded_total == 1
    log = extras["log"]
    assert log.get("Env/exploded_resets_total") == 1.0, log
    assert all(math.isfinite(v) for v in log.values()), log
    assert torch.isfinite(env.qpos).all() and torch.isfinite(env.qvel).all()
