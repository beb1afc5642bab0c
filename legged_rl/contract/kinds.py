"""The command kinds a contract may name: each kind's `KindSchema` by its `command.kind`.

The built-ins are velocity, motion, motion_window and prompt; `legged_rl/eval/kinds.py:register_command_kind`
adds a new kind's schema here together with its schedule and scorer.
"""

from __future__ import annotations

from legged_rl.contract import motion, motion_window, prompt, velocity
from legged_rl.contract.rules import ContractError, KindSchema

_SCHEMAS: dict[str, KindSchema] = {
    s.name: s for s in (velocity.SCHEMA, motion.SCHEMA, motion_window.SCHEMA, prompt.SCHEMA)
}


def register_kind_schema(schema: KindSchema) -> None:
    """Make a kind known to the contract (again: a no-op for the schema already registered)."""
    if _SCHEMAS.get(schema.name, schema) is not schema:
        raise ValueError(f"command kind '{schema.name}' is already registered")
    _SCHEMAS[schema.name] = schema


def known_kinds() -> tuple[str, ...]:
    return tuple(sorted(_SCHEMAS))


def kind_schema(name: str) -> KindSchema:
    """The kind's schema; a one-line ContractError for a kind no one registered."""
    if name not in _SCHEMAS:
        raise ContractError(
            f"command kind '{name}' is unknown to this evaluator (known: {', '.join(known_kinds())})"
        )
    return _SCHEMAS[name]


def field_owners() -> dict[str, str]:
    """{field: the kind that fills it} for every kind's own fields."""
    return {name: schema.name for schema in _SCHEMAS.values() for name in schema.fields}
