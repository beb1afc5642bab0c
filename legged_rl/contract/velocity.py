"""The `velocity` command kind's part of the contract: the command ranges it trained on, and the
sim2sim success protocol it is judged by (its `success` field).

The env's velocity command term writes its block with `velocity_command_block`, the exporter its
`success` field with `success_block`. Plain Python.
"""

from __future__ import annotations

import math

from legged_rl.contract.rules import (
    MAX_DURATION_S,
    MAX_EPISODES,
    ContractError,
    ContractFields,
    KindSchema,
    is_int,
    is_number,
    is_range,
    require,
)

VELOCITY_AXES = ("lin_vel_x", "lin_vel_y", "ang_vel_yaw")
"""Body-frame forward (m/s), left (m/s) and yaw rate (rad/s): the velocity command, in order."""
VELOCITY_PARAMS = (*VELOCITY_AXES, "resample_s", "standing_fraction")
SUCCESS_PROTOCOL = {
    "episodes": 10,
    "duration_s": 20.0,
    "max_lin_vel_rmse_mps": 0.2,
    "max_yaw_rate_rmse_radps": 0.3,
}
"""The sim2sim success protocol's fixed numbers; the command ranges come from the task."""
SUCCESS_KEYS = ("episodes", "duration_s", "command_ranges", "max_lin_vel_rmse_mps", "max_yaw_rate_rmse_radps")
OLDER_VELOCITY_RESET = {
    "base_yaw_rad": [-math.pi, math.pi],
    "joint_pos_noise_rad": 0.1,
    "base_vel_noise": 0.1,
}
"""What every velocity export before v5 trained with: `TaskConfig`'s reset defaults, which no
shipped task config overrode, and a heading drawn over the full circle."""


def velocity_command_block(
    ranges: dict[str, list[float]], resample_s: float, standing_fraction: float
) -> dict:
    """The v4 `command` block of a velocity policy, from the v2/v3 fields (or a task's config)."""
    if not isinstance(ranges, dict):
        raise ContractError(f"contract 'command_ranges' is {ranges!r}; it must map axis -> [lo, hi]")
    return {
        "kind": "velocity",
        "params": {**ranges, "resample_s": resample_s, "standing_fraction": standing_fraction},
    }


def success_block(command_ranges: dict[str, list[float]]) -> dict:
    """The `success` field of a velocity policy judged on `command_ranges`."""
    values = {
        **SUCCESS_PROTOCOL,
        "command_ranges": {a: [float(x) for x in command_ranges[a]] for a in VELOCITY_AXES},
    }
    return {key: values[key] for key in SUCCESS_KEYS}


def validate_velocity_params(params: dict) -> None:
    """The kind's params: [lo, hi] per axis, resample_s > 0, standing_fraction in [0, 1]."""
    missing = [k for k in VELOCITY_PARAMS if k not in params]
    unknown = sorted(k for k in params if k not in VELOCITY_PARAMS)
    if missing or unknown:
        what = "lack " + ", ".join(missing) if missing else "have unknown " + ", ".join(unknown)
        raise ContractError(f"velocity command params {what} (expected {', '.join(VELOCITY_PARAMS)})")
    for axis in VELOCITY_AXES:
        r = params[axis]
        if not is_range(r):
            raise ContractError(
                f"velocity command range '{axis}' is {r!r}; it must be [lo, hi] with lo <= hi"
            )
    if not (is_number(params["resample_s"]) and params["resample_s"] > 0):
        raise ContractError(f"velocity command resample_s is {params['resample_s']!r}; it must be > 0")
    if not (is_number(params["standing_fraction"]) and 0.0 <= params["standing_fraction"] <= 1.0):
        raise ContractError(
            f"velocity command standing_fraction is {params['standing_fraction']!r}; it must be in [0, 1]"
        )


def validate_success(block: object) -> None:
    """{} or exactly SUCCESS_KEYS with positive numbers, bounded work and [lo, hi] ranges."""
    if block == {}:
        return
    if not isinstance(block, dict) or set(block) != set(SUCCESS_KEYS):
        raise ContractError(
            f"contract 'success' is {block!r}; it must be {{}} or have exactly {SUCCESS_KEYS}"
        )
    episodes, duration = block["episodes"], block["duration_s"]
    require(
        is_int(episodes) and 1 <= episodes <= MAX_EPISODES,
        "success.episodes",
        episodes,
        f"an integer in [1, {MAX_EPISODES}]",
    )
    require(
        is_number(duration) and 0 < duration <= MAX_DURATION_S,
        "success.duration_s",
        duration,
        f"a number in (0, {MAX_DURATION_S:g}] s",
    )
    for key in ("max_lin_vel_rmse_mps", "max_yaw_rate_rmse_radps"):
        if not (is_number(block[key]) and block[key] > 0):
            raise ContractError(f"contract 'success.{key}' is {block[key]!r}; it must be a number > 0")
    ranges = block["command_ranges"]
    if not isinstance(ranges, dict) or set(ranges) != set(VELOCITY_AXES):
        raise ContractError(
            f"contract 'success.command_ranges' is {ranges!r}; it must map {VELOCITY_AXES} to [lo, hi]"
        )
    for axis in VELOCITY_AXES:
        if not is_range(ranges[axis]):
            raise ContractError(
                f"contract 'success.command_ranges.{axis}' is {ranges[axis]!r};"
                " it must be [lo, hi] with lo <= hi"
            )


def check(contract: ContractFields) -> None:
    validate_success(contract.success)


SCHEMA = KindSchema(
    "velocity", validate_params=validate_velocity_params, command_size=3, fields=("success",), check=check
)
