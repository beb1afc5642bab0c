"""Reward and termination terms against hand-computed numbers, on a stand-in env holding only what
each term reads; and the registry that makes them config lines (`legged_rl.terms.registry`).

Every term is built through the registry as the env builds it (`bind`), so a term's knob default
(`task.tracking_sigma`, ...) and its `params` are exercised too. The tracking family's terms are in
test_tracking_mdp.py; `test_every_registered_term_has_a_hand_computed_test` holds every term to it.
"""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

import tasks  # noqa: F401  (registers every family's terms)
from legged_rl.config import REPO_ROOT
from legged_rl.errors import UserError
from legged_rl.terms.registry import REWARDS, TERMINATIONS, reward_choices, termination_choices

T = torch.tensor
F64 = torch.float64
YAW90 = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
"""A 90° turn about z (w x y z): the base's x axis points along world y."""


def _env(**fields) -> SimpleNamespace:
    task = SimpleNamespace(
        soft_joint_limit=0.5,
        foot_clearance_target_m=0.1,
        base_height_target_m=0.3,
        tracking_sigma=0.25,
        feet_air_time_target_s=0.2,
        deviation_joints=[],
    )
    flat = SimpleNamespace(height_at=lambda xy: torch.zeros(xy.shape[:-1], dtype=F64))
    return SimpleNamespace(task_cfg=task, terrain=flat, **fields)


def bind(name: str, env, **params):
    """Reward term `name` built for `env` as the env builds it (knob defaults, then `params`)."""
    return REWARDS.terms[name].bind(env, params, f"task.rewards.{name}")


def bind_termination(name: str, env, **params):
    return TERMINATIONS.terms[name].bind(env, params, f"task.terminations.{name}")


def _velocity_command(*rows) -> SimpleNamespace:
    return SimpleNamespace(kind="velocity", command=T(rows, dtype=F64))


# ----- generic regularisers (legged_rl/envs/rewards.py) -----
def test_lin_vel_z_and_ang_vel_xy_read_the_base_frame() -> None:
    # env 0 is rolled 90° about x: its z axis points along world -y, so of its world velocity
    # (3, 1, 0.5) it reads -1 along its own z. The gyro (base_ang_vel) is body-frame already.
    roll90 = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    env = _env(
        base_quat=T([roll90, [1.0, 0.0, 0.0, 0.0]], dtype=F64),
        qvel=T([[3.0, 1.0, 0.5, 9.0], [0.0, 0.0, -2.0, 9.0]], dtype=F64),  # 4th column: not the base's
        root_dof=0,
        base_ang_vel=T([[0.3, -0.4, 5.0], [0.0, 0.0, 0.0]], dtype=F64),
    )
    assert bind("lin_vel_z", env)(env).tolist() == pytest.approx([1.0, 4.0])
    assert bind("ang_vel_xy", env)(env).tolist() == pytest.approx([0.09 + 0.16, 0.0])  # yaw rate is free


def test_flat_orientation_penalises_the_tilt_of_gravity_in_the_base_frame() -> None:
    env = _env(projected_gravity=T([[0.0, 0.0, -1.0], [0.6, 0.0, -0.8], [0.3, -0.4, -0.866]], dtype=F64))
    assert bind("flat_orientation", env)(env).tolist() == pytest.approx([0.0, 0.36, 0.25])


def test_torques_joint_acc_and_action_rate_sum_squares_over_joints() -> None:
    env = _env(
        joint_torque=T([[1.0, -2.0, 0.5]], dtype=F64),
        joint_vel=T([[1.0, 0.0, -0.5]], dtype=F64),
        prev_joint_vel=T([[0.8, 0.0, -0.5]], dtype=F64),
        control_dt_s=0.02,
        action=T([[1.0, 2.0, 0.5]], dtype=F64),
        last_action=T([[0.0, 0.0, 0.5]], dtype=F64),
    )
    assert bind("torques", env)(env).item() == pytest.approx(1.0 + 4.0 + 0.25)
    assert bind("joint_acc", env)(env).item() == pytest.approx((0.2 / 0.02) ** 2)  # 10 rad/s^2
    assert bind("action_rate", env)(env).item() == pytest.approx(1.0 + 4.0)


def test_joint_limits_penalise_only_beyond_the_soft_range() -> None:
    # Range [-1, 1], soft fraction 0.5 (the task's knob) -> soft range [-0.5, 0.5].
    env = _env(joint_range=T([[-1.0, 1.0], [-1.0, 1.0]], dtype=F64), joint_pos=T([[0.4, -0.2], [0.7, -0.9]]))
    assert bind("joint_limits", env)(env).tolist() == pytest.approx([0.0, 0.2 + 0.4])
    # A range [0, 4] with params soft_limit 0.9: soft range [0.2, 3.8]; 0.1 below, 0.2 above.
    env = _env(joint_range=T([[0.0, 4.0]], dtype=F64), joint_pos=T([[0.1], [4.0], [2.0]], dtype=F64))
    assert bind("joint_limits", env, soft_limit=0.9)(env).tolist() == pytest.approx([0.1, 0.2, 0.0])


def test_feet_slip_counts_planar_speed_of_feet_on_the_ground() -> None:
    env = _env(foot_vel=T([[[0.3, 0.4, 1.0], [2.0, 0.0, 0.0]]]), foot_contact=T([[True, False]]))
    assert bind("feet_slip", env)(env).item() == pytest.approx(0.25)


def test_contacts_self_collision_alive_and_termination() -> None:
    env = _env(
        undesired_contacts=T([[True, False, True], [False, False, False]]),
        self_contacts=T([3.0, 0.0], dtype=F64),
        fell=T([True, False]),
    )
    assert bind("undesired_contacts", env)(env).tolist() == [2.0, 0.0]
    assert bind("self_collision", env)(env).tolist() == [3.0, 0.0]
    assert bind("alive", env)(env).tolist() == [0.0, 1.0]
    assert bind("termination", env)(env).tolist() == [1.0, 0.0]


# ----- velocity terms (tasks/locomotion/rewards.py) -----
def test_velocity_tracking_compares_the_command_with_the_base_frame_velocity() -> None:
    env = _env(
        commands=_velocity_command([1.0, 0.5, 1.0], [1.0, 0.5, 0.0]),
        # env 0 faces world +y: its world velocity (-0.5, 1.0) is (1.0, 0.5) in its own frame.
        base_quat=T([YAW90, [1.0, 0.0, 0.0, 0.0]], dtype=F64),
        qvel=T([[-0.5, 1.0, 0.3], [0.5, 0.5, 0.0]], dtype=F64),
        root_dof=0,
        base_ang_vel=T([[0.0, 0.0, 0.5], [0.0, 0.0, 0.0]], dtype=F64),
    )
    # env 1: error 0.5^2 + 0^2 = 0.25 over sigma 0.25 (the task's tracking_sigma) -> exp(-1).
    assert bind("track_lin_vel_xy", env)(env).tolist() == pytest.approx([1.0, math.exp(-1.0)])
    assert bind("track_lin_vel_xy", env, sigma=1.0)(env).tolist() == pytest.approx([1.0, math.exp(-0.25)])
    # Yaw rate: (1.0 - 0.5)^2 = 0.25 -> exp(-1); env 1 commands 0 and turns at 0 -> 1.
    assert bind("track_ang_vel_z", env)(env).tolist() == pytest.approx([math.exp(-1.0), 1.0])
    assert bind("track_ang_vel_z", env, sigma=0.5)(env).tolist() == pytest.approx([math.exp(-0.5), 1.0])


def test_velocity_progress_pays_speed_along_the_command_capped_and_nothing_for_standing() -> None:
    identity = [1.0, 0.0, 0.0, 0.0]
    env = _env(
        commands=_velocity_command(
            [0.5, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [0.3, 0.4, 0.0],
            [0.0, 0.0, 0.0],
        ),
        # env 4 faces world +y: its world velocity (-0.2, 0.1) is (0.1, 0.2) in its own frame.
        base_quat=T([identity] * 4 + [YAW90, identity], dtype=F64),
        qvel=T(
            [[0.25, 0.3, 0], [1.0, 0, 0], [0, 0, 0], [-1.0, 0, 0], [-0.2, 0.1, 0], [0.5, 0, 0]], dtype=F64
        ),
        root_dof=0,
    )
    # Half the commanded speed along it (the sideways 0.3 unpaid and unpunished); twice it, capped at
    # 1; standing 0; backing off at twice it, -1; (0.1, 0.2) on (0.3, 0.4): 0.11 / 0.25. Under a zero
    # command, the kernel: exp(-0.25 / 0.25).
    expected = [0.5, 1.0, 0.0, -1.0, 0.44, math.exp(-1.0)]
    assert bind("track_lin_vel_progress", env)(env).tolist() == pytest.approx(expected)
    # A command just under min_speed counts as standing: the robot moving at 0.5 earns the kernel.
    assert bind("track_lin_vel_progress", env, min_speed=0.6)(env)[0].item() == pytest.approx(
        math.exp(-(0.25**2 + 0.3**2) / 0.25)
    )


def test_feet_air_time_pays_at_touchdown_by_the_air_time_beyond_its_target() -> None:
    # dt 0.1 s, target 0.25 s. Foot 0 swings for three steps and lands on the fourth; foot 1 stands.
    # At touchdown the clock reads 0.4 s (it counts the landing step): reward 0.4 - 0.25 = 0.15.
    env = _env(
        robot_cfg=SimpleNamespace(foot_sites=["left", "right"]),
        num_envs=2,
        control_dt_s=0.1,
        commands=_velocity_command([0.5, 0.0, 0.0], [0.0, 0.0, 0.3]),  # env 1 only turns in place
    )
    term = bind("feet_air_time", env, target_s=0.25)
    got = []
    for left_down in (False, False, False, True, True):
        env.foot_contact = T([[left_down, True], [left_down, True]])
        got.append(term(env).tolist())
    assert [r[0] for r in got] == pytest.approx([0.0, 0.0, 0.0, 0.15, 0.0])
    assert [r[1] for r in got] == [0.0] * 5  # no planar motion commanded: no step reward
    # Its state is its own and resets with the envs: env 0's clock restarts, env 1's runs on.
    env.foot_contact = T([[False, False], [False, False]])
    term(env)
    term.reset(T([0]))
    assert term.air_time.tolist() == [[0.0, 0.0], [0.1, 0.1]]
    # The default target is the task's knob (0.2 s here).
    assert bind("feet_air_time", env).target_s == 0.2


def test_base_height_penalises_the_squared_distance_from_its_target() -> None:
    # The height is above the ground under the base (the env's property, tested with the terrain).
    env = _env(base_height_above_ground=T([0.35, 0.3, 0.1], dtype=F64))
    assert bind("base_height", env)(env).tolist() == pytest.approx([0.05**2, 0.0, 0.2**2])
    assert bind("base_height", env, target_m=0.1)(env).tolist() == pytest.approx([0.25**2, 0.2**2, 0.0])


def test_feet_clearance_counts_swing_feet_only() -> None:
    env = _env(foot_height=T([[0.04, 0.02]], dtype=F64), foot_contact=T([[False, True]]))
    assert bind("feet_clearance", env)(env).item() == pytest.approx((0.1 - 0.04) ** 2)
    assert bind("feet_clearance", env, target_m=0.2)(env).item() == pytest.approx(0.16**2)


def test_gait_contact_rewards_matching_the_schedule_and_both_feet_when_standing() -> None:
    env = _env(
        foot_contact=T([[True, False], [True, False], [True, True]]),
        gait_phase=T([0.2, 0.7, 0.7]),  # first half: left foot stands; second half: right foot
        commands=_velocity_command([0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]),
    )
    assert bind("gait_contact", env)(env).tolist() == [2.0, 0.0, 2.0]


def test_stand_still_holds_the_default_pose_under_a_zero_command() -> None:
    env = _env(
        joint_pos=T([[0.1, -0.2], [0.3, 0.0]]),
        default_joint_pos=T([0.0, 0.0]),
        commands=_velocity_command([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
    )
    assert bind("stand_still", env)(env).tolist() == pytest.approx([0.3, 0.0])  # only under a zero command


def test_joint_deviation_keeps_the_chosen_joints_near_the_default_pose() -> None:
    env = _env(
        robot_cfg=SimpleNamespace(joint_names=["hip_roll", "knee", "hip_yaw"]),
        joint_pos=T([[0.1, 0.5, -0.2]], dtype=F64),
        default_joint_pos=T([0.0, 0.3, 0.0], dtype=F64),
    )
    assert bind("joint_deviation", env)(env).item() == pytest.approx(0.01 + 0.04 + 0.04)  # all joints
    env.task_cfg.deviation_joints = ["hip_roll", "hip_yaw"]  # the task's knob
    assert bind("joint_deviation", env)(env).item() == pytest.approx(0.01 + 0.04)
    assert bind("joint_deviation", env, joints=["knee"])(env).item() == pytest.approx(0.04)
    with pytest.raises(UserError, match=r"\['ankle'\] are not policy joints"):
        bind("joint_deviation", env, joints=["ankle"])


# ----- the generic termination -----
def test_fall_is_a_low_or_tilted_base() -> None:
    tilt = [1.2, 0.9]  # rad from upright: gravity's z in the base frame is -cos(tilt)
    env = _env(
        robot_cfg=SimpleNamespace(min_base_height_m=0.15, max_tilt_rad=1.0),
        base_height_above_ground=T([0.3, 0.1, 0.3, 0.3], dtype=F64),
        projected_gravity=T(
            [
                [0, 0, -1.0],
                [0, 0, -1.0],
                [math.sin(tilt[0]), 0, -math.cos(tilt[0])],
                [0, 0, -math.cos(tilt[1])],
            ],
            dtype=F64,
        ),
    )
    assert bind_termination("fall", env)(env).tolist() == [False, True, True, False]


def test_stepped_into_gap_is_a_foot_below_the_tops() -> None:
    # Feet (2 per env) at heights: on a stone top, 2 cm into a crack, 8 cm into a pit, far down.
    feet_z = T([[0.02, 0.0], [0.02, -0.02], [0.02, -0.08], [-0.5, -0.6]], dtype=F64)
    env = _env(foot_pos=torch.stack([torch.zeros_like(feet_z), torch.zeros_like(feet_z), feet_z], dim=-1))
    assert bind_termination("stepped_into_gap", env)(env).tolist() == [False, False, True, True]
    deeper = bind_termination("stepped_into_gap", env, below_m=-0.1)
    assert deeper(env).tolist() == [False, False, False, True]


# ----- the registry: config lines, their checks, the modules that register -----
def test_a_reward_line_is_a_weight_or_a_weight_with_params() -> None:
    choices = reward_choices(
        {
            "a": 1.5,
            "b": {"weight": -2, "params": {"sigma": 0.1}},
            "c": 0.0,
            "d": {"weight": 0.0},
            "e": {"term": "a", "weight": 0.5},
        }
    )
    assert {k: (v.weight, v.params, v.term) for k, v in choices.items()} == {
        "a": (1.5, {}, "a"),
        "b": (-2.0, {"sigma": 0.1}, "b"),
        "e": (0.5, {}, "a"),
    }
    bad = {
        "needs a weight": {"x": {"params": {}}},
        r"unknown keys \['sigma'\]": {"x": {"weight": 1.0, "sigma": 0.1}},
        "must be a weight": {"x": "abc"},
        "params must be a mapping": {"x": {"weight": 1.0, "params": [0.1]}},
        "term must be the name of a reward term": {"x": {"weight": 1.0, "term": 3}},
    }
    for message, rewards in bad.items():
        with pytest.raises(UserError, match=message):
            reward_choices(rewards)
    assert termination_choices({"fall": {}, "x": {"params": {"a": 1}}}) == {"fall": {}, "x": {"a": 1}}
    with pytest.raises(UserError, match=r"task.terminations.fall has unknown keys \['weight'\]"):
        termination_choices({"fall": {"weight": 1.0}})


def test_unknown_terms_params_and_types_and_other_commands_are_one_line_errors() -> None:
    env = _env(commands=SimpleNamespace(kind="prompt"), base_height_above_ground=T([0.3], dtype=F64))
    with pytest.raises(UserError, match=r"unknown reward terms \['hop'\] \(known: \[.*'track_lin_vel_xy'"):
        REWARDS.bind(env, {"hop": {}})
    with pytest.raises(
        UserError, match=r"base_height has no parameters \['sigma'\] \(known: \['target_m'\]\)"
    ):
        REWARDS.bind(env, {"base_height": {"sigma": 1.0}})
    with pytest.raises(UserError, match="task.rewards.base_height.params.target_m must be a float, not 'x'"):
        REWARDS.bind(env, {"base_height": {"target_m": "x"}})
    with pytest.raises(UserError, match="reads a velocity command; this task's command is prompt"):
        REWARDS.bind(env, {"track_lin_vel_xy": {}})
    with pytest.raises(UserError, match="unknown termination terms"):
        TERMINATIONS.bind(env, {"tripped": {}})
    # An int where a float is expected is that float; the bound term reads it.
    assert REWARDS.bind(env, {"base_height": {"target_m": 1}})["base_height"](env).item() == pytest.approx(
        0.49
    )
    # A line may use a term under another name, twice over with other parameters.
    twice = REWARDS.bind(
        env,
        {"base_height": {"target_m": 0.0}, "height_to_1m": {"target_m": 1.0}},
        {"height_to_1m": "base_height"},
    )
    assert [t(env).item() for t in twice.values()] == pytest.approx([0.09, 0.49])
    with pytest.raises(UserError, match=r"unknown reward terms \['hop'\]"):
        REWARDS.bind(env, {"x": {}}, {"x": "hop"})


def test_a_required_parameter_and_a_duplicate_name_are_refused() -> None:
    def needs_scale(env, *, scale: float) -> torch.Tensor:
        return torch.full((1,), scale)

    REWARDS(needs_scale, name="test_needs_scale")
    try:
        with pytest.raises(UserError, match=r"needs the parameters \['scale'\]"):
            REWARDS.bind(_env(), {"test_needs_scale": {}})
        assert (
            REWARDS.bind(_env(), {"test_needs_scale": {"scale": 2}})["test_needs_scale"](None).item() == 2.0
        )
        with pytest.raises(ValueError, match="registered twice"):
            REWARDS(lambda env: env, name="test_needs_scale")
    finally:
        REWARDS.remove("test_needs_scale")


def test_every_module_that_registers_terms_is_imported_by_the_tasks_package() -> None:
    # Registration must not depend on which task was imported first: tasks/__init__ imports them all.
    imported = set()
    for node in ast.walk(ast.parse((REPO_ROOT / "tasks" / "__init__.py").read_text())):
        if isinstance(node, ast.ImportFrom):
            imported |= {f"{node.module}.{alias.name}" for alias in node.names}
    registering = set()
    for root in (REPO_ROOT / "legged_rl", REPO_ROOT / "tasks"):
        for path in root.rglob("*.py"):
            if re.search(r"^@(reward_term|termination_term)\b", path.read_text(), re.MULTILINE):
                registering.add(".".join(path.relative_to(REPO_ROOT).with_suffix("").parts))
    assert registering and registering <= imported, sorted(registering - imported)


def test_every_registered_term_has_a_hand_computed_test() -> None:
    # Each reward and termination term is built by `bind(...)` in a test of this file or of
    # test_tracking_mdp.py (the tracking family's), against numbers worked out by hand.
    tests = Path(__file__).parent
    text = (tests / "test_rewards.py").read_text() + (tests / "test_tracking_mdp.py").read_text()
    tested = set(re.findall(r'bind(?:_termination)?\(\s*"(\w+)"', text))
    assert set(REWARDS.terms) <= tested, sorted(set(REWARDS.terms) - tested)
    assert set(TERMINATIONS.terms) <= tested, sorted(set(TERMINATIONS.terms) - tested)


def test_shipped_configs_name_only_registered_terms() -> None:
    import yaml

    for path in sorted((REPO_ROOT / "configs" / "task").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        rewards, terminations = data.get("rewards") or {}, data.get("terminations") or {}
        assert {c.term for c in reward_choices(rewards).values()} <= set(REWARDS.terms), path.name
        assert set(termination_choices(terminations)) <= set(TERMINATIONS.terms), path.name
