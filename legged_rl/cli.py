"""`legged-rl` command line: train, export, eval, prompt, list, plot, bench.

Bad input (unknown task, malformed override, missing checkpoint, a policy that does not fit a
model, an MJCF that does not load) prints one line and exits 2; no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_USAGE = 2

# OpenMP's (torch's) idle threads spin after each parallel region by default; on a few cores they
# take them from mujoco.batch's physics threads and from each other (tiny-quad PPO measured at 0.17 of
# native env throughput spinning, 0.51 passive: docs/benchmarks.md). Read when torch loads.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def _cmd_train(args: argparse.Namespace) -> None:
    from legged_rl.compose import check_override_syntax, compose_config, override_flag
    from legged_rl.errors import UserError
    from legged_rl.train import load_run_config, train

    overrides = list(args.overrides)
    check_override_syntax(overrides)
    if override_flag(overrides, "resume"):
        run_dir = next((o.split("=", 1)[1] for o in overrides if o.startswith("run_dir=")), "")
        if not run_dir:
            raise UserError("resume=true needs run_dir=<the run to continue>")
        # A resumed run keeps its own config; command-line overrides apply on top of it.
        cfg = load_run_config(Path(run_dir), overrides)
    else:
        cfg = compose_config(overrides)
    run_dir = train(cfg)
    from legged_rl import distributed

    if distributed.from_env().is_main:  # under torchrun, one line for the whole job
        print(f"run: {run_dir}")


def _cmd_export(args: argparse.Namespace) -> None:
    from legged_rl.export.onnx_export import export_run

    checkpoint = None
    if args.checkpoint:  # a path, or a file name inside the run folder (model_1250.pt)
        checkpoint = Path(args.checkpoint)
        if not checkpoint.is_file() and (Path(args.run) / checkpoint).is_file():
            checkpoint = Path(args.run) / checkpoint
    out = export_run(Path(args.run), Path(args.out) if args.out else None, checkpoint)
    print(f"onnx: {out}")


def _cmd_eval(args: argparse.Namespace) -> None:
    from legged_rl.errors import UserError
    from legged_rl.eval.perturbation import PerturbationError

    try:
        _run_eval(args)
    except PerturbationError as err:  # e.g. a --physics-dt that does not divide the control step
        raise UserError(str(err)) from None


def _run_eval(args: argparse.Namespace) -> None:
    from legged_rl.eval.sim2sim import EvalSettings, evaluate

    policy = Path(args.policy)
    out = Path(args.out) if args.out else policy.parent / "eval"
    perturbation = _perturbation(args)
    if args.robustness:
        _eval_robustness(policy, out, args)
        return
    if args.success:
        _eval_success(policy, out, args, perturbation)
        return
    if args.track is not None:
        _eval_track(policy, out, args)
        return
    motions = args.motion or []
    settings = EvalSettings(
        seed=args.seed,
        episodes=args.episodes,
        duration_s=args.duration,
        video=not args.no_video,
        motion=motions[0] if len(motions) == 1 and not _is_folder(motions[0]) else None,
        prompt=args.prompt,
        perturbation=perturbation,
    )
    if motions and settings.motion is None:  # several clips, or a folder of them
        _eval_clips(policy, out, motions, settings, args)
        return
    report = evaluate(policy, out, _model_arg(args.model), settings)
    line = f"survival {report['survival_time_s']:.2f} s, falls {report['falls']}/{report['episodes']}, "
    if "prompt" in report:  # an FB policy
        line += _prompt_line(report)
    elif "mpjpe_anchor_mm" in report:  # a tracker
        line += (
            f"success {report['successes']}/{report['episodes']}, "
            f"MPJPE {report['mpjpe_anchor_mm']:.1f} mm (anchor frame), "
            f"{report['mpjpe_global_mm']:.1f} mm (global), joint error {report['joint_error_rad']:.3f} rad, "
            f"root drift {report['root_drift_m']:.3f} m"
        )
    else:
        line += (
            f"lin vel RMSE {report['lin_vel_rmse_mps']:.3f} m/s, "
            f"yaw rate RMSE {report['yaw_rate_rmse_radps']:.3f} rad/s"
        )
    print(line)
    print(f"report: {out / 'report.json'}")
    print(f"rollout: {report['rollout_mcap']}")
    print(f"video: {report['video'] or report['video_note']}")


def _is_folder(motion: str) -> bool:
    from legged_rl.errors import UserError
    from legged_rl.motion.data import resolve_motion_path

    try:
        return resolve_motion_path(motion).is_dir()
    except UserError:  # a missing clip: the evaluation refuses it in one line
        return False


def _eval_clips(policy: Path, out: Path, motions: list[str], settings, args: argparse.Namespace) -> None:
    from legged_rl.eval.motion_clips import clip_files, evaluate_clips, format_rows

    summary = evaluate_clips(policy, clip_files(motions), out, _model_arg(args.model), settings)
    print(format_rows(summary))
    print(f"report: {out / 'report.json'}")


def _prompt_line(report: dict) -> str:
    name = report["prompt"]
    if report["prompt_kind"] == "reward":
        return (
            f"prompt {name}: reward {report['prompt_reward_mean']:.3f} per step,"
            f" return {report['prompt_return']:.2f}"
        )
    if report["prompt_kind"] == "motion":
        return (
            f"motion {name}: joint RMSE {report['joint_pos_rmse_rad']:.3f} rad, root height error"
            f" {report['root_height_error_m']:.3f} m, root drift {report['root_drift_m']:.3f} m"
        )
    reached = report["time_to_goal_s"]
    when = f"reached in {reached:.2f} s on average" if reached is not None else "never reached"
    episodes = f"{report['goal_reached']}/{report['episodes']} episodes"
    return (
        f"goal {name}: z-space distance {report['goal_z_distance_final']:.3f} at the end, min"
        f" {report['goal_z_distance_min']:.3f}; {when} ({episodes})"
    )


PERTURBATION_OPTIONS = {
    "physics_dt": "physics_dt_s",
    "friction_scale": "friction_scale",
    "payload_kg": "payload_kg",
    "kp_scale": "kp_scale",
    "latency_steps": "latency_steps",
    "map_noise": "map_noise_m",
    "map_dropout": "map_dropout",
    "map_drift": "map_drift_m",
}
"""The eval options that change the robot, and the `Perturbation` field each sets."""
MAP_OPTIONS = ("map_noise", "map_dropout", "map_drift")
"""Of those, the elevation map's errors: a track walk takes these too."""


def _perturbation(args: argparse.Namespace):
    from legged_rl.errors import UserError
    from legged_rl.eval.perturbation import Perturbation

    given = {k: getattr(args, k) for k in PERTURBATION_OPTIONS if getattr(args, k) is not None}
    flags = ", ".join("--" + k.replace("_", "-") for k in given)
    physics = ", ".join("--" + k.replace("_", "-") for k in given if k not in MAP_OPTIONS)
    if physics and args.track is not None:
        raise UserError(f"--track walks the nominal robot (its map's errors aside); drop {physics}")
    if given and args.robustness:
        raise UserError(f"--robustness runs its own standard settings; drop {flags}")
    return Perturbation(**{PERTURBATION_OPTIONS[k]: v for k, v in given.items()})


def _model_arg(model: str | None):
    """--model as a path, or a `pkg://` model resolved in its installed package; None if not given."""
    from legged_rl.eval.robot import contract_model

    if not model:
        return None
    return contract_model(model) if model.startswith("pkg://") else Path(model)


def _target_model(args: argparse.Namespace):
    """--model as given, else the contract's target (or training) model."""
    from legged_rl.eval.robot import contract_model
    from legged_rl.eval.sim2sim import load_policy

    if args.model:
        return _model_arg(args.model)
    contract = load_policy(Path(args.policy))[1]
    return contract_model(contract.target_model or contract.default_model)


def _eval_success(policy: Path, out: Path, args: argparse.Namespace, perturbation) -> None:
    from legged_rl.eval.sim2sim import report_name
    from legged_rl.eval.success import sim2sim_success

    target = _target_model(args)
    report = sim2sim_success(
        policy, out, target, seed=args.seed, video=not args.no_video, perturbation=perturbation
    )
    v = report["verdict"]
    verdict = "PASS" if v["success"] else "FAIL"
    changed = perturbation.changes()
    on = report_name(target, out) + (f" with {changed}" if changed else "")
    print(
        f"sim2sim success: {verdict} on {on}: falls {v['falls']}/{v['episodes']}, "
        f"lin vel RMSE {v['lin_vel_rmse_mps']:.3f} m/s (< {v['criteria']['max_lin_vel_rmse_mps']}), "
        f"yaw rate RMSE {v['yaw_rate_rmse_radps']:.3f} rad/s (< {v['criteria']['max_yaw_rate_rmse_radps']}); "
        f"criteria from {v['criteria']['source']}"
    )
    print(f"report: {out / 'report.json'}")


def _eval_robustness(policy: Path, out: Path, args: argparse.Namespace) -> None:
    from legged_rl.eval.robustness import format_table, robustness

    summary = robustness(policy, out, _target_model(args), seed=args.seed)
    print(f"sim2sim robustness of {summary['policy']} on {summary['model']}:")
    print(format_table(summary))
    print(f"report: {out / 'robustness_report.json'}")


def _eval_track(policy: Path, out: Path, args: argparse.Namespace) -> None:
    from legged_rl.eval.track import TrackSettings, evaluate_track

    kinds = {"types": list(args.track)} if args.track else {}
    errors = {PERTURBATION_OPTIONS[k]: getattr(args, k) for k in MAP_OPTIONS if getattr(args, k) is not None}
    settings = TrackSettings(seed=args.seed, speed_mps=args.speed, video=not args.no_video, **kinds, **errors)
    report = evaluate_track(policy, out, _target_model(args), settings)
    for walk in report["tracks"]:
        passed = walk["difficulty_passed"]
        means = ", ".join(f"{k} {v:.3g}" for k, v in walk["passed_means"].items())
        shown = "none" if passed is None else f"{passed:.2f} ({means})"
        why = " (stepped off into a gap)" if walk.get("stepped_off") else ""
        where = f"{walk['outcome']}{why} at x = {walk['distance_m']:.1f} m"
        print(f"{walk['terrain']:12s} passed difficulty {shown}; {where}")
        if "video" in walk:
            print(f"  video: {walk['video'] or walk['video_note']}")
    print(f"report: {out / 'track_report.json'}")


def _cmd_prompt(args: argparse.Namespace) -> None:
    from legged_rl.algos.fb.prompting import make_prompt

    make_prompt(
        Path(args.run),
        args.prompt,
        samples=args.samples,
        episodes=args.episodes,
        seed=args.seed,
        evaluate=not args.no_eval,
    )


def _cmd_list(args: argparse.Namespace) -> None:
    from legged_rl.registry import list_tasks

    for task in list_tasks():
        print(f"{task.name}  {task.description}")


def _cmd_plot(args: argparse.Namespace) -> None:
    from legged_rl.errors import UserError
    from legged_rl.logging.plot import find_run_mcap, plot_runs

    runs = dict(_labelled_run(arg) for arg in args.run)
    if len(runs) < len(args.run):
        raise UserError(f"two runs share a label: {args.run}; name them LABEL=PATH")
    if len(runs) > 1 and not args.out:
        raise UserError("several runs need --out (where the comparison plots go)")
    first = next(iter(runs.values()))
    out = Path(args.out) if args.out else find_run_mcap(first).parent / "plots"
    try:
        paths = plot_runs(runs if len(runs) > 1 else {"": first}, out, args.tags)
    except ValueError as err:  # an unknown --tags name, a log without curves or not a log, --out a file
        raise UserError(str(err)) from None
    for path in paths:
        print(path)


def _labelled_run(arg: str) -> tuple[str, Path]:
    """``LABEL=PATH`` or a bare path, labelled by its folder name (a run file by its parent's)."""
    label, sep, path = arg.partition("=")
    if sep:
        return label, Path(path)
    run = Path(arg)
    return (run.name if run.is_dir() else run.parent.name), run


def _cmd_bench(args: argparse.Namespace) -> None:
    from legged_rl.bench.throughput import format_table, run_benchmark, write_json

    report = run_benchmark(
        args.robot,
        args.num_envs,
        args.seconds,
        args.skip_mjx,
        args.skip_ppo,
        mjx_env_counts=args.mjx_env_counts,
        **({"row_timeout_s": args.row_timeout} if args.row_timeout is not None else {}),
        verbose=True,
    )
    print(format_table(report))  # a part that timed out is a cell and a note; the exit code stays 0
    if args.json:
        write_json(report, Path(args.json))
        print(f"json: {args.json}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="legged-rl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train a task: legged-rl train task=<name> [key=value ...]")
    p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. num_envs=256 max_iterations=100")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("export", help="export a run's policy to ONNX with its metadata contract")
    p.add_argument("run", help="run folder")
    p.add_argument("--out", help="output .onnx path (default RUN/policy.onnx)")
    p.add_argument("--checkpoint", help="the checkpoint to export, e.g. model_1250.pt (default: the newest)")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("eval", help="sim2sim: run an exported policy in plain MuJoCo and report")
    p.add_argument("policy", help="exported .onnx policy")
    p.add_argument("--model", help="MJCF to evaluate on (default: the training model)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--duration", type=float, default=20.0, help="seconds per episode")
    p.add_argument("--out", help="output folder (default: next to the policy, eval/)")
    p.add_argument("--no-video", action="store_true", help="skip the MP4")
    p.add_argument(
        "--success",
        action="store_true",
        help="the sim2sim success protocol (the contract's, else 10 x 20 s over the training command "
        "ranges) on the robot's target model; it sets its own episodes, so --episodes/--duration are ignored",
    )
    p.add_argument(
        "--track",
        nargs="*",
        metavar="KIND",
        default=None,
        help="walk seeded tracks of rising difficulty on the target model: the given terrain types"
        " (e.g. stepping_stones balance_beams gaps hurdles high_steps), or without any, rough, slopes,"
        " stairs and blocks",
    )
    p.add_argument(
        "--robustness",
        action="store_true",
        help="the success protocol nominally and under a standard set of changes (physics dt 0.001, "
        "friction 0.5x/1.5x, 10%% payload, kp/kd 0.8x, 1 step latency); writes robustness_report.json",
    )
    p.add_argument("--physics-dt", type=float, help="physics step, s (must divide the control step)")
    p.add_argument("--friction-scale", type=float, help="factor on every geom's sliding friction")
    p.add_argument("--payload-kg", type=float, help="mass added to the floating base, kg")
    p.add_argument("--kp-scale", type=float, help="factor on the contract's PD gains kp and kd")
    p.add_argument("--latency-steps", type=int, help="control steps the action reaches the actuators late")
    p.add_argument("--map-noise", type=float, help="an elevation-map policy: noise on each map height, m")
    p.add_argument("--map-dropout", type=float, help="an elevation-map policy: share of map points unknown")
    p.add_argument("--map-drift", type=float, help="an elevation-map policy: per-episode map offset, m")
    p.add_argument("--speed", type=float, default=0.5, help="--track: forward speed command, m/s")
    p.add_argument(
        "--motion",
        action="append",
        help="a tracker: track this clip instead of the one in the policy; repeat it, or give a folder,"
        " for one report row per clip and a summary",
    )
    p.add_argument("--prompt", help="an FB policy: run it with this prompt of its contract (z fixed)")
    p.set_defaults(func=_cmd_eval)

    p = sub.add_parser(
        "prompt", help="prompt a trained FB run zero-shot; writes RUN/prompts/<name>.json and scores it"
    )
    p.add_argument("run", help="FB run folder (algo=fb)")
    p.add_argument(
        "prompt",
        help="reward=NAME (one of the task's prompts), goal=INDEX (a buffer state), goal=CLIP@SECONDS"
        " (a clip's pose) or motion=CLIP (track a clip)",
    )
    p.add_argument(
        "--samples",
        type=int,
        help="buffer states a reward prompt is computed over (default 100000, or the whole saved buffer)",
    )
    p.add_argument("--episodes", type=int, default=16, help="parallel evaluation episodes (full length)")
    p.add_argument("--seed", type=int, default=0, help="seed of the evaluation env and the random z's")
    p.add_argument("--no-eval", action="store_true", help="only write the prompt's z")
    p.set_defaults(func=_cmd_prompt)

    p = sub.add_parser("list", help="list every task")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("plot", help="write PNG learning curves of a run, or of several runs overlaid")
    p.add_argument(
        "run", nargs="+", help="run folder or .mcap file; several overlay, LABEL=PATH names a line"
    )
    p.add_argument("--tags", nargs="+", help="only these tags (e.g. Train/mean_reward)")
    p.add_argument("--out", help="output folder (default RUN/plots; required for several runs)")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("bench", help="throughput table: raw physics, native env, MJX env, PPO")
    p.add_argument("--robot", nargs="+", help="tiny_quad, g1_feet (default: both)")
    p.add_argument("--num-envs", nargs="+", type=int, help="batch sizes (default: 256 1024 4096)")
    p.add_argument("--seconds", type=float, default=5.0, help="measurement time of each part")
    p.add_argument("--json", help="also write the results and the machine description here")
    p.add_argument("--skip-mjx", action="store_true", help="leave out the MJX env (slow to compile)")
    p.add_argument("--skip-ppo", action="store_true", help="leave out end-to-end PPO")
    p.add_argument(
        "--mjx-env-counts", nargs="+", type=int, help="measure MJX only at these env counts (default: all)"
    )
    p.add_argument(
        "--row-timeout",
        type=float,
        help="seconds each part of a row (native, ppo, mjx) may take before it is reported as a timeout"
        " (default: 300)",
    )
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser(
        "retarget", help="retarget human mocap (DeepMimic .txt, BVH) to a robot clip (mink IK)"
    )
    from legged_rl.motion import retarget_cli

    retarget_cli.configure(p)

    from legged_rl.motion import cli as motion_cli  # sub.add_parser("motion", ...): info, validate, render

    motion_cli.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from legged_rl.contract.rules import ContractError
    from legged_rl.errors import UserError
    from legged_rl.sim.model import ModelError

    try:
        code = args.func(args)
    except (UserError, ContractError, ModelError) as err:
        print(f"legged-rl {args.command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as err:  # a missing file, a full disk, a folder that takes no writes
        where = f": {err.filename}" if err.filename else ""
        print(f"legged-rl {args.command}: error: {err.strerror or err}{where}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"legged-rl {args.command}: interrupted", file=sys.stderr)
        return 130
    return code or 0  # a command may return its own exit code (`motion validate`: 1 on a failed check)


if __name__ == "__main__":
    sys.exit(main())
