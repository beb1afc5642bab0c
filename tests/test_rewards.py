"""Reward terms against hand-computed numbers, on a stand-in env holding only what each term reads."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import torch

from tasks.locomotion import rewards

T = torch.tensor


def _env(**fields) -> SimpleNamespace:
    task = SimpleNamespace(
        soft_joint_limit=0.5, foot_clearance_target_m=0.1, base_height_target_m=0.3, tracking_sigma=0.25
    )
    flat = SimpleNamespace(height_at=lambda xy: torch.zeros(xy.shape[:-1], dtype=torch.float64))
    return SimpleNamespace(task_cfg=task, terrain=flat, **fields)


def test_joint_limits_penalise_only_beyond_the_soft_range() -> None:
    # Range [-1, 1], soft fraction 0.5 -> soft range [-0.5, 0.5].
    env = _env(joint_range=T([[-1.0, 1.0], [-1.0, 1.0]]), joint_pos=T([[0.4, -0.2], [0.7, -0.9]]))
    assert rewards.joint_limits(env).tolist() == pytest.approx([0.0, 0.2 + 0.4])


def test_gait_contact_rewards_matching_the_schedule_and_both_feet_when_standing() -> None:
    contact = T([[True, False], [True, False], [True, True]])
    env = _env(
        foot_contact=contact,
        gait_phase=T([0.2, 0.7, 0.7]),  # first half: left foot stands; second half: right foot
        commands=SimpleNamespace(command=T([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])),
    )
    assert rewards.gait_contact(env).tolist() == [2.0, 0.0, 2.0]


def test_feet_clearance_counts_swing_feet_only() -> None:
    env = _env(
        foot_pos=T([[[0.0, 0.0, 0.04], [0.0, 0.0, 0.02]]], dtype=torch.float64),
        foot_contact=T([[False, True]]),
    )
    env.foot_height = env.foot_pos[..., 2]
    assert rewards.feet_clearance(env).item() == pytest.approx((0.1 - 0.04) ** 2)


def test_feet_slip_counts_planar_speed_of_feet_on_the_ground() -> None:
    env = _env(foot_vel=T([[[0.3, 0.4, 1.0], [2.0, 0.0, 0.0]]]), foot_contact=T([[True, False]]))
    assert rewards.feet_slip(env).item() == pytest.approx(0.25)


def test_base_height_penalises_the_squared_distance_from_its_target() -> None:
    # The height is above the ground under the base (the env's property, tested with the terrain).
    env = _env(base_height_above_ground=T([0.35, 0.3, 0.1], dtype=torch.float64))
    assert rewards.base_height(env).tolist() == pytest.approx([0.05**2, 0.0, 0.2**2])


def test_undesired_contacts_and_stand_still() -> None:
    env = _env(
        undesired_contacts=T([[True, False, True], [False, False, False]]),
        joint_pos=T([[0.1, -0.2], [0.3, 0.0]]),
        default_joint_pos=T([0.0, 0.0]),
        commands=SimpleNamespace(command=T([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])),
    )
    assert rewards.undesired_contacts(env).tolist() == [2.0, 0.0]
    assert rewards.stand_still(env).tolist() == pytest.approx([0.3, 0.0])  # only under a zero command
