"""Reward and termination terms as data: registered functions with parameters, chosen in config.

A term is a function of the env with keyword-only parameters, registered under its name:

    @reward_term(command="velocity", knobs={"sigma": "tracking_sigma"})
    def track_lin_vel_xy(env, *, sigma: float = 0.25) -> torch.Tensor: ...

and a task's config picks it with its weight and, where it wants other values, its parameters:

    rewards: {track_lin_vel_xy: 1.5}                                       # name: weight
    rewards: {track_lin_vel_xy: {weight: 1.5, params: {sigma: 0.1}}}       # with parameters
    rewards: {track_fine: {term: track_lin_vel_xy, weight: 1.0, params: {sigma: 0.05}}}  # a second use
    terminations: {fall: {}, anchor_height_error: {params: {}}}

A parameter's value comes from the config's `params`, else from the task config field its term
names in `knobs` (where the task's schema has that field: `tracking_sigma`, `soft_joint_limit`, ...),
else from the function's default. A term with state (a per-env buffer) is a class instead: built
once per env as `cls(env, **params)`, called `term(env)` each step, `term.reset(ids)` with the envs.
`command` names the command kind a term reads ("velocity", "motion"; a tuple where several kinds
give the same state): a task with another command is refused when its env is built. Any registered
term is usable by any task through its config line; the modules that register terms are all
imported by the `tasks` package.

This module knows nothing of the env (the terms layer sits below it): terms are typed `Env` (Any).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from typing import Any

from legged_rl.errors import UserError

Env = Any
"""A `legged_rl.envs.LeggedEnv` (or a test's stand-in with the attributes a term reads)."""

BoundTerm = Callable[[Env], Any]
"""A term with its parameters filled in: env -> (num_envs,) tensor; a stateful one also has
`reset(ids)`."""


@dataclass(frozen=True)
class Term:
    """A registered term: what builds it, its parameters and what it needs of the task."""

    name: str
    make: Callable[..., Any]
    """The function (env, *, params) -> tensor, or the stateful term's class (env, *, params)."""
    defaults: dict[str, Any]
    """Each parameter's default (`inspect.Parameter.empty` where the config must give it)."""
    knobs: dict[str, str] = field(default_factory=dict)
    """Parameter -> task config field whose value is its default where the task's schema has it."""
    command: str | tuple[str, ...] | None = None
    """The command kind the term reads (or the kinds, where several give the same state), or None
    for any."""

    def reads(self, kind: str | None) -> bool:
        """Whether a task whose command is `kind` gives this term what it reads."""
        if self.command is None:
            return True
        return kind in ((self.command,) if isinstance(self.command, str) else self.command)

    @property
    def stateful(self) -> bool:
        return inspect.isclass(self.make)

    def bind(self, env: Env, params: Mapping[str, Any], where: str) -> BoundTerm:
        """This term for `env` with `params` (the config's) over its knob and function defaults."""
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise UserError(
                f"{where}: {self.name} has no parameters {unknown} (known: {sorted(self.defaults)})"
            )
        values = dict(self.defaults)
        task_cfg = getattr(env, "task_cfg", None)
        for param, knob in self.knobs.items():
            if hasattr(task_cfg, knob):
                values[param] = getattr(task_cfg, knob)
        for param, value in params.items():
            values[param] = _checked(value, values[param], f"{where}.params.{param}")
        missing = sorted(p for p, v in values.items() if v is inspect.Parameter.empty)
        if missing:
            raise UserError(f"{where}: {self.name} needs the parameters {missing}")
        if self.stateful:
            return self.make(env, **values)
        return partial(self.make, **values)


def _checked(value: Any, default: Any, where: str) -> Any:
    """A config value for a parameter, converted to its default's type (an int where a float is
    expected); a value of another type is a UserError."""
    if default is inspect.Parameter.empty or default is None:
        return value
    if isinstance(default, float) and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, list | tuple) and isinstance(value, list | tuple):
        return list(value)
    if type(value) is not type(default):
        raise UserError(f"{where} must be a {type(default).__name__}, not {value!r}")
    return value


class TermRegistry:
    """Every term of one kind ("reward", "termination") by name; a config line picks one."""

    def __init__(self, kind: str, config_key: str) -> None:
        self.kind, self.config_key = kind, config_key
        self.terms: dict[str, Term] = {}

    def __call__(
        self,
        make: Callable | None = None,
        *,
        name: str | None = None,
        command: str | tuple[str, ...] | None = None,
        knobs: Mapping[str, str] | None = None,
    ) -> Any:
        """Register the decorated function or class under `name` (default: its own name); bare
        (`@reward_term`) or with options (`@reward_term(command="velocity")`)."""

        def register(make: Callable) -> Callable:
            self.add(Term(name or make.__name__, make, _parameters(make), dict(knobs or {}), command))
            return make

        return register(make) if make is not None else register

    def add(self, term: Term) -> None:
        """Register `term`; a second, different term of the same name is a programming error."""
        known = self.terms.get(term.name)
        if known is not None and _origin(known.make) != _origin(term.make):
            raise ValueError(
                f"{self.kind} term '{term.name}' is registered twice: {_origin(known.make)} and"
                f" {_origin(term.make)}"
            )
        unknown = sorted(set(term.knobs) - set(term.defaults))
        if unknown:
            raise ValueError(f"{self.kind} term '{term.name}': knobs name no parameters {unknown}")
        self.terms[term.name] = term

    def remove(self, name: str) -> None:
        """Unregister `name` (tests that register a term of their own)."""
        self.terms.pop(name, None)

    def __contains__(self, name: str) -> bool:
        return name in self.terms

    def bind(
        self, env: Env, chosen: Mapping[str, Mapping[str, Any]], terms: Mapping[str, str] | None = None
    ) -> dict[str, BoundTerm]:
        """The chosen terms ({name: params}) for `env`, in config order, with their parameters
        bound; `terms` maps a config line's name to the registered term it uses where the two
        differ. An unknown term or parameter, a missing one, or a term that reads another command
        kind than `env`'s is a one-line UserError."""
        used = {name: (terms or {}).get(name, name) for name in chosen}
        unknown = sorted(set(used.values()) - set(self.terms))
        if unknown:
            raise UserError(f"unknown {self.kind} terms {unknown} (known: {sorted(self.terms)})")
        kind = getattr(getattr(env, "commands", None), "kind", None)
        bound = {}
        for name, params in chosen.items():
            term, where = self.terms[used[name]], f"{self.config_key}.{name}"
            if not term.reads(kind):
                kinds = term.command if isinstance(term.command, str) else " or ".join(term.command)
                raise UserError(
                    f"{where}: {self.kind} term '{name}' reads a {kinds} command;"
                    f" this task's command is {kind}"
                )
            bound[name] = term.bind(env, params, where)
        return bound


def _parameters(make: Callable) -> dict[str, Any]:
    """The keyword-only parameters of a term function (or of a term class's __init__) and their
    defaults."""
    signature = inspect.signature(make)
    return {p.name: p.default for p in signature.parameters.values() if p.kind is p.KEYWORD_ONLY}


def _origin(make: Callable) -> str:
    return f"{make.__module__}.{make.__qualname__}"


REWARDS = TermRegistry("reward", "task.rewards")
"""Every reward term: a function or class of the env returning (num_envs,) float64, unweighted."""
TERMINATIONS = TermRegistry("termination", "task.terminations")
"""Every termination term: a function or class of the env returning (num_envs,) bool."""

reward_term = REWARDS
"""Decorator: register a reward term (see the module docstring)."""
termination_term = TERMINATIONS
"""Decorator: register a termination term."""


@dataclass(frozen=True)
class RewardChoice:
    """One line of `task.rewards`: the term's weight and its parameters."""

    weight: float
    params: dict[str, Any]
    term: str
    """The registered term the line uses: its own name, unless it names another (`term:`), so
    one term can be weighted twice with other parameters (a wide and a narrow tracking kernel)."""


def reward_choices(rewards: Mapping[str, Any]) -> dict[str, RewardChoice]:
    """`task.rewards` read: each entry is a weight, or {weight, params, term}; weight-0 terms are
    left out (not computed at all). A malformed entry is a one-line UserError."""
    choices = {}
    for name, entry in rewards.items():
        where = f"task.rewards.{name}"
        term = name
        if isinstance(entry, Mapping):
            extra = sorted(set(entry) - {"weight", "params", "term"})
            if extra:
                raise UserError(f"{where} has unknown keys {extra} (known: ['params', 'term', 'weight'])")
            if "weight" not in entry:
                raise UserError(f"{where} needs a weight ({{weight: W, params: {{...}}}})")
            weight, params = entry["weight"], entry.get("params") or {}
            term = entry.get("term") or name
            if not isinstance(term, str):
                raise UserError(f"{where}.term must be the name of a reward term, not {term!r}")
        else:
            weight, params = entry, {}
        if isinstance(weight, bool) or not isinstance(weight, int | float):
            raise UserError(f"{where} must be a weight or {{weight: W, params: {{...}}}}, not {entry!r}")
        if not isinstance(params, Mapping):
            raise UserError(f"{where}.params must be a mapping of parameter: value, not {params!r}")
        if weight != 0.0:
            choices[name] = RewardChoice(float(weight), dict(params), term)
    return choices


def reward_weights(rewards: Mapping[str, Any]) -> dict[str, float]:
    """{name: weight} of the terms `task.rewards` switches on (what a twin of the env, e.g. the
    Brax adapter, or a check like FB's 'no weighted rewards' reads)."""
    return {name: choice.weight for name, choice in reward_choices(rewards).items()}


def termination_choices(terminations: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """`task.terminations` read: {name: params}; each entry is {}, null or {params: {...}}. A
    malformed entry is a one-line UserError."""
    chosen = {}
    for name, entry in terminations.items():
        where = f"task.terminations.{name}"
        entry = {} if entry is None else entry
        if not isinstance(entry, Mapping):
            raise UserError(f"{where} must be {{}} or {{params: {{...}}}}, not {entry!r}")
        extra = sorted(set(entry) - {"params"})
        if extra:
            raise UserError(f"{where} has unknown keys {extra} (known: ['params'])")
        params = entry.get("params") or {}
        if not isinstance(params, Mapping):
            raise UserError(f"{where}.params must be a mapping of parameter: value, not {params!r}")
        chosen[name] = dict(params)
    return chosen
