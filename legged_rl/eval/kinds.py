"""Command kinds: what a contract's `command` block may say, and how the evaluator drives and scores it.

A kind is registered under its name (the block's `kind`) with three things:
- `validate(params)`: raises ContractError where the block's params do not fit the kind;
- `schedule`: a `CommandSchedule` class, built as `schedule(params, control_dt_s, rng)`, that
  commands the policy in a plain `evaluate` (and gives the robot its idle command);
- `scorer`: a `Scorer` class, built as `scorer(params)`, that scores each episode of the kind.

Adding a kind is one call beside its two classes and its validator, e.g.

    register_command_kind("motion", validate=validate_motion_params, schedule=MotionSchedule,
                          scorer=MotionScorer)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from legged_rl.eval.contract import ContractError
from legged_rl.eval.motion import MotionSchedule, MotionScorer, validate_motion_params
from legged_rl.eval.prompt import PromptSchedule, PromptScorer, validate_prompt_params
from legged_rl.eval.schedules import CommandSchedule, VelocitySchedule, validate_velocity_params
from legged_rl.eval.scorers import Scorer, VelocityScorer


@dataclass(frozen=True)
class CommandKind:
    name: str
    validate: Callable[[dict], None]
    schedule: type[CommandSchedule]
    scorer: type[Scorer]


_KINDS: dict[str, CommandKind] = {}


def register_command_kind(
    name: str,
    *,
    validate: Callable[[dict], None],
    schedule: type[CommandSchedule],
    scorer: type[Scorer],
) -> CommandKind:
    if name in _KINDS:
        raise ValueError(f"command kind '{name}' is already registered")
    kind = CommandKind(name, validate, schedule, scorer)
    _KINDS[name] = kind
    return kind


def known_kinds() -> tuple[str, ...]:
    return tuple(sorted(_KINDS))


def command_kind(name: str) -> CommandKind:
    if name not in _KINDS:
        raise ContractError(
            f"command kind '{name}' is unknown to this evaluator (known: {', '.join(known_kinds())})"
        )
    return _KINDS[name]


def require_kind(contract_kind: str, expected: str, protocol: str) -> None:
    """A protocol written for one kind (the success and track protocols score velocity commands)."""
    if contract_kind != expected:
        raise ContractError(
            f"{protocol} needs a '{expected}' policy; this one's command kind is '{contract_kind}'"
        )


register_command_kind(
    "velocity", validate=validate_velocity_params, schedule=VelocitySchedule, scorer=VelocityScorer
)
register_command_kind("motion", validate=validate_motion_params, schedule=MotionSchedule, scorer=MotionScorer)
register_command_kind("prompt", validate=validate_prompt_params, schedule=PromptSchedule, scorer=PromptScorer)
