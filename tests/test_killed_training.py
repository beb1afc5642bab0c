"""A training SIGKILLed at any moment, mid-checkpoint included, resumes from its last complete
checkpoint; the logs it wrote stay readable, and nothing half-written is left to trip a later run."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from legged_rl.checkpoint import load_checkpoint
from legged_rl.cli import main
from legged_rl.logging.mcap_log import McapLog, read_run_scalars, read_scalars, run_segments
from legged_rl.train import latest_checkpoint

SAVE_INTERVAL = 3
TRAIN = [
    "num_envs=16",
    "progress=false",
    "algo.num_steps_per_env=8",
    f"algo.save_interval={SAVE_INTERVAL}",
    "backend.num_threads=1",
    # Wide layers make a checkpoint write last tens of ms, long enough to kill the run inside it.
    "algo.actor_hidden_dims=[512,512,512]",
    "algo.critic_hidden_dims=[512,512,512]",
    "max_iterations=100000",  # a killed run never reaches its end; the last resume sets a real one
]
TAG = "Loss/learning_rate"  # logged at every iteration
START_TIMEOUT_S = 60.0


class _Training:
    """One `legged-rl train` subprocess on the run folder, its output kept in a file for failures."""

    def __init__(self, run: Path, overrides: list[str], log: Path) -> None:
        self.run = run
        self.log = log
        with open(log, "ab") as out:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "legged_rl.cli", "train", f"run_dir={run}", *overrides],
                stdout=out,
                stderr=subprocess.STDOUT,
                env={**os.environ, "OMP_NUM_THREADS": "1"},
            )

    def output(self) -> str:
        return self.log.read_text()[-3000:]

    def wait_for_checkpoint_after(self, saved: int) -> int:
        """Blocks until a checkpoint past iteration `saved` is complete; returns its iteration."""
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            newest = _saved_iteration(self.run)
            if newest > saved:
                return newest
            assert self.proc.poll() is None, f"training exited early:\n{self.output()}"
            time.sleep(0.005)
        raise AssertionError(f"no checkpoint past {saved} within {START_TIMEOUT_S} s:\n{self.output()}")

    def kill_while_writing(self, iteration: int) -> bool:
        """SIGKILL as soon as the checkpoint of `iteration` is being written (its tmp file shows);
        True if the kill left that write unfinished."""
        tmp = self.run / f".model_{iteration}.pt.tmp"
        final = self.run / f"model_{iteration}.pt"
        deadline = time.monotonic() + START_TIMEOUT_S
        while not (tmp.exists() or final.exists()):
            assert time.monotonic() < deadline and self.proc.poll() is None, self.output()
            time.sleep(0.002)  # the write lasts tens of ms
        self.kill()
        return tmp.exists()

    def kill(self) -> None:
        assert self.proc.poll() is None, f"training ended before it was killed:\n{self.output()}"
        self.proc.send_signal(signal.SIGKILL)
        assert self.proc.wait(timeout=30) == -signal.SIGKILL

    def finish(self) -> None:
        assert self.proc.wait(timeout=120) == 0, self.output()


def _saved_iteration(run: Path) -> int:
    """Iteration of the newest complete checkpoint, -1 before the first."""
    try:
        return int(latest_checkpoint(run).stem.removeprefix("model_"))
    except Exception:
        return -1


def _next_save(iteration: int) -> int:
    return (iteration // SAVE_INTERVAL + 1) * SAVE_INTERVAL


def _killed_log(path: Path, steps: range, value: float) -> None:
    """What a killed writer leaves: its messages flushed, and no summary or footer."""
    log = McapLog(path)
    for step in steps:
        log.scalar(TAG, value, step)
        log.scalar("Train/mean_reward/time", value, step - steps.start)  # seconds into the segment
    log.flush()
    killed = path.read_bytes()
    log.close()
    path.write_bytes(killed)


def test_a_killed_log_reads_up_to_its_last_complete_message_at_any_cut(tmp_path: Path) -> None:
    whole = tmp_path / "whole.mcap"
    log = McapLog(whole)
    flushed = []
    for step in range(6):
        log.scalar(TAG, 0.5, step)
        log.flush()  # one chunk per message, as a training flushes at each checkpoint
        flushed.append(whole.stat().st_size)
    data = whole.read_bytes()
    log.close()
    cut = tmp_path / "cut.mcap"
    for size in range(len(data) + 1):  # every byte a kill could stop at, the lone opening magic included
        cut.write_bytes(data[:size])
        steps = [step for step, _ in read_scalars(cut).get(TAG, [])]
        complete = sum(size >= end for end in flushed)
        # Every flushed message, in order, and at most the one whose chunk is complete but whose
        # index records after it were cut.
        assert steps == list(range(len(steps))) and complete <= len(steps) <= complete + 1, size


def test_a_resumed_segment_replaces_what_the_killed_one_logged_past_its_checkpoint(tmp_path: Path) -> None:
    # The killed segment logged iterations 0..5, but its last checkpoint held 4 of them.
    _killed_log(tmp_path / "train.mcap", range(0, 6), value=1.0)
    _killed_log(tmp_path / "train.1.mcap", range(4, 8), value=2.0)
    curves = read_run_scalars(run_segments(tmp_path))
    assert curves[TAG] == [(0, 1.0), (1, 1.0), (2, 1.0), (3, 1.0), (4, 2.0), (5, 2.0), (6, 2.0), (7, 2.0)]
    # Tags against elapsed time restart in each segment and are all kept.
    assert len(curves["Train/mean_reward/time"]) == 6 + 4


def _check_killed_run(run: Path, segment_start: int, tmp_path: Path) -> int:
    """What a kill must leave: a loadable latest checkpoint, and a log segment that holds every
    iteration up to that checkpoint and that `legged-rl plot` reads. Returns the iterations done."""
    checkpoint = load_checkpoint(latest_checkpoint(run))
    done = checkpoint["iterations_done"]
    assert latest_checkpoint(run).name == f"model_{done - 1}.pt"
    steps = [step for step, _ in read_scalars(run_segments(run)[-1]).get(TAG, [])]
    assert steps[: done - segment_start] == list(range(segment_start, done)), (
        f"the killed segment lost logged iterations before its checkpoint ({done} done): {steps}"
    )
    assert main(["plot", str(run), "--out", str(tmp_path / f"plots_{done}")]) == 0
    return done


@pytest.mark.slow
def test_sigkilled_training_resumes_from_its_last_checkpoint(tmp_path: Path) -> None:
    rng = random.Random(7)  # the kill delays
    run = tmp_path / "run"
    log = tmp_path / "train.log"
    kills = ["after_delay", "mid_checkpoint", "after_delay"]
    training = _Training(run, TRAIN, log)
    done = 0
    cut_short = False
    for k, kill in enumerate(kills):
        # Each (re)started training must reach a new checkpoint of its own before it is killed.
        newest = training.wait_for_checkpoint_after(done - 1)
        # A resumed segment starts right after its checkpoint: no iteration is lost or redone.
        assert read_scalars(run_segments(run)[-1])[TAG][0][0] == done
        if kill == "mid_checkpoint":
            cut_short = training.kill_while_writing(_next_save(newest))
        else:
            time.sleep(rng.uniform(0.0, 0.6))
            training.kill()
        done = _check_killed_run(run, done, tmp_path)
        if kill == "mid_checkpoint" and cut_short:  # the half-written checkpoint is not the latest
            assert done == newest + 1
        last = k == len(kills) - 1
        training = _Training(run, ["resume=true", *([f"max_iterations={done + 2}"] if last else [])], log)
    training.finish()

    final = done + 2
    assert load_checkpoint(latest_checkpoint(run))["iterations_done"] == final
    assert len(run_segments(run)) == len(kills) + 1
    # Across every segment, each iteration is logged once: a resume replaces what a killed
    # segment logged past its last checkpoint.
    assert [step for step, _ in read_run_scalars(run_segments(run))[TAG]] == list(range(final))
    assert cut_short, "the mid-checkpoint kill came too late to leave a half-written checkpoint"
    assert not list(run.glob(".*.tmp")), "the resume left the half-written checkpoint behind"
