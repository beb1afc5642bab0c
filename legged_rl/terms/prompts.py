"""Prompt rewards of the FB tasks, written once for torch (the env) and numpy (a replay buffer).

A reward prompt asks a trained FB agent for z = normalise(sum_i r(s'_i) B(s'_i)) over buffer states;
the same function then scores the prompted policy in the env, and is the reward a PPO baseline of
that prompt trains on (`task.reward_prompt`). Each function reads a dict of named raw features, the
terms of the task's backward group (`task.observations.backward`), scales divided out (`split_features`):

  base_lin_vel (..., 3) m/s and base_ang_vel (..., 3) rad/s in the base frame;
  projected_gravity (..., 3) unit vector; base_height (..., 1) m above the terrain;
  joint_pos_rel, joint_vel (..., J); hand_height (..., H) m above the terrain (FB tasks' own term).

Every reward is in [0, 1] per step: a product of Gaussian kernels k(e, s) = exp(-(e / s)^2), each
width `s` in the unit of its error, with the uprightness factor u = clip(-g_z, 0, 1)^2 (1 upright,
1/2 at 45 degrees of tilt, 0 on the side or upside down). Functions take their array functions from
the arguments' namespace (`array_api_compat`), so one line runs on both; a test holds them equal.

A function's keyword-only arguments are its parameters: those without a default must be given in
the prompt's `params`, the others may be.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from array_api_compat import array_namespace

from legged_rl.errors import UserError

Features = Mapping[str, Any]


@dataclass(frozen=True)
class PromptReward:
    """A registered prompt reward function, the features it reads and its parameters."""

    name: str
    fn: Callable[..., Any]
    features: tuple[str, ...]
    required: tuple[str, ...]
    """Parameters a prompt must give."""
    defaults: dict[str, float]
    """Parameters a prompt may give, with their defaults."""


REWARDS: dict[str, PromptReward] = {}
"""Every prompt reward function by name."""


def prompt_reward(*features: str) -> Callable:
    """Register the decorated function (features, *, params) as the prompt reward of its name."""

    def register(fn: Callable) -> Callable:
        params = [p for p in inspect.signature(fn).parameters.values() if p.kind is p.KEYWORD_ONLY]
        required = tuple(p.name for p in params if p.default is p.empty)
        defaults = {p.name: float(p.default) for p in params if p.default is not p.empty}
        REWARDS[fn.__name__] = PromptReward(fn.__name__, fn, tuple(features), required, defaults)
        return fn

    return register


# ----- shared factors -----
def upright(gravity):
    """u = clip(-g_z, 0, 1)^2 of the projected gravity (..., 3): 1 upright, 0 at 90 degrees and beyond."""
    xp = array_namespace(gravity)
    return xp.clip(-gravity[..., 2], 0.0, 1.0) ** 2


def kernel(err_sq, sigma: float):
    """exp(-err_sq / sigma^2): 1 at no error, exp(-1) at an error of sigma."""
    xp = array_namespace(err_sq)
    return xp.exp(-err_sq / (sigma * sigma))


def _planar_speed_sq(f: Features, vx: float = 0.0, vy: float = 0.0):
    v = f["base_lin_vel"]
    return (v[..., 0] - vx) ** 2 + (v[..., 1] - vy) ** 2


# ----- the prompt rewards -----
@prompt_reward("base_lin_vel", "base_ang_vel", "projected_gravity")
def stand_still(f: Features, *, lin_sigma: float = 0.2, ang_sigma: float = 0.5):
    """Stand upright without moving:
    r = u · exp(-|v|^2 / lin_sigma^2) · exp(-|ω|^2 / ang_sigma^2), v and ω the base's 3-d velocities."""
    xp = array_namespace(f["base_lin_vel"])
    lin = xp.sum(f["base_lin_vel"] ** 2, axis=-1)
    ang = xp.sum(f["base_ang_vel"] ** 2, axis=-1)
    return upright(f["projected_gravity"]) * kernel(lin, lin_sigma) * kernel(ang, ang_sigma)


@prompt_reward("base_lin_vel", "base_ang_vel", "projected_gravity")
def walk(f: Features, *, vx: float, vy: float = 0.0, lin_sigma: float = 0.25, yaw_sigma: float = 0.5):
    """Walk at the base-frame velocity (vx, vy) m/s without turning:
    r = u · exp(-((v_x - vx)^2 + (v_y - vy)^2) / lin_sigma^2) · exp(-ω_z^2 / yaw_sigma^2)."""
    yaw = f["base_ang_vel"][..., 2] ** 2
    return (
        upright(f["projected_gravity"])
        * kernel(_planar_speed_sq(f, vx, vy), lin_sigma)
        * kernel(yaw, yaw_sigma)
    )


@prompt_reward("base_lin_vel", "base_ang_vel", "projected_gravity")
def turn(f: Features, *, yaw_rate: float, lin_sigma: float = 0.25, yaw_sigma: float = 0.5):
    """Turn on the spot at yaw_rate rad/s (positive: to the left):
    r = u · exp(-(ω_z - yaw_rate)^2 / yaw_sigma^2) · exp(-(v_x^2 + v_y^2) / lin_sigma^2)."""
    yaw = (f["base_ang_vel"][..., 2] - yaw_rate) ** 2
    return upright(f["projected_gravity"]) * kernel(yaw, yaw_sigma) * kernel(_planar_speed_sq(f), lin_sigma)


@prompt_reward("base_lin_vel", "base_height", "projected_gravity")
def crouch(f: Features, *, height: float, height_sigma: float = 0.03, lin_sigma: float = 0.25):
    """Hold the base at `height` m above the terrain (below its standing height), in place:
    r = u · exp(-(h - height)^2 / height_sigma^2) · exp(-(v_x^2 + v_y^2) / lin_sigma^2)."""
    err = (f["base_height"][..., 0] - height) ** 2
    return (
        upright(f["projected_gravity"]) * kernel(err, height_sigma) * kernel(_planar_speed_sq(f), lin_sigma)
    )


@prompt_reward("base_lin_vel", "hand_height", "projected_gravity")
def raise_hand(
    f: Features, *, height: float, hand: float = -1.0, height_sigma: float = 0.1, lin_sigma: float = 0.25
):
    """Raise a hand to at least `height` m above the terrain, in place (a humanoid's `hand_sites`):
    r = u · exp(-max(height - h_hand, 0)^2 / height_sigma^2) · exp(-(v_x^2 + v_y^2) / lin_sigma^2),
    h_hand the `hand`-th hand's height (an index into task.hand_sites; -1: the higher hand)."""
    xp = array_namespace(f["hand_height"])
    hands = f["hand_height"]
    h = xp.max(hands, axis=-1) if hand < 0 else hands[..., int(hand)]
    short = xp.clip(height - h, 0.0, None) ** 2
    return (
        upright(f["projected_gravity"]) * kernel(short, height_sigma) * kernel(_planar_speed_sq(f), lin_sigma)
    )


# ----- features and prompts -----
def split_features(obs, terms: Sequence[Any], widths: Sequence[int]) -> dict[str, Any]:
    """Cut flat observations `obs` (..., sum(widths)), a group of `terms` (each with `.name` and
    `.scale`, e.g. `ObsTerm`) `widths[i]` wide, into {term name: raw value (..., width)}, each
    divided by its term's scale. (A value the term clipped stays clipped.)"""
    if len(terms) != len(widths):
        raise ValueError(f"{len(terms)} terms but {len(widths)} widths")
    if obs.shape[-1] != sum(widths):
        raise ValueError(f"observations are {obs.shape[-1]} wide, the terms {sum(widths)}")
    features, start = {}, 0
    for term, width in zip(terms, widths, strict=True):
        features[term.name] = obs[..., start : start + width] / term.scale
        start += width
    return features


def resolve_prompt(name: str, prompts: Mapping[str, Any], features: Sequence[str] | None = None) -> Callable:
    """The reward function of the prompt `name` in `prompts` ({name: PromptConfig}), bound to its
    parameters: a callable features -> (...,) reward. With `features` (the names the backward group
    holds), also checks that they include what the function reads. Bad input is a UserError."""
    if name not in prompts:
        raise UserError(f"unknown prompt '{name}' (known: {sorted(prompts)})")
    prompt = prompts[name]
    if prompt.reward not in REWARDS:
        raise UserError(
            f"prompt '{name}': unknown prompt reward function '{prompt.reward}' (known: {sorted(REWARDS)})"
        )
    spec = REWARDS[prompt.reward]
    params = dict(prompt.params)
    unknown = sorted(set(params) - set(spec.required) - set(spec.defaults))
    if unknown:
        accepted = sorted([*spec.required, *spec.defaults])
        raise UserError(f"prompt '{name}': {spec.name} has no parameters {unknown} (accepted: {accepted})")
    missing = sorted(set(spec.required) - set(params))
    if missing:
        raise UserError(f"prompt '{name}': {spec.name} needs the parameters {missing}")
    if features is not None:
        lacking = sorted(set(spec.features) - set(features))
        if lacking:
            raise UserError(f"prompt '{name}': {spec.name} reads {lacking}, which the backward group lacks")
    return partial(spec.fn, **{k: float(v) for k, v in params.items()})
