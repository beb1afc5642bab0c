"""The gait comparison of issue 23 (scripts/amp_gait.py): its measures on a gait made by hand, and
its verdict."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
import amp_gait  # noqa: E402

DT = 0.02


def _stepping(
    period_s: float, duty: float, lift_m: float, stride_m: float = 1.0, seconds: float = 8.0
) -> np.ndarray:
    """(T, 2, 3) feet of a walk: each foot still on the floor for `duty` of each period, then
    swinging `stride_m` forward along a half-sine `lift_m` high; the feet half a period apart."""
    t = np.arange(int(round(seconds / DT))) * DT
    feet = np.zeros((len(t), 2, 3))
    for f, offset in enumerate((0.0, 0.5)):
        phase = (t / period_s + offset) % 1.0
        swing = phase >= duty
        s = np.where(swing, (phase - duty) / (1.0 - duty), 0.0)
        cycles = np.floor(t / period_s + offset)
        feet[:, f, 0] = stride_m * (cycles + s)  # one stride per period, all of it in swing
        feet[:, f, 2] = np.where(swing, lift_m * np.sin(np.pi * s), 0.0)
    return feet


def test_measures_read_a_gait_made_by_hand() -> None:
    m = amp_gait.gait_measures(_stepping(period_s=1.25, duty=0.6, lift_m=0.12), DT)
    assert m["stride_frequency_hz"] == pytest.approx(0.8, abs=0.07)
    # Stance is "low and slow": the swing's first and last few centimetres count as stance.
    assert m["duty_factor"] == pytest.approx(0.6, abs=0.06)
    assert m["foot_clearance_m"] == pytest.approx(0.12, abs=0.005)


def test_a_shuffle_reads_as_fast_low_steps() -> None:
    walk = amp_gait.gait_measures(_stepping(period_s=1.25, duty=0.6, lift_m=0.12), DT)
    shuffle = amp_gait.gait_measures(_stepping(period_s=0.4, duty=0.6, lift_m=0.03, stride_m=0.2), DT)
    assert shuffle["stride_frequency_hz"] == pytest.approx(2.5, abs=0.15)
    assert shuffle["stride_frequency_hz"] > 3 * walk["stride_frequency_hz"]
    assert shuffle["foot_clearance_m"] == pytest.approx(0.03, abs=0.003)


def test_wasserstein_is_the_shift_between_two_copies() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=5000)
    assert amp_gait.wasserstein_1d(a, a + 0.3) == pytest.approx(0.3, abs=1e-9)
    assert amp_gait.wasserstein_1d(a, a) == 0.0


def _row(policy: str, speed: float, **values: float) -> dict:
    base = {
        "stride_frequency_hz": 1.0,
        "duty_factor": 0.5,
        "foot_clearance_m": 0.1,
        "joint_w1_mean_rad": 0.2,
        "cost_of_transport": 1.0,
        "lin_vel_rmse_mps": 0.1,
        "yaw_rate_rmse_radps": 0.3,
        "yaw_rate_sway_radps": 0.2,
    }
    return {"policy": policy, "speed_mps": speed, "fell": False, **base, **values}


def test_verdict_counts_measures_closer_to_the_clip() -> None:
    reference = {"stride_frequency_hz": 0.75, "duty_factor": 0.45, "foot_clearance_m": 0.15}
    rows = [
        # Closer on stride, duty, clearance and joints; worse cost of transport: 4 of 5.
        _row("amp", 0.5, stride_frequency_hz=0.8, duty_factor=0.47, foot_clearance_m=0.14,
             joint_w1_mean_rad=0.1, cost_of_transport=1.5, lin_vel_rmse_mps=0.14),
        _row("task", 0.5),
        # The same gait, but tracking 0.06 m/s worse than the task-only policy: missed.
        _row("amp", 1.0, stride_frequency_hz=0.8, duty_factor=0.47, foot_clearance_m=0.14,
             joint_w1_mean_rad=0.1, cost_of_transport=1.5, lin_vel_rmse_mps=0.16),
        _row("task", 1.0),
    ]  # fmt: skip
    first, second = amp_gait.judge(rows, reference, "amp", "task")
    assert first["closer_count"] == 4 and not first["closer"]["cost_of_transport"]
    assert first["passed"]
    assert second["closer_count"] == 4 and second["lin_vel_rmse_gap_mps"] == pytest.approx(0.06)
    assert not second["passed"]
    # A stride frequency overshooting the clip's by more than the baseline undershoots it is farther.
    rows[0]["stride_frequency_hz"] = 1.3
    assert not amp_gait.judge(rows, reference, "amp", "task")[0]["closer"]["stride_frequency_hz"]


def test_a_fall_fails_the_verdict() -> None:
    rows = [
        {"policy": "amp", "speed_mps": 0.5, "fell": True},
        _row("task", 0.5, joint_w1_legs_rad=0.2, joint_w1_arms_rad=0.2),
    ]
    (verdict,) = amp_gait.judge(rows, {}, "amp", "task")
    assert not verdict["passed"]
    assert "fell" in amp_gait.markdown({"reference": _reference(), "rows": rows, "verdicts": [verdict]})


def _reference() -> dict:
    return {
        "speed_mps": 0.7,
        "stride_frequency_hz": 0.75,
        "duty_factor": 0.45,
        "foot_clearance_m": 0.15,
        "yaw_rate_sway_radps": 0.4,
    }


def test_sway_is_the_swing_about_the_moving_mean() -> None:
    t = np.arange(500) * DT  # 10 s
    turning = 0.3 + 0.5 * np.sin(2 * np.pi * 1.0 * t)  # a steady turn plus a 1 Hz swing
    assert amp_gait.sway_rms(turning, DT) == pytest.approx(0.5 / np.sqrt(2), rel=0.01)
    assert amp_gait.sway_rms(np.full(100, 0.3), DT) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="shorter"):
        amp_gait.sway_rms(turning[:20], DT)
