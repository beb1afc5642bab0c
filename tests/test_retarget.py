"""Retargeting human motion to the G1 with mink: a synthetic CMU-named skeleton (runs everywhere),
real DeepMimic clips (skipped without the motion data folder), and the `legged-rl retarget` command.

Bounds measured on the real clips (2026 defaults): mean key-point error 2.6 cm (walk), 2.9 cm (run),
4.1 cm (spinkick); max 5.9, 9.0, 16.6 cm (a hip 5 cm off where the G1's hips are wider than the
scaled human's; the spinkick's elbows). The tests allow mean < 6 cm, max < 25 cm."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from legged_rl.cli import main
from legged_rl.motion.clip import MotionError, load_clip
from legged_rl.motion.data import G1, load_model, motion_data_dir
from legged_rl.motion.human import load_human, parse_bvh
from legged_rl.motion.retarget import RetargetConfig, retarget, source_contacts, standing_height

DATA = motion_data_dir()
DEEPMIMIC = DATA / "human" / "deepmimic" if DATA is not None else None
needs_data = pytest.mark.skipif(
    DEEPMIMIC is None or not DEEPMIMIC.is_dir(),
    reason="no motion data folder (set LEGGED_RL_MOTION_DIR or put shared/data/motions beside the repo)",
)
LIMIT_TOL_RAD = 1e-3
KNEE_LO = -0.087267  # the G1's knee range starts here (g1.xml)

# --- a synthetic human with CMU's joint names (lengths in CMU units, x left, y up, z forward) -------

_LEG = "{side}Hip {hx} -1.6 0 | {side}Knee 0 -7.4 0 | {side}Ankle 0 -7.2 0 | {side}Toe 0 -0.6 2.2 | end 0 0 1"
_ARM = "{side}Shoulder {sx} 1.5 0 | {side}Elbow 0 -4.5 0 | {side}Wrist 0 -4.0 0 | end 0 -1 0"


def _chain(spec: str, depth: int) -> tuple[str, list[str]]:
    """BVH text of a joint chain "Name x y z | ... | end x y z", and its joint names."""
    parts = [p.split() for p in spec.split("|")]
    text, names, pad = "", [], "  " * depth
    for i, (name, *off) in enumerate(parts):
        ind = pad + "  " * i
        if name == "end":
            text += f"{ind}End Site\n{ind}{{\n{ind}  OFFSET {' '.join(off)}\n{ind}}}\n"
        else:
            text += f"{ind}JOINT {name}\n{ind}{{\n{ind}  OFFSET {' '.join(off)}\n"
            text += f"{ind}  CHANNELS 3 Zrotation Yrotation Xrotation\n"
            names.append(name)
    for i in reversed(range(len(parts) - 1)):
        text += pad + "  " * i + "}\n"
    return text, names


def synthetic_cmu_bvh(frames: int = 12, knee_deg: float = 0.0, step: float = 0.1) -> str:
    """A person standing (arms down), the root gliding `step` units forward per frame; both knees
    bent by `knee_deg` about their x axis (negative: hyperextended, a pose no knee can take)."""
    left, lnames = _chain(_LEG.format(side="Left", hx=1.7), 1)
    right, rnames = _chain(_LEG.format(side="Right", hx=-1.7), 1)
    head, hnames = _chain("Head 0 3.4 0 | end 0 1.8 0", 3)
    larm, lanames = _chain(_ARM.format(side="Left", sx=3.0), 3)
    rarm, ranames = _chain(_ARM.format(side="Right", sx=-3.0), 3)
    spine_text = (
        "  JOINT Chest\n  {\n    OFFSET 0 2 0\n    CHANNELS 3 Zrotation Yrotation Xrotation\n"
        "    JOINT Chest2\n    {\n      OFFSET 0 2 0\n      CHANNELS 3 Zrotation Yrotation Xrotation\n"
        f"{head}{larm}{rarm}    }}\n  }}\n"
    )
    names = [*lnames, *rnames, "Chest", "Chest2", *hnames, *lanames, *ranames]
    hier = (
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n"
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
        f"{left}{right}{spine_text}}}\n"
    )
    rows = []
    for t in range(frames):
        values = {n: [0.0, 0.0, 0.0] for n in names}
        values["LeftKnee"] = values["RightKnee"] = [0.0, 0.0, knee_deg]  # Z Y X: x last
        root = [0.0, 1.6 + 7.4 + 7.2 + 0.6, step * t, 0.0, 0.0, 0.0]
        rows.append(" ".join(f"{v:g}" for v in root + [x for n in names for x in values[n]]))
    return f"{hier}MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n" + "\n".join(rows) + "\n"


def _synthetic(tmp_path, name="stand.bvh", **kw):
    path = tmp_path / name
    path.write_text(synthetic_cmu_bvh(**kw))
    return load_human(path)


def _check_valid(clip, report_bounds=(0.06, 0.25)):
    report = clip.header["retarget_report"]
    assert clip.joint_names == list(G1.joint_names)
    model = load_model(G1.model)
    ids = [model.joint(n).id for n in clip.joint_names]
    lo, hi = model.jnt_range[ids, 0], model.jnt_range[ids, 1]
    q = np.asarray(clip.joint_pos)
    assert (lo - q).max() <= LIMIT_TOL_RAD and (q - hi).max() <= LIMIT_TOL_RAD
    assert report["max_joint_limit_violation_rad"] <= LIMIT_TOL_RAD
    assert report["foot_floor_penetration_m"] <= 0.01
    assert report["checks"]["floor"]["max_penetration_m"] <= 0.02  # every collision geom
    assert report["checks"]["joint_limits"]["max_violation_rad"] <= LIMIT_TOL_RAD
    assert report["key_body_error_mean_m"] < report_bounds[0]
    assert report["key_body_error_max_m"] < report_bounds[1]
    assert report["ik_frames_per_s"] > 0
    for key in ("source", "licence", "attribution", "made_by", "robot_model", "retarget_config"):
        assert key in clip.header
    assert clip.header["made_by"].startswith("legged-rl retarget (mink ")
    return report


# --- everywhere ------------------------------------------------------------------------------------


def test_g1_standing_height():
    assert standing_height(load_model(G1.model)) == pytest.approx(1.32, abs=0.02)


def test_synthetic_standing_human(tmp_path):
    human = _synthetic(tmp_path)
    assert human.skeleton == "cmu" and 1.4 < human.height_m < 1.55
    clip = retarget(human, "g1", RetargetConfig(pin_feet=False))  # the feet follow the glide
    report = _check_valid(clip)
    # standing, gliding forward: feet on the floor, sliding at the glide speed, legs nearly straight
    glide_m_per_s = 0.1 * 0.0254 / 0.45 * report["scales"]["legs"] * human.fps
    assert report["foot_skating_m_per_s"] == pytest.approx(glide_m_per_s, rel=0.1)
    assert report["foot_contact_share"] == 1.0
    knees = np.asarray(clip.joint_pos)[:, [G1.joint_names.index("left_knee_joint")]]
    assert np.abs(knees).max() < 0.4
    # the root glides 11 x 0.1 units x 0.0564 m forward, times the leg scale (~0.74)
    assert report["root_travel_m"] == pytest.approx(1.1 * 0.0254 / 0.45 * report["scales"]["legs"], rel=0.1)


def _stance_skate(clip, foot):
    return clip.header["retarget_report"]["checks"]["foot_skate"]["feet"][foot]["mean_mps"]


def test_planted_source_feet_stay_planted(tmp_path):
    # the person glides 0.85 m/s on its feet; a contact speed above that makes the detector call
    # both feet planted, so pinning must hold them while the pelvis moves on (off: they slide)
    human = _synthetic(tmp_path, frames=12, step=0.5)
    fast = {"source_contact_speed_m_per_s": 5.0}
    on = retarget(human, "g1", RetargetConfig(**fast))
    off = retarget(human, "g1", RetargetConfig(pin_feet=False, **fast))
    for foot in G1.foot_bodies:
        assert _stance_skate(on, foot) < 0.05  # the check's limit is 0.5
        assert _stance_skate(off, foot) > 0.4
    assert on.header["retarget_report"]["source_contact_share"] == {"left_foot": 1.0, "right_foot": 1.0}
    _check_valid(on, report_bounds=(0.1, 0.3))


def test_source_contacts_on_a_hand_made_trajectory():
    # 30 fps, a floor at z = 0.07: down and still (0-9) but for a one-frame hop (5); swing 10 cm up
    # at 1.5 m/s (11-19) with a one-frame dip to the floor (15); down and still again (20-29)
    z = np.full(30, 0.07)
    z[10:20], z[5], z[15] = 0.17, 0.12, 0.07
    x = np.concatenate([np.zeros(10), np.arange(10) * 0.05, np.full(10, 0.45)])
    points = np.stack([x, np.zeros(30), z], axis=1)
    cfg = RetargetConfig(source_contact_debounce_s=0.07)  # 2 frames at 30 fps
    expect = np.r_[np.ones(10), np.zeros(10), np.ones(10)].astype(bool)
    np.testing.assert_array_equal(source_contacts(points, 30.0, cfg), expect)
    assert not source_contacts(points, 30.0, RetargetConfig(source_contact_debounce_s=0.0))[5]  # a hop
    # the dip is fast (1.5 m/s): no contact; were it slow, the debounce would still drop one frame
    sloppy = {"source_contact_speed_m_per_s": 10.0}
    assert not source_contacts(points, 30.0, RetargetConfig(source_contact_debounce_s=0.07, **sloppy))[15]
    assert source_contacts(points, 30.0, RetargetConfig(source_contact_debounce_s=0.0, **sloppy))[15]
    # a second point (a toe) resting on the floor through the swing plants the foot there
    toe = points.copy()
    toe[10:20, 0], toe[10:20, 2] = 0.0, 0.07
    assert source_contacts(np.stack([points, toe], axis=1), 30.0, cfg)[10:19].all()


@pytest.mark.parametrize(
    "field, value",
    [
        ("pin_cost", -1.0),
        ("source_contact_height_m", float("nan")),
        ("source_contact_speed_m_per_s", 0.0),
        ("source_floor_quantile", 1.5),
        ("source_contact_debounce_s", -0.1),
        ("swing_clearance_m", float("inf")),
    ],
)
def test_bad_pinning_settings_are_one_line_errors(tmp_path, field, value):
    human = _synthetic(tmp_path, frames=2)
    with pytest.raises(MotionError, match=field) as err:
        retarget(human, config=RetargetConfig(**{field: value}))
    assert "\n" not in str(err.value)


def test_knee_beyond_its_limit_stays_inside(tmp_path):
    human = _synthetic(tmp_path, frames=8, knee_deg=-40.0, step=0.0)
    clip = retarget(human, "g1")
    _check_valid(clip, report_bounds=(0.1, 0.3))
    q = np.asarray(clip.joint_pos)
    for name in ("left_knee_joint", "right_knee_joint"):
        knee = q[:, G1.joint_names.index(name)]
        assert knee.min() >= KNEE_LO - LIMIT_TOL_RAD
        assert knee.max() < KNEE_LO + 0.02  # pressed against the limit: the human asks for -0.7 rad


def test_one_frame_clip(tmp_path):
    clip = retarget(_synthetic(tmp_path, frames=1))
    assert clip.num_frames == 1
    _check_valid(clip)


def test_unknown_skeleton_and_key_are_motion_errors(tmp_path):
    human = parse_bvh(synthetic_cmu_bvh(frames=2), "plain.bvh")  # skeleton "bvh": no mapping table
    with pytest.raises(MotionError, match="no key-point mapping"):
        retarget(human)
    human = _synthetic(tmp_path, frames=2)
    with pytest.raises(MotionError, match="unknown key point"):
        retarget(human, config=RetargetConfig(position_costs={"tail": 1.0}))
    with pytest.raises(MotionError, match="unknown robot"):
        retarget(human, robot="nao")


def test_cli_bad_input_exits_2(tmp_path, capsys):
    out = str(tmp_path / "out.npz")
    bad = tmp_path / "bad.bvh"
    bad.write_text(synthetic_cmu_bvh(frames=3).replace("\n0 16.8 0.1", "\n0 nan 0.1"))
    csv = tmp_path / "clip.csv"
    csv.write_text("1,2,3\n")
    good = tmp_path / "good.bvh"
    good.write_text(synthetic_cmu_bvh(frames=3))
    cases = [
        [str(bad), "--out", out],
        [str(csv), "--out", out],
        [str(tmp_path / "missing.txt"), "--out", out],
        [str(good), "--out", str(tmp_path / "out.csv")],
        [str(good), "--out", out, "--frames", "ten"],
        [str(good), "--out", out, "--set", "wings=2"],
        [str(good), "--out", out, "--set", "pin_cost=-5"],
        [str(good), "--out", out, "--set", "pin_feet=maybe"],
        [str(good), "--out", out, "--robot", "nao"],
    ]
    for args in cases:
        assert main(["retarget", *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert err.startswith("legged-rl retarget: error:") and "\n" not in err, err
    assert not (tmp_path / "out.npz").exists()


def test_cli_writes_clip_and_report(tmp_path, capsys):
    src = tmp_path / "stand.bvh"
    src.write_text(synthetic_cmu_bvh(frames=6))
    out = tmp_path / "clips" / "stand.npz"
    assert main(["retarget", str(src), "--out", str(out), "--frames", "1:5", "--set", "iterations=4"]) == 0
    printed = capsys.readouterr().out
    assert "IK:" in printed and "key-body error" in printed
    clip = load_clip(out)
    assert clip.num_frames == 4 and clip.header["source"] == "stand.bvh"
    assert clip.header["retarget_config"]["iterations"] == 4 and clip.header["source_frames"] == [1, 5]
    report = json.loads((tmp_path / "clips" / "stand.report.json").read_text())
    assert report["frames"] == 4 and report["max_joint_limit_violation_rad"] <= LIMIT_TOL_RAD


# --- real clips --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_clips():
    """walk (2 cycles, 77 frames), run (3 cycles, 73 frames), spinkick (its 78 frames)."""
    return {
        "walk": retarget(load_human(DEEPMIMIC / "humanoid3d_walk.txt", cycles=2)),
        "run": retarget(load_human(DEEPMIMIC / "humanoid3d_run.txt", cycles=3)),
        "spinkick": retarget(load_human(DEEPMIMIC / "humanoid3d_spinkick.txt"), frames=(0, 90)),
    }


@needs_data
@pytest.mark.parametrize("name", ["walk", "run", "spinkick"])
def test_real_clip_is_valid(real_clips, name):
    clip = real_clips[name]
    report = _check_valid(clip)
    assert clip.header["licence"] == "MIT" and "Peng" in clip.header["attribution"]
    assert clip.header["source"] == f"humanoid3d_{name}.txt"
    assert report["foot_contact_share"] > 0.4  # feet do reach the floor


@needs_data
def test_real_walk_and_run_go_forward(real_clips):
    walk, run = real_clips["walk"].header["retarget_report"], real_clips["run"].header["retarget_report"]
    assert walk["root_travel_xy_m"][0] > 1.5 and abs(walk["root_travel_xy_m"][1]) < 0.2
    assert run["root_travel_xy_m"][0] > 4.0
    assert walk["foot_skating_m_per_s"] < 0.4


@needs_data
def test_real_walk_keeps_its_stance_feet_planted():
    # the DeepMimic walk (one cycle): pinning off fails the checks' skating limit, on passes it
    human = load_human(DEEPMIMIC / "humanoid3d_walk.txt")
    on, off = retarget(human), retarget(human, config=RetargetConfig(pin_feet=False))
    on_report, off_report = on.header["retarget_report"], off.header["retarget_report"]
    assert off_report["checks"]["foot_skate"]["mean_mps"] > 0.5 and not off_report["checks"]["passed"]
    assert on_report["checks"]["foot_skate"]["mean_mps"] < 0.15 and on_report["checks"]["passed"]
    _check_valid(on, report_bounds=(0.06, 0.25))


@needs_data
def test_real_knee_hyperextension_is_clamped(tmp_path):
    # the walk's first 15 frames with both knees forced to +0.7 rad (DeepMimic knees end at 0)
    doc = json.loads((DEEPMIMIC / "humanoid3d_walk.txt").read_text())
    frames = np.asarray(doc["Frames"])[:15]
    frames[:, [20, 34]] = 0.7  # right_knee, left_knee columns of humanoid3d's frame layout
    shutil.copy(DEEPMIMIC / "humanoid3d.txt", tmp_path / "humanoid3d.txt")
    (tmp_path / "hyper.txt").write_text(json.dumps({"Loop": "none", "Frames": frames.tolist()}))
    # pinning off: its swing clearance rightly bends the straight-legged swing knee a little
    clip = retarget(load_human(tmp_path / "hyper.txt"), config=RetargetConfig(pin_feet=False))
    q = np.asarray(clip.joint_pos)
    for name in ("left_knee_joint", "right_knee_joint"):
        knee = q[:, G1.joint_names.index(name)]
        assert knee.min() >= KNEE_LO - LIMIT_TOL_RAD and knee.max() < KNEE_LO + 0.02


@needs_data
def test_cli_on_a_data_folder_path(tmp_path):
    out = tmp_path / "walk.npz"
    assert (
        main(["retarget", "human/deepmimic/humanoid3d_walk.txt", "--out", str(out), "--frames", "0:10"]) == 0
    )
    assert load_clip(out).header["licence"] == "MIT"
