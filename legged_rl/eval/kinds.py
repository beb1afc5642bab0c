"""Command kinds in the evaluator: each kind's contract schema with the schedule and scorer that
drive and score it.

A kind is its two parts, one module each:
- below the evaluator, `legged_rl/contract/<kind>.py`: its `KindSchema` (the checks of its
  `command.params` and of the contract fields only it fills, the size of its command);
- here, `legged_rl/eval/<kind>.py`: its `schedule`, a `CommandSchedule` class built as
  `schedule(params, control_dt_s, rng)` that commands the policy in a plain `evaluate`, and its
  `scorer`, a `Scorer` class built as `scorer(params)` that scores each episode.

Adding a kind is one call beside its three pieces, e.g.

    register_command_kind(motion_contract.SCHEMA, schedule=MotionSchedule, scorer=MotionScorer)

which also makes the schema known to the contract (`legged_rl.contract.kinds`).
"""

from __future__ import annotations

from dataclasses import dataclass

from legged_rl.contract import motion as motion_contract
from legged_rl.contract import motion_window as motion_window_contract
from legged_rl.contract import prompt as prompt_contract
from legged_rl.contract import velocity as velocity_contract
from legged_rl.contract.kinds import register_kind_schema
from legged_rl.contract.rules import ContractError, KindSchema
from legged_rl.eval.motion import MotionSchedule, MotionScorer
from legged_rl.eval.motion_window import MotionWindowSchedule, MotionWindowScorer
from legged_rl.eval.prompt import PromptSchedule, PromptScorer
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer
from legged_rl.eval.velocity import VelocitySchedule, VelocityScorer


@dataclass(frozen=True)
class CommandKind:
    schema: KindSchema
    schedule: type[CommandSchedule]
    scorer: type[Scorer]

    @property
    def name(self) -> str:
        return self.schema.name

    def validate(self, params: dict) -> None:
        """The kind's params (the contract's, or the evaluator's once it filled them in)."""
        self.schema.validate_params(params)


_KINDS: dict[str, CommandKind] = {}


def register_command_kind(
    schema: KindSchema, *, schedule: type[CommandSchedule], scorer: type[Scorer]
) -> CommandKind:
    if schema.name in _KINDS:
        raise ValueError(f"command kind '{schema.name}' is already registered")
    register_kind_schema(schema)
    kind = CommandKind(schema, schedule, scorer)
    _KINDS[schema.name] = kind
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


register_command_kind(velocity_contract.SCHEMA, schedule=VelocitySchedule, scorer=VelocityScorer)
register_command_kind(motion_contract.SCHEMA, schedule=MotionSchedule, scorer=MotionScorer)
register_command_kind(motion_window_contract.SCHEMA, schedule=MotionWindowSchedule, scorer=MotionWindowScorer)
register_command_kind(prompt_contract.SCHEMA, schedule=PromptSchedule, scorer=PromptScorer)
