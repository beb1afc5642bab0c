"""Data-parallel training: two gloo ranks launched by torchrun on this machine.

The test runs this file under torchrun; as a script it is one rank of `legged-rl train` that also
records, for the test to read, its model before and after learning, its env commands, and every
write it made under the run folder (through a Python audit hook, so no hook lives in legged_rl).
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from legged_rl.logging.mcap_log import read_run_scalars, run_segments

# Every test here trains or starts a process: `make test-fast` skips them.
pytestmark = pytest.mark.slow

RANKS, ENVS, STEPS, ITERATIONS = 2, 16, 8, 3
REPO_ROOT = Path(__file__).resolve().parents[1]
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_ranks_train_one_model_on_different_envs(tmp_path: Path) -> None:
    run = tmp_path / "run"
    cmd = [
        sys.executable, "-m", "torch.distributed.run", f"--nproc_per_node={RANKS}",
        "--master_addr=127.0.0.1", f"--master_port={_free_port()}", __file__, str(tmp_path),
        "train", f"num_envs={ENVS}", f"max_iterations={ITERATIONS}", f"algo.num_steps_per_env={STEPS}",
        "progress=false", f"run_dir={run}",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # set, so torchrun does not warn that it sets it
    proc = subprocess.run(cmd, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rank0, rank1 = (torch.load(tmp_path / f"rank{r}.pt", weights_only=False) for r in range(RANKS))

    # Different seeds: different initial models (before rank 0's broadcast) and different commands.
    assert not _same(rank0["before"], rank1["before"])
    assert not torch.equal(rank0["commands"], rank1["commands"])
    # One model after several averaged updates (normalizer statistics included), and it learned.
    assert _same(rank0["after"], rank1["after"])
    assert not _same(rank0["after"], rank0["before"])

    # Rank 0's throughput and step count cover both ranks' samples.
    per_iteration = RANKS * ENVS * STEPS
    scalars = read_run_scalars(run_segments(run))
    fps, collect, learn = (scalars[f"Perf/{k}"] for k in ("total_fps", "collection_time", "learning_time"))
    assert [it for it, _ in fps] == list(range(ITERATIONS))
    for (_, f), (_, c), (_, lt) in zip(fps, collect, learn, strict=True):
        # rsl-rl logs int(samples / seconds), so fps * seconds lies within one second's worth below.
        assert per_iteration - (c + lt) - 1e-6 <= f * (c + lt) <= per_iteration + 1e-6
    totals = [int(n) for n in re.findall(r"Total steps:\s+(\d+)", proc.stdout)]
    assert totals == [per_iteration * (i + 1) for i in range(ITERATIONS)]  # printed by rank 0 alone

    # Only rank 0 wrote the run folder.
    assert rank1["writes"] == []
    assert {Path(p).name for p in rank0["writes"]} >= {"config.yaml", "train.mcap"}
    assert [p.name for p in run_segments(run)] == ["train.mcap"]
    expected = {"config.yaml", "model_0.pt", f"model_{ITERATIONS - 1}.pt", "train.mcap"}
    assert {p.name for p in run.iterdir()} == expected


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _model_state(runner) -> dict[str, torch.Tensor]:
    models = {"actor": runner.alg.actor, "critic": runner.alg.critic}
    return {f"{m}.{k}": v.clone() for m, model in models.items() for k, v in model.state_dict().items()}


def _written_paths(event: str, args: tuple) -> list:
    """The paths an audited event writes to (open for writing, mkdir, rename, remove)."""
    if event == "open":
        _, mode, flags = args
        writing = any(c in mode for c in "wax+") if isinstance(mode, str) else bool(flags & _WRITE_FLAGS)
        return [args[0]] if writing else []
    if event in ("os.mkdir", "os.remove", "os.rmdir"):
        return [args[0]]
    if event == "os.rename":  # os.replace too: how the atomic checkpoint and config writes land
        return [args[0], args[1]]
    return []


def _rank_main(out: Path, argv: list[str]) -> int:
    from legged_rl import cli
    from legged_rl.train import Runner

    run_dir = os.path.abspath(next(a.split("=", 1)[1] for a in argv if a.startswith("run_dir=")))
    writes: list[str] = []

    def audit(event: str, args: tuple) -> None:
        for path in _written_paths(event, args):
            if isinstance(path, str | bytes | os.PathLike):
                path = os.path.abspath(os.fsdecode(path))
                if path == run_dir or path.startswith(run_dir + os.sep):
                    writes.append(path)

    record: dict = {}
    learn = Runner.learn

    def recording_learn(self: Runner, *args, **kwargs) -> None:
        record["before"] = _model_state(self)
        learn(self, *args, **kwargs)
        record["after"] = _model_state(self)
        record["commands"] = self.env.commands.command.clone()

    Runner.learn = recording_learn
    sys.addaudithook(audit)
    code = cli.main(argv)
    torch.save({**record, "writes": writes}, out / f"rank{os.environ['RANK']}.pt")
    return code


if __name__ == "__main__":
    sys.exit(_rank_main(Path(sys.argv[1]), sys.argv[2:]))
