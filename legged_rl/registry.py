"""Task registry: every task name, its description and its class, read from `configs/task/`.

The config file is the single source: a task exists when `configs/task/<name>.yaml` does, and its
`entry_point` names the class that runs it.
"""

from __future__ import annotations

import difflib
import importlib
from dataclasses import dataclass

import yaml

from legged_rl.config import CONFIG_DIR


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


def resolve_entry_point(entry_point: str) -> type:
    module_name, _, attr = entry_point.partition(":")
    return getattr(importlib.import_module(module_name), attr)
