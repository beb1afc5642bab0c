"""Task registry: every task name, its description and its class, read from `configs/task/`.

The config file is the single source: a task exists when `configs/task/<name>.yaml` does, and its
`entry_point` names the class that runs it. Only these installed files choose code: a task's class
is looked up by the task's name (`task_class`), never taken from a saved run's config, which anyone
could have edited to name any module.
"""

from __future__ import annotations

import difflib
import importlib
from dataclasses import dataclass

import yaml

from legged_rl.config import CONFIG_DIR
from legged_rl.errors import UserError


@dataclass(frozen=True)
class TaskInfo:
    name: str
    description: str
    entry_point: str


def list_tasks() -> list[TaskInfo]:
    tasks = []
    for path in sorted((CONFIG_DIR / "task").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        tasks.append(TaskInfo(path.stem, data["description"], data["entry_point"]))
    return tasks


def task_names() -> list[str]:
    return [t.name for t in list_tasks()]


def close_matches(name: str) -> list[str]:
    return difflib.get_close_matches(name, task_names(), n=3, cutoff=0.4)


def task_class(name: str, entry_point: str) -> type:
    """The class that runs task `name`, as the registry names it. `entry_point` is what the config
    in hand says (a saved run's, say): one that differs from the registry's is refused, not run."""
    registered = {t.name: t.entry_point for t in list_tasks()}
    if name not in registered:
        raise UserError(f"unknown task '{name}': not in the task registry ({CONFIG_DIR / 'task'})")
    if entry_point != registered[name]:
        raise UserError(
            f"task '{name}': the config's entry_point '{entry_point}' is not the registry's"
            f" '{registered[name]}'; refusing to import it"
        )
    return resolve_entry_point(registered[name])


def resolve_entry_point(entry_point: str) -> type:
    """The `module:attr` an installed file (task registry, algorithm registry) names."""
    module_name, _, attr = entry_point.partition(":")
    return getattr(importlib.import_module(module_name), attr)
