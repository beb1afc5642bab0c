"""Minimal reproducer of the MJX-on-CPU hang: jit(vmap(scan(mjx.step))) at growing batch sizes.

Only jax, mujoco and mujoco-mjx (no legged_rl): a small floating-base quadruped is built from an
inline MJCF. Each (variant, num_envs) case runs in a child process; one whose CPU time stands still
for --idle seconds is reported as HANG, with a summary of its threads' native stacks (gdb), and the
sweep goes on.

    python scripts/mjx_cpu_hang_repro.py                                   # every variant
    python scripts/mjx_cpu_hang_repro.py --variants default no_ynn --num-envs 256 1024
    python scripts/mjx_cpu_hang_repro.py --child default 256 50            # one case, in-process

A variant changes one suspect: an XLA flag or environment variable set before jax is imported,
torch imported first, the model's integrator or solver, or the batch run in sequential chunks.
Measured results and the cause (jaxlib's batched LAPACK Cholesky): docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

MJCF = """
<mujoco>
  <option timestep="0.005" OPTION iterations="4" ls_iterations="8"/>
  <default>
    <joint axis="0 1 0" damping="0.05" armature="0.005"/>
    <geom contype="0" conaffinity="0" type="capsule" size="0.012" mass="0.12"/>
    <position kp="20" kv="0.5" forcerange="-4 4"/>
  </default>
  <worldbody>
    <geom type="plane" size="0 0 0.05" conaffinity="1" condim="3"/>
    <body name="base" pos="0 0 0.22">
      <freejoint/>
      <geom type="box" size="0.14 0.07 0.03" mass="1.5" contype="1"/>
      LEGS
    </body>
  </worldbody>
  <actuator>ACTUATORS</actuator>
</mujoco>
"""
LEG = """
      <body pos="{x} {y} 0">
        <joint name="{name}_hip" range="-1.6 1.6"/>
        <geom fromto="0 0 0 0 0 -0.11"/>
        <body pos="0 0 -0.11">
          <joint name="{name}_knee" range="-2.6 -0.2"/>
          <geom fromto="0 0 0 0 0 -0.11"/>
          <geom type="sphere" size="0.018" pos="0 0 -0.11" contype="1" condim="3" mass="0.02"/>
        </body>
      </body>"""
LEGS = {"FL": (0.12, 0.09), "FR": (0.12, -0.09), "RL": (-0.12, 0.09), "RR": (-0.12, -0.09)}


@dataclass(frozen=True)
class Variant:
    """One suspect changed from the default run."""

    xla_flags: str = ""  # appended to XLA_FLAGS before jax is imported
    env: tuple[tuple[str, str], ...] = ()  # other environment variables
    torch_first: bool = False  # import torch (its thread pools) before jax
    option: str = ""  # MJCF <option> attributes replacing the default ones
    chunk: int = 0  # > 0: lax.map over chunks of this many envs instead of one vmap over all


VARIANTS = {
    "default": Variant(),
    "torch_first": Variant(torch_first=True),
    "no_async_dispatch": Variant(env=(("JAX_CPU_ENABLE_ASYNC_DISPATCH", "false"),)),
    "eigen_single_thread": Variant(xla_flags="--xla_cpu_multi_thread_eigen=false"),
    "no_ynn": Variant(xla_flags="--xla_cpu_experimental_ynn_fusion_type="),
    "no_xnn": Variant(xla_flags="--xla_cpu_use_xnnpack=false"),
    # The stacks of a hung run point at jaxlib's batched LAPACK Cholesky; these test that.
    "euler": Variant(option='integrator="Euler"'),  # no Cholesky of the implicit integrator
    "cg_solver": Variant(option='integrator="implicitfast" solver="CG"'),  # none in the solver
    "chunk_128": Variant(chunk=128),  # no LAPACK call sees a batch above 128
    "chunk_64": Variant(chunk=64),
}
DEFAULT_OPTION = 'integrator="implicitfast"'
DEFAULT_NUM_ENVS = (64, 128, 256, 512, 1024)
SUBSTEPS = 4  # physics steps per call, in one lax.scan (what a control step does)
DEFAULT_CALLS = 50  # calls after the compile: the hang is intermittent, so give it chances


def model_xml(option: str = DEFAULT_OPTION) -> str:
    legs = "".join(LEG.format(name=n, x=x, y=y) for n, (x, y) in LEGS.items())
    actuators = "".join(f'<position joint="{n}_{j}"/>' for n in LEGS for j in ("hip", "knee"))
    return MJCF.replace("OPTION", option).replace("LEGS", legs).replace("ACTUATORS", actuators)


def in_chunks(fn, chunk: int, *args):
    """fn over the leading axis in sequential chunks of `chunk` rows (lax.map's own batching
    cannot reshape mjx.Data's zero-size fields)."""
    import jax

    def split(x):
        return x.reshape((x.shape[0] // chunk, chunk, *x.shape[1:]))

    def merge(x):
        return x.reshape((x.shape[0] * x.shape[1], *x.shape[2:]))

    out = jax.lax.map(lambda a: fn(*a), jax.tree_util.tree_map(split, args))
    return jax.tree_util.tree_map(merge, out)


def child(variant: str, num_envs: int, calls: int) -> dict:
    """One case in this process: compile, then `calls` calls; prints its progress as it goes."""
    suspect = VARIANTS[variant]
    if suspect.torch_first:
        import torch  # noqa: F401  (the suspect: torch's thread pools before XLA's)
    import jax
    import jax.numpy as jnp
    import mujoco
    from mujoco import mjx

    model = mujoco.MjModel.from_xml_string(model_xml(suspect.option or DEFAULT_OPTION))
    mx = mjx.put_model(model)
    data = jax.vmap(lambda _: mjx.make_data(mx))(jnp.arange(num_envs))
    ctrl = jnp.zeros((num_envs, model.nu))

    def substeps(d, u):
        d = d.replace(ctrl=u)
        return jax.lax.scan(lambda d, _: (mjx.step(mx, d), None), d, None, length=SUBSTEPS)[0]

    start = time.perf_counter()
    if suspect.chunk:
        step = jax.jit(partial(in_chunks, jax.vmap(substeps), suspect.chunk)).lower(data, ctrl).compile()
    else:
        step = jax.jit(jax.vmap(substeps)).lower(data, ctrl).compile()
    compile_s = time.perf_counter() - start
    print(f"compiled in {compile_s:.1f} s", file=sys.stderr, flush=True)
    start = time.perf_counter()
    for i in range(calls):
        data = step(data, ctrl)
        jax.block_until_ready(data)
        print(f"call {i} done at {time.perf_counter() - start:.2f} s", file=sys.stderr, flush=True)
    run_s = time.perf_counter() - start
    sps = calls * SUBSTEPS * num_envs / run_s
    return {"compile_s": round(compile_s, 1), "physics_steps_per_s": round(sps)}


def run_case(variant: str, num_envs: int, calls: int, timeout_s: float, idle_s: float) -> dict:
    """One case in a child. HANG: it used no CPU for `idle_s` (the symptom: every thread parked),
    which a slow compile or a loaded machine never does; `timeout_s` caps the whole case."""
    suspect = VARIANTS[variant]
    env = {**os.environ, **dict(suspect.env)}
    env["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {suspect.xla_flags}".strip()
    cmd = [sys.executable, __file__, "--child", variant, str(num_envs), str(calls)]
    start = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, text=True, env=env)
        verdict = watch(proc, timeout_s, idle_s)
        if verdict:
            stacks = native_stacks(proc.pid)  # before the kill: where every thread is parked
            proc.kill()
            proc.wait()
            elapsed = round(time.perf_counter() - start, 1)
            return {"result": verdict, "after_s": elapsed, "last": last_line(err), "stacks": stacks}
        wall_s = round(time.perf_counter() - start, 1)
        if proc.returncode != 0:
            return {"result": f"exit {proc.returncode}", "wall_s": wall_s, "last": last_line(err)}
        return {"result": "ok", "wall_s": wall_s, **json.loads(last_line(out))}


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def watch(proc: subprocess.Popen, timeout_s: float, idle_s: float) -> str | None:
    """None once the child exits; "HANG" if its CPU time stands still for idle_s; "TIMEOUT"."""
    start = last_busy = time.perf_counter()
    last_cpu = -1.0
    while proc.poll() is None:
        now = time.perf_counter()
        cpu = cpu_seconds(proc.pid)
        if cpu > last_cpu + 0.05:  # more than clock-tick noise
            last_cpu, last_busy = cpu, now
        if now - last_busy > idle_s:
            return "HANG"
        if now - start > timeout_s:
            return "TIMEOUT"
        time.sleep(0.5)
    return None


def last_line(file) -> str:
    file.seek(0)
    lines = [line for line in file.read().splitlines() if line.strip()]
    return lines[-1] if lines else ""


WAIT_FRAMES = ("__", "___", "syscall", "absl::", "std::", "AbslInternal", "pthread", "Eigen::EventCount")


def native_stacks(pid: int) -> dict[str, int]:
    """Threads per distinct stack, innermost wait primitives left out (gdb, if installed)."""
    if shutil.which("gdb") is None:
        return {}
    cmd = ["gdb", "-p", str(pid), "-batch", "-ex", "thread apply all bt 16"]
    text = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    counts: dict[str, int] = {}
    for thread in text.split("\nThread ")[1:]:
        frames = re.findall(r"#\d+ +(?:0x[0-9a-f]+ in )?([^ (]+)", thread)
        telling = [f for f in frames if not f.startswith(WAIT_FRAMES)]
        key = " <- ".join(f[:50] for f in telling[:3])
        counts[key] = counts.get(key, 0) + 1
    return counts


def versions() -> dict:
    from importlib.metadata import version

    packages = ("jax", "jaxlib", "mujoco", "mujoco-mjx")
    return {p: version(p) for p in packages} | {"cores": os.cpu_count()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--num-envs", nargs="+", type=int, default=list(DEFAULT_NUM_ENVS))
    parser.add_argument("--calls", type=int, default=DEFAULT_CALLS, help="calls per case after compile")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each case")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per case at most")
    parser.add_argument("--idle", type=float, default=20.0, help="seconds without CPU use that make a hang")
    parser.add_argument("--child", nargs=3, metavar=("VARIANT", "NUM_ENVS", "CALLS"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child[0], int(args.child[1]), int(args.child[2]))))
        return
    print(json.dumps(versions()), flush=True)
    for _ in range(args.repeats):
        for variant in args.variants:
            for num_envs in args.num_envs:
                result = run_case(variant, num_envs, args.calls, args.timeout, args.idle)
                print(json.dumps({"variant": variant, "num_envs": num_envs, **result}), flush=True)


if __name__ == "__main__":
    main()
