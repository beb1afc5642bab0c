"""Issue 20, the evaluator's side, written as the attacks: crafted contract values, hostile eval
settings and output folders. Each bad input is one line on stderr and exit 2, before anything is
written; reports are strict JSON; a failed rollout leaves no partial file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from legged_rl.cli import main
from legged_rl.config import REPO_ROOT
from legged_rl.contract.motion import validate_motion_params
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import KEY_PREFIX
from legged_rl.errors import UserError
from legged_rl.eval import sim2sim
from legged_rl.eval.policy import load_policy
from legged_rl.eval.scorers import EffortScorer, Scorer
from legged_rl.eval.sim2sim import EvalSettings, evaluate, write_report
from legged_rl.eval.track import TrackSettings

FB_POLICY = REPO_ROOT / "assets/policies/fb_quadruped"
TRACKER = REPO_ROOT / "assets/policies/tracking_g1_walk/policy.onnx"
QUICK = ("--episodes", "1", "--duration", "0.1", "--no-video")


def crafted(source: Path, out: Path, **raw: str) -> Path:
    """A copy of `source` with contract entries set to raw JSON text (NaN and 1e999 as written)."""
    model = onnx.load(str(source))
    props = {p.key: p for p in model.metadata_props}
    for name, text in raw.items():
        props[KEY_PREFIX + name].value = text
    onnx.save(model, str(out))
    return out


def meta(source: Path, name: str):
    model = onnx.load(str(source))
    return json.loads(next(p.value for p in model.metadata_props if p.key == KEY_PREFIX + name))


def per_joint(source: Path, name: str, value: str) -> str:
    """The policy's `name` list with its first entry replaced by `value` (raw JSON)."""
    rest = json.dumps(meta(source, name)[1:])[1:-1]
    return f"[{value}, {rest}]"


def run_eval(capsys: pytest.CaptureFixture, *args: str | Path) -> tuple[int, str]:
    """`legged-rl eval ARGS` in this process: (exit code, stderr)."""
    code = main(["eval", *map(str, args)])
    return code, capsys.readouterr().err


def assert_refused(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


# ----- contract values (item 5) -----

ATTACKS = {
    # name: (edit of the tiny policy's metadata as {field: raw JSON}, the field the error names)
    "NaN kp": (lambda p: {"kp": per_joint(p, "kp", "NaN")}, "kp"),
    "Infinity kd literal": (lambda p: {"kd": per_joint(p, "kd", "Infinity")}, "kd"),
    "inf default pose": (
        lambda p: {"default_joint_pos": per_joint(p, "default_joint_pos", "1e999")},
        "default_joint_pos",
    ),
    "negative kp": (lambda p: {"kp": per_joint(p, "kp", "-1e9")}, "kp"),
    "torque limit -1": (lambda p: {"torque_limit": per_joint(p, "torque_limit", "-1")}, "torque_limit"),
    "torque limit 0": (lambda p: {"torque_limit": per_joint(p, "torque_limit", "0")}, "torque_limit"),
    "string gain": (lambda p: {"kd": per_joint(p, "kd", '"0.5"')}, "kd"),
    "sim dt 0": (lambda p: {"sim_dt_s": "0"}, "sim_dt_s"),
    "negative sim dt": (lambda p: {"sim_dt_s": "-0.005"}, "sim_dt_s"),
    "both dts negative": (lambda p: {"control_dt_s": "-0.02", "sim_dt_s": "-0.005"}, "control_dt_s"),
    "control dt 1e-300": (lambda p: {"control_dt_s": "1e-300", "sim_dt_s": "1e-300"}, "control_dt_s"),
    "sim dt 5e-324": (lambda p: {"sim_dt_s": "5e-324"}, "sim_dt_s"),
    "dt not dividing the control step": (lambda p: {"sim_dt_s": "0.003"}, "sim_dt_s"),
    "history 1e6": (lambda p: {"history_length": "1e6"}, "history_length"),
    "history 1000000": (lambda p: {"history_length": "1000000"}, "history_length"),
    "infinite observation scale": (
        lambda p: {
            "observation": json.dumps(
                [{**meta(p, "observation")[0], "scale": 1e999}, *meta(p, "observation")[1:]]
            )
        },
        "observation",
    ),
    "observation clip 0": (
        lambda p: {
            "observation": json.dumps([{**meta(p, "observation")[0], "clip": 0}, *meta(p, "observation")[1:]])
        },
        "observation",
    ),
    "NaN base height": (lambda p: {"min_base_height_m": "NaN"}, "min_base_height_m"),
    "gait period 0": (lambda p: {"gait_period_s": "0"}, "gait_period_s"),
    "success episodes 1e9": (
        lambda p: {"success": json.dumps({**meta(p, "success"), "episodes": 10**9})},
        "success.episodes",
    ),
    "success duration 1e9": (
        lambda p: {"success": json.dumps({**meta(p, "success"), "duration_s": 1e9})},
        "success.duration_s",
    ),
    "success threshold 1e999": (
        lambda p: {"success": json.dumps({**meta(p, "success")})[:-1] + ', "max_lin_vel_rmse_mps": 1e999}'},
        "success.max_lin_vel_rmse_mps",
    ),
}


@pytest.mark.parametrize("attack", ATTACKS.values(), ids=ATTACKS.keys())
def test_a_bad_contract_value_is_one_line_naming_its_field(
    attack, tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    edit, field = attack
    source = tiny_run / "policy.onnx"
    policy = crafted(source, tmp_path / "policy.onnx", **edit(source))
    with pytest.raises(ContractError, match=field.replace(".", r"\.")) as err:
        load_policy(policy)
    assert "\n" not in str(err.value)
    out = tmp_path / "eval"
    assert_refused(*run_eval(capsys, policy, "--out", out, *QUICK), field)
    assert not out.exists(), "refused before any file is written"


def test_the_untouched_tiny_policy_passes(tiny_run: Path, tmp_path: Path) -> None:
    """The attacks above edit one value each of a contract that is itself accepted."""
    load_policy(crafted(tiny_run / "policy.onnx", tmp_path / "policy.onnx"))


def test_a_motion_reference_must_be_finite_and_consistent() -> None:
    params = load_policy(TRACKER)[1].command_params
    validate_motion_params(params)
    ref = params["reference"]
    bad = {
        "NaN joint": {**ref, "joint_pos": [[float("nan"), *ref["joint_pos"][0][1:]], *ref["joint_pos"][1:]]},
        "string root": {**ref, "root_pos": [["0", "0", "1"]] * len(ref["root_pos"])},
        "ragged bodies": {**ref, "body_pos": [ref["body_pos"][0][:1], *ref["body_pos"][1:]]},
        "one joint short": {**ref, "joint_vel": [row[1:] for row in ref["joint_vel"]]},
    }
    for reference in bad.values():
        with pytest.raises(ContractError, match="reference"):
            validate_motion_params({**params, "reference": reference})
    for key, value in (
        ("fps", 0.0),
        ("anchor_height_limit_m", float("inf")),
        ("end_effector_bodies", ["nose"]),
    ):
        with pytest.raises(ContractError, match=key):
            validate_motion_params({**params, key: value})


# ----- backward.file (item 9) -----


@pytest.mark.parametrize(
    "name", ["../policy_backward.onnx", "/tmp/x.onnx", "sub/x.onnx", "..", "", "a\\b.onnx"]
)
def test_backward_file_must_be_a_bare_name(name: str, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    folder = tmp_path / "fb"
    folder.mkdir()
    shutil.copy(FB_POLICY / "policy_backward.onnx", tmp_path / "policy_backward.onnx")  # what ../ reaches
    shutil.copy(FB_POLICY / "policy_backward.onnx", folder / "policy_backward.onnx")
    backward = {**meta(FB_POLICY / "policy.onnx", "backward"), "file": name}
    policy = crafted(FB_POLICY / "policy.onnx", folder / "policy.onnx", backward=json.dumps(backward))
    with pytest.raises(ContractError, match="backward.file"):
        load_policy(policy)
    out = tmp_path / "eval"
    assert_refused(*run_eval(capsys, policy, "--prompt", "crouch", "--out", out, *QUICK), "backward.file")
    assert not out.exists()


def test_the_shipped_fb_policy_names_its_backward_file_bare() -> None:
    assert load_policy(FB_POLICY / "policy.onnx")[1].backward["file"] == "policy_backward.onnx"


# ----- eval settings and output folders (items 7 and 8) -----

BAD_SETTINGS = {
    "seed -1": ("--seed", "-1", "seed"),
    "episodes 0": ("--episodes", "0", "episodes"),
    "episodes 1e5": ("--episodes", "100000", "episodes"),
    "duration 0": ("--duration", "0", "duration"),
    "duration -5": ("--duration", "-5", "duration"),
    "duration nan": ("--duration", "nan", "duration"),
    "duration inf": ("--duration", "inf", "duration"),
    "duration 1e9": ("--duration", "1e9", "duration"),
    "duration under one step": ("--duration", "0.001", "control step"),
    "friction inf": ("--friction-scale", "inf", "friction_scale"),
}


@pytest.mark.parametrize("bad", BAD_SETTINGS.values(), ids=BAD_SETTINGS.keys())
def test_bad_eval_settings_are_refused_before_anything_is_written(
    bad, tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    flag, value, needle = bad
    out = tmp_path / "eval"
    out.mkdir()
    options = {"--episodes": "1", "--duration": "0.1", flag: value}
    args = [x for pair in options.items() for x in pair]
    assert_refused(*run_eval(capsys, tiny_run / "policy.onnx", "--out", out, "--no-video", *args), needle)
    assert list(out.iterdir()) == [], "no report, no .rollout.mcap.tmp"


@pytest.mark.parametrize("protocol", ["--success", "--robustness", "--track"])
def test_the_protocols_refuse_a_negative_seed(
    protocol: str, tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "eval"
    assert_refused(
        *run_eval(capsys, tiny_run / "policy.onnx", protocol, "--seed", "-1", "--out", out), "seed"
    )
    assert not out.exists()


@pytest.mark.parametrize("speed", ["0", "-1", "nan", "inf", "1e-6"])
def test_the_track_refuses_a_speed_it_could_not_walk(
    speed: str, tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "eval"
    code, err = run_eval(capsys, tiny_run / "policy.onnx", "--track", "--speed", speed, "--out", out)
    assert_refused(code, err)
    assert not out.exists()


def test_settings_refuse_in_code_too() -> None:
    for bad in (
        {"seed": -1},
        {"seed": 1.5},
        {"episodes": 0},
        {"episodes": True},
        {"duration_s": float("nan")},
    ):
        with pytest.raises(UserError):
            EvalSettings(**bad)
    for bad in ({"seed": -1}, {"num_tiles": 0}, {"tile_size_m": 1e6}, {"push_interval_s": float("nan")}):
        with pytest.raises(UserError):
            TrackSettings(**bad)


@pytest.mark.parametrize("protocol", [[], ["--success"], ["--robustness"], ["--track"]], ids=str)
def test_an_out_that_is_a_file_is_refused(
    protocol: list[str], tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    existing = tmp_path / "notes.txt"
    existing.write_text("mine\n")
    for out in (existing, existing / "eval"):
        code, err = run_eval(capsys, tiny_run / "policy.onnx", *protocol, "--out", out, *QUICK)
        assert_refused(code, err, f"{existing} exists and is not a folder")
    assert existing.read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_run_without_video_removes_the_old_one_and_nothing_else(
    tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "eval"
    out.mkdir()
    for name in ("video.mp4", "report.json", ".video.tmp.mp4", "notes.txt", "other.mp4"):
        (out / name).write_text("old\n")
    assert main(["eval", str(tiny_run / "policy.onnx"), "--out", str(out), *QUICK]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "other.mp4", "report.json", "rollout.mcap"]
    report = json.loads((out / "report.json").read_text())
    assert report["video"] is None and report["video_note"] == "disabled"


# ----- no partial file, no NaN in a report -----


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_a_failing_rollout_leaves_no_partial_file(
    error: type[BaseException], tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = sim2sim.rollout

    def broken(*args, **kwargs):
        kwargs["log"].record("/x", {"a": 1}, log_time_ns=0)
        real(*args, **{**kwargs, "episodes": 1, "max_steps": 3})  # the video films some frames
        raise error("disk full")

    monkeypatch.setattr(sim2sim, "rollout", broken)
    out = tmp_path / "eval"
    with pytest.raises(error):
        evaluate(tiny_run / "policy.onnx", out, settings=EvalSettings(episodes=1, duration_s=0.1, video=True))
    assert list(out.iterdir()) == []


def _nan_policy(source: Path, out: Path) -> Path:
    """The source's contract on a graph whose every action is NaN (obs @ W, W all NaN)."""
    contract = load_policy(source)[1]
    weights = numpy_helper.from_array(
        np.full((contract.obs_dim, contract.num_actions), np.nan, np.float32), "W"
    )
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "W"], ["actions"])],
        "nan",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, contract.obs_dim])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, [1, contract.num_actions])],
        [weights],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = onnx.load(str(source)).ir_version
    helper.set_model_props(model, contract.to_metadata())
    onnx.save(model, str(out))
    return out


def test_a_policy_that_outputs_nan_is_refused_without_a_report(
    tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    policy = _nan_policy(tiny_run / "policy.onnx", tmp_path / "nan.onnx")
    out = tmp_path / "eval"
    assert_refused(*run_eval(capsys, policy, "--out", out, *QUICK), "non-finite")
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_a_report_with_a_non_finite_number_is_not_written(value: float, tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        write_report({"survival_time_s": value}, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_a_metric_over_no_samples_is_null_not_nan() -> None:
    effort = EffortScorer()
    effort.torque_abs, effort.power = [np.zeros(0)], [np.zeros(0)]  # the first substep exploded
    score = effort.score(None)
    assert score == {"mean_abs_torque_nm": None, "mean_mech_power_w": None}
    assert Scorer().summarise([score, {"mean_abs_torque_nm": 2.0, "mean_mech_power_w": 4.0}]) == {
        "mean_abs_torque_nm": 2.0,
        "mean_mech_power_w": 4.0,
    }
    assert Scorer().summarise([score]) == score
