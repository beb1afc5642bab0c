"""The contract's value rules: what a number, a range or a list of names must be, the limits that
keep a crafted file from choosing the evaluator's work, and the checks of fields every kind shares.

A file is data from anyone, so every check raises one ContractError naming its field, never a
traceback, a hang or a NaN in a report. Plain Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol


class ContractError(ValueError):
    """An ONNX policy whose metadata is missing, malformed, or does not fit the model."""


def is_number(x: object) -> bool:
    """A finite int or float (not a bool, not a string, not NaN or infinite)."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def is_int(x: object) -> bool:
    """An int, not a bool (JSON's 1e6 is a float: not a whole number here)."""
    return isinstance(x, int) and not isinstance(x, bool)


def is_range(r: object) -> bool:
    """[lo, hi] of finite numbers with lo <= hi."""
    return isinstance(r, list) and len(r) == 2 and all(map(is_number, r)) and r[0] <= r[1]


def matrix_shape(x: object) -> tuple[int, int] | None:
    """(rows, cols) of a non-empty list of equally long non-empty lists of finite numbers, else None."""
    if not (isinstance(x, list) and x and all(isinstance(row, list) and row for row in x)):
        return None
    if len({len(row) for row in x}) != 1 or not all(is_number(v) for row in x for v in row):
        return None
    return len(x), len(x[0])


def short(value: object, limit: int = 60) -> str:
    """`value`'s repr cut to one short line (a crafted value may be megabytes)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def require(ok: bool, name: str, value: object, rule: str) -> None:
    """ContractError "contract 'NAME' is VALUE; it must be RULE" unless `ok`."""
    if not ok:
        raise ContractError(f"contract '{name}' is {short(value)}; it must be {rule}")


FINITE = (lambda x: True, "finite numbers")
NON_NEGATIVE = (lambda x: x >= 0, "finite numbers >= 0")
POSITIVE = (lambda x: x > 0, "finite numbers > 0")
MAX_HISTORY_LENGTH = 1000
"""The most frames a policy's input may stack: 20 s at 50 Hz, far past any trained history (DreamWaq
stacks 5). The evaluator keeps history x frame floats and copies them every step, so a crafted
file must not choose that size freely."""
MIN_CONTROL_DT_S = 1e-4
"""The shortest control step (10 kHz, ten times the fastest legged controller): an episode is
duration / control dt steps, so a tiny one would run for ever."""
MAX_DECIMATION = 1000
"""The most physics steps per control step: each control step keeps every substep's torques."""
MAX_EPISODES = 10_000
"""The most episodes one evaluation runs (the success protocol runs 10)."""
MAX_DURATION_S = 3600.0
"""The longest episode an evaluation runs, simulated seconds (the success protocol's are 20 s)."""
DT_TOLERANCE_S = 1e-9
"""How far decimation x sim_dt_s may be from control_dt_s (`Perturbation.physics_substeps`'s too)."""


def validate_dt(control_dt_s: object, sim_dt_s: object) -> None:
    """Both steps finite and positive, the control step a whole number (1..MAX_DECIMATION) of
    physics steps to float tolerance, and not shorter than MIN_CONTROL_DT_S."""
    require(
        is_number(control_dt_s) and control_dt_s >= MIN_CONTROL_DT_S,
        "control_dt_s",
        control_dt_s,
        f"a finite number >= {MIN_CONTROL_DT_S:g} s",
    )
    require(is_number(sim_dt_s) and sim_dt_s > 0, "sim_dt_s", sim_dt_s, "a finite number > 0 s")
    ratio = control_dt_s / sim_dt_s  # may overflow to inf, never NaN: both are finite and > 0
    decimation = round(ratio) if ratio < MAX_DECIMATION + 1 else MAX_DECIMATION + 1
    if not (
        1 <= decimation <= MAX_DECIMATION and abs(decimation * sim_dt_s - control_dt_s) <= DT_TOLERANCE_S
    ):
        raise ContractError(
            f"contract control_dt_s {control_dt_s} is not a whole multiple (1 to {MAX_DECIMATION})"
            f" of sim_dt_s {sim_dt_s}"
        )


def validate_names(where: str, names: object) -> None:
    """A list of distinct non-empty strings (joint or body names)."""
    ok = isinstance(names, list) and all(isinstance(x, str) and x for x in names)
    require(ok and len(set(names)) == len(names), where, names, "a list of distinct names")


def validate_numbers(where: str, values: object, length: int, rule: tuple = FINITE) -> None:
    """`length` numbers, each passing `rule` (FINITE, NON_NEGATIVE or POSITIVE)."""
    if not isinstance(values, list) or len(values) != length:
        count = len(values) if isinstance(values, list) else "no list of"
        raise ContractError(f"contract '{where}' has {count} entries for {length} joints")
    test, text = rule
    bad = [x for x in values if not (is_number(x) and test(x))]
    if bad:
        raise ContractError(f"contract '{where}' holds {short(bad[0])}; its entries must be {text}")


def validate_terms(where: str, terms: object, with_clip: bool) -> None:
    """Observation-style terms {name, size, scale[, clip]}: a name, a whole size >= 1, a finite
    non-zero scale (the evaluator divides estimates and B's features by it) and a finite clip > 0."""
    keys = {"name", "size", "scale", "clip"} if with_clip else {"name", "size", "scale"}
    if not isinstance(terms, list):
        raise ContractError(f"contract '{where}' is {short(terms)}; it must be a list of terms")
    for term in terms:
        if not (isinstance(term, dict) and keys <= set(term)):
            raise ContractError(f"{where} term {short(term)} lacks {'/'.join(sorted(keys))}")
        ok = isinstance(term["name"], str) and is_int(term["size"]) and term["size"] >= 1
        ok = ok and is_number(term["scale"]) and term["scale"] != 0
        if with_clip:
            ok = ok and is_number(term["clip"]) and term["clip"] > 0
        if not ok:
            raise ContractError(
                f"{where} term {short(term)}: name a string, size a whole number >= 1, scale a finite"
                " non-zero number" + (", clip a finite number > 0" if with_clip else "")
            )


class ContractFields(Protocol):
    """What a kind's `check` reads of the contract it checks (a `schema.Contract`)."""

    control_dt_s: float
    success: dict
    backward: dict
    prompts: dict

    @property
    def num_actions(self) -> int: ...

    @property
    def command_params(self) -> dict: ...


def no_check(contract: ContractFields) -> None:
    """A kind with nothing to check beyond its params."""


@dataclass(frozen=True)
class KindSchema:
    """A command kind's part of the contract: what its `command` block and its own fields may hold.

    The evaluator pairs it with the kind's schedule and scorer (`legged_rl/eval/kinds.py`)."""

    name: str
    """The `command.kind` it is registered under."""
    validate_params: Callable[[dict], None]
    """Raises ContractError where the `command.params` do not fit the kind."""
    command_size: int
    """Width of the command vector a policy of the kind is given (velocity: vx, vy, yaw rate; 0:
    none); the evaluator's robot starts with zeros of it, and its observation sizes are checked so."""
    fields: tuple[str, ...] = ()
    """The contract fields only this kind fills; every other kind's must be {}."""
    check: Callable[[ContractFields], None] = no_check
    """Raises ContractError where the kind's own fields, or its params, do not fit the rest of the
    contract (run after every generic field passed)."""
