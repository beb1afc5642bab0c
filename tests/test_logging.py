"""MCAP run logs, their plots and the progress bar."""

from __future__ import annotations

import io
import json
import math
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import torch
from mcap.reader import make_reader
from rsl_rl.utils.utils import resolve_class

from legged_rl.logging import plot
from legged_rl.logging.code_version import git_state
from legged_rl.logging.mcap_log import (
    McapLog,
    read_scalars,
    read_topic,
    to_jsonable,
)
from legged_rl.logging.plot import _group_figure, find_run_mcap, load_run_curves, plot_run, plot_runs
from legged_rl.logging.progress import ProgressBar
from legged_rl.logging.rsl_writer import McapLogWriter

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _summary(path: Path):
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None, "a closed McapLog must have a summary section"
    return summary


def _messages(path: Path) -> list[tuple[str, int, dict]]:
    with open(path, "rb") as f:
        return [
            (channel.topic, message.log_time, json.loads(message.data))
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False)
        ]


def test_scalars_round_trip_exactly(tmp_path: Path) -> None:
    path = tmp_path / "nested" / "dir" / "run.mcap"  # parent dirs are created
    with McapLog(path) as log:
        log.scalar("Train/mean_reward", 0.1, 2)
        log.scalar("Train/mean_reward", 1.0 / 3.0, 0)  # out of step order on purpose
        log.scalar("Train/mean_reward", float("nan"), 1)
        log.scalar("Loss/value", float("inf"), 5)
        log.scalar("Loss/value", -2, 6)
        log.record("/rollout", {"step": 1, "value": 2.0, "extra": True})  # not a scalar: 3 keys
    scalars = read_scalars(path)
    assert set(scalars) == {"Train/mean_reward", "Loss/value"}
    reward = scalars["Train/mean_reward"]
    assert [step for step, _ in reward] == [0, 1, 2]
    assert reward[0][1] == 1.0 / 3.0 and reward[2][1] == 0.1  # bit-exact through JSON
    assert math.isnan(reward[1][1])
    loss = scalars["Loss/value"]
    assert math.isnan(loss[0][1]) and loss[1] == (6, -2.0)
    assert all(isinstance(step, int) and isinstance(value, float) for step, value in reward + loss)


def test_non_finite_values_are_valid_json_null(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with McapLog(path) as log:
        log.scalar("Train/x", float("nan"), 0)
        log.record("/data", {"a": [1.0, float("-inf")], "t": torch.tensor([1.5, float("nan")])})
    payloads = [m for _, _, m in _messages(path)]
    assert payloads == [{"step": 0, "value": None}, {"a": [1.0, None], "t": [1.5, None]}]
    scalar_schema = next(s for s in _summary(path).schemas.values() if s.name == "legged_rl.Scalar")
    schema = json.loads(scalar_schema.data)
    assert schema["properties"]["step"]["type"] == "integer"
    assert schema["properties"]["value"]["type"] == ["number", "null"]


def test_channels_use_json_and_jsonschema(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    custom = {"type": "object", "properties": {"q": {"type": "array"}}}
    with McapLog(path) as log:
        for step in range(3):  # repeated writes must reuse one channel per tag
            log.scalar("Train/a", step, step)
            log.scalar("Loss/b", step, step)
        log.record("/config", {"x": 1})
        log.record("/rollout", {"q": [0.1, 0.2]}, schema=custom)
    summary = _summary(path)
    topics = sorted(channel.topic for channel in summary.channels.values())
    assert topics == ["/Loss/b", "/Train/a", "/config", "/rollout"]
    for channel in summary.channels.values():
        assert channel.message_encoding == "json"
        assert summary.schemas[channel.schema_id].encoding == "jsonschema"
    by_topic = {c.topic: json.loads(summary.schemas[c.schema_id].data) for c in summary.channels.values()}
    assert by_topic["/rollout"] == custom
    assert by_topic["/config"]["type"] == "object"
    assert summary.statistics is not None and summary.statistics.message_count == 8


def test_log_time_never_goes_backwards(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with McapLog(path) as log:
        for step in range(50):
            log.scalar("Train/a", step, step)
        log.record("/sim", {"k": 0}, log_time_ns=time.time_ns() + 10**12)  # ahead of the wall clock
        with pytest.raises(ValueError, match="earlier"):
            log.record("/sim", {"k": 1}, log_time_ns=1)
        log.scalar("Train/a", 0.0, 50)
    times = [log_time for _, log_time, _ in _messages(path)]
    assert len(times) == 52
    assert all(b > a for a, b in zip(times, times[1:], strict=False))


def test_record_and_read_topic(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with McapLog(path) as log:
        log.record("/rollout", {"step": 0, "qpos": [0.0, 1.0]})
        log.record("/other", {"x": 1})
        log.record("/rollout", {"step": 1, "qpos": [2.0, 3.0]})
        with pytest.raises(TypeError):
            log.record("/bad", [1, 2])  # type: ignore[arg-type]
        with pytest.raises(ValueError, match="different schema"):
            log.record("/rollout", {"step": 2}, schema={"type": "object", "title": "other"})
    assert read_topic(path, "/rollout") == [{"step": 0, "qpos": [0.0, 1.0]}, {"step": 1, "qpos": [2.0, 3.0]}]
    assert read_topic(path, "/missing") == []
    assert "/bad" not in {c.topic for c in _summary(path).channels.values()}


def test_close_is_idempotent_and_blocks_writes(tmp_path: Path) -> None:
    log = McapLog(tmp_path / "run.mcap")
    log.scalar("Train/a", 1.0, 0)
    log.close()
    log.close()
    assert log.closed
    with pytest.raises(RuntimeError, match="closed"):
        log.scalar("Train/a", 2.0, 1)
    assert read_scalars(tmp_path / "run.mcap") == {"Train/a": [(0, 1.0)]}


def test_unfinished_file_is_readable_after_flush(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    log = McapLog(path)
    log.scalar("Train/a", 1.0, 0)
    log.flush()
    log.scalar("Train/a", 2.0, 1)  # still buffered: not visible yet
    assert read_scalars(path) == {"Train/a": [(0, 1.0)]}  # no footer yet, like a crashed run
    log.close()
    assert read_scalars(path) == {"Train/a": [(0, 1.0), (1, 2.0)]}


@dataclass
class _EnvCfg:
    num_envs: int = 4
    gains: tuple[float, ...] = (1.0, 2.0)
    path: Path = Path("/robots/go2.xml")
    nested: dict = field(default_factory=lambda: {"lin_vel": float("nan")})


class _Opaque:
    __slots__ = ()

    def __repr__(self) -> str:
        return "Opaque()"


def test_to_jsonable_handles_configs() -> None:
    converted = to_jsonable({"env": _EnvCfg(), 3: _Opaque(), "t": torch.tensor(2.5)})
    assert converted == {
        "env": {"num_envs": 4, "gains": [1.0, 2.0], "path": "/robots/go2.xml", "nested": {"lin_vel": None}},
        "3": "Opaque()",
        "t": 2.5,
    }
    json.dumps(converted, allow_nan=False)


def test_log_writer_via_rsl_rl_construction(tmp_path: Path) -> None:
    # The same path rsl_rl's Logger takes: resolve cfg["logger"], then writer_class(log_dir=..., **cfg).
    logger_cfg = {"class_name": "legged_rl.logging.rsl_writer:McapLogWriter", "flush_interval_s": 5.0}
    writer_class, writer_cfg = resolve_class(logger_cfg)
    writer = writer_class(log_dir=str(tmp_path / "run"), **writer_cfg)
    train_cfg = {"algorithm": {"learning_rate": 1e-3}, "num_steps_per_env": 24}
    writer.store_config(_EnvCfg(), train_cfg)
    writer.add_scalar("Train/mean_reward", torch.tensor(1.25), 0)
    writer.add_scalar("Train/mean_reward", torch.tensor(2.5), 1)
    writer.add_scalar("Perf/total_fps", 1000, 1)
    assert writer.latest == {"Train/mean_reward": 2.5, "Perf/total_fps": 1000.0}
    writer.save_model(str(tmp_path / "run" / "model_1.pt"), 1)
    writer.stop()
    writer.stop()

    path = tmp_path / "run" / "train.mcap"
    assert read_scalars(path) == {"Train/mean_reward": [(0, 1.25), (1, 2.5)], "Perf/total_fps": [(1, 1000.0)]}
    (config,) = read_topic(path, "/config")
    assert config["train_cfg"] == train_cfg
    assert config["env_cfg"]["num_envs"] == 4
    assert (config["git_revision"], config["git_dirty"]) == git_state()
    assert read_topic(path, "/checkpoints") == [{"path": "model_1.pt", "iteration": 1}]


def test_git_state_outside_a_repo(tmp_path: Path) -> None:
    assert git_state(tmp_path) == ("unknown", False)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_git_state_reports_revision_and_dirty(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def git(*args: str) -> str:
        identity = ["-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
        done = subprocess.run(
            ["git", *identity, *args], cwd=tmp_path, check=True, capture_output=True, text=True
        )
        return done.stdout.strip()

    git("init", "-q")
    (tmp_path / "a.txt").write_text("1")
    git("add", "a.txt")
    git("commit", "-q", "-m", "init")
    sha = git("rev-parse", "HEAD")
    assert len(sha) == 40
    assert git_state(tmp_path) == (sha, False)
    (tmp_path / "untracked.txt").write_text("x")
    assert git_state(tmp_path) == (sha, False)  # run outputs next to the code do not count
    (tmp_path / "a.txt").write_text("2")
    assert git_state(tmp_path) == (sha, True)

    monkeypatch.chdir(tmp_path)  # a run started in another repo records the code's checkout, not the cwd's
    writer = McapLogWriter(tmp_path / "logs")
    writer.store_config({}, {})
    writer.stop()
    (config,) = read_topic(tmp_path / "logs" / "train.mcap", "/config")
    assert config["git_revision"] != sha
    assert (config["git_revision"], config["git_dirty"]) == git_state()


def _write_run(run: Path) -> Path:
    writer = McapLogWriter(run)
    for it in range(30):
        writer.add_scalar("Train/mean_reward", it * 0.1, it)
        writer.add_scalar("Train/mean_episode_length", 10 + it, it)
        writer.add_scalar("Loss/surrogate", 1.0 / (it + 1), it)
        writer.add_scalar("Episode_Reward/tracking", float("nan") if it == 3 else it, it)
        writer.add_scalar("ungrouped", it, it)
    writer.stop()
    return run / "train.mcap"


def test_plot_run_writes_one_png_per_group(tmp_path: Path) -> None:
    mcap_path = _write_run(tmp_path / "run")
    out = tmp_path / "plots"
    paths = plot_run(mcap_path, out)
    assert sorted(p.name for p in paths) == ["Episode_Reward.png", "Loss.png", "Train.png", "misc.png"]
    for path in paths:
        data = path.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 1000
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in paths)  # no temp files left


def test_plot_run_tag_filter_and_run_folder(tmp_path: Path) -> None:
    _write_run(tmp_path / "run")
    paths = plot_run(tmp_path / "run", tmp_path / "plots", tags=["Loss/surrogate"])
    assert [p.name for p in paths] == ["Loss.png"]
    assert paths[0].read_bytes().startswith(PNG_MAGIC)
    with pytest.raises(ValueError, match="Loss/nope"):
        plot_run(tmp_path / "run", tmp_path / "plots", tags=["Loss/nope"])


def test_plot_runs_overlays_one_labelled_line_per_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _write_run(tmp_path / "a")
    writer = McapLogWriter(tmp_path / "b")  # a second run logging one shared tag and one of its own
    for it in range(10):
        writer.add_scalar("Train/mean_reward", -it, it)
        writer.add_scalar("Loss/estimator_kl", it, it)
    writer.stop()
    runs = {"ppo": tmp_path / "a", "dreamwaq": tmp_path / "b"}
    paths = plot_runs(runs, tmp_path / "plots", tags=["Train/mean_reward", "Loss/estimator_kl"])
    assert [p.name for p in paths] == ["Train.png", "Loss.png"]
    assert all(p.read_bytes().startswith(PNG_MAGIC) for p in paths)

    curves = {label: load_run_curves(path) for label, path in runs.items()}
    series = {label: c["Train/mean_reward"] for label, c in curves.items()}
    ax = _group_figure("Train", {"Train/mean_reward": series}).axes[0]
    assert [line.get_label() for line in ax.get_lines()] == ["ppo", "dreamwaq"]
    assert list(ax.get_lines()[1].get_ydata()) == [-it for it in range(10)]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["ppo", "dreamwaq"]
    # Through plot_runs itself: a tag only the second run logs keeps that run's colour.
    figures = {}
    monkeypatch.setattr(plot, "save_figure", lambda fig, path: figures.setdefault(path.name, fig))
    plot_runs(runs, tmp_path / "plots", tags=["Train/mean_reward", "Loss/estimator_kl"])
    assert [line.get_color() for line in figures["Train.png"].axes[0].get_lines()] == ["C0", "C1"]
    assert [line.get_color() for line in figures["Loss.png"].axes[0].get_lines()] == ["C1"]
    with pytest.raises(ValueError, match="Loss/nope"):
        plot_runs(runs, tmp_path / "plots", tags=["Loss/nope"])


def test_plot_single_run_has_no_legend(tmp_path: Path) -> None:
    curves = load_run_curves(_write_run(tmp_path / "run"))
    ax = _group_figure("Loss", {"Loss/surrogate": {"": curves["Loss/surrogate"]}}).axes[0]
    assert len(ax.get_lines()) == 1 and ax.get_legend() is None


def test_find_run_mcap(tmp_path: Path) -> None:
    mcap_path = _write_run(tmp_path / "run")
    assert find_run_mcap(tmp_path / "run") == mcap_path
    assert find_run_mcap(mcap_path) == mcap_path
    with pytest.raises(FileNotFoundError, match="does not exist"):
        find_run_mcap(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="train.mcap"):
        find_run_mcap(tmp_path / "empty")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(FileNotFoundError, match=".mcap"):
        find_run_mcap(tmp_path / "notes.txt")


def test_progress_bar_plain_output_when_not_a_tty() -> None:
    out = io.StringIO()
    with ProgressBar(10, start=2, file=out, log_interval_s=3600) as bar:
        bar.update(2, 12345.0, 1.5)  # first update prints a line
        bar.update(3, 12000.0, None)  # inside the interval: silent
        assert out.getvalue().count("\n") == 1
        bar.update(9, 11000.0, -0.25)  # last iteration always prints
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert "it 3/10" in lines[0] and "12,345 steps/s" in lines[0] and "reward 1.50" in lines[0]
    assert "it 10/10" in lines[1] and "11,000 steps/s" in lines[1] and "reward -0.25" in lines[1]
    assert "<" in lines[0]  # elapsed<remaining: the ETA
    assert "\r" not in out.getvalue()


def test_progress_bar_close_prints_pending_state() -> None:
    out = io.StringIO()
    bar = ProgressBar(100, file=out, log_interval_s=3600)
    bar.update(0, 10.0, None)
    bar.update(4, 10.0, 2.0)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "it 5/100" in lines[1] and "reward 2.00" in lines[1]
    assert "reward -" in lines[0]


def test_progress_bar_defaults_to_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    with ProgressBar(3) as bar:
        bar.update(2, 50.0, 0.5)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "it 3/3" in captured.err and "reward 0.50" in captured.err
