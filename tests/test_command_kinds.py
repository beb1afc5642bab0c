"""Command kinds: each is its schema below the evaluator (`legged_rl/contract/`) and its schedule and
scorer in it (`legged_rl/eval/kinds.py`); the contract's core checks only what every policy has and
hands the rest to the kind. Run on the shipped policies of the three built-in kinds."""

from __future__ import annotations

import ast
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from legged_rl.config import REPO_ROOT
from legged_rl.contract import kinds as contract_kinds
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import Contract
from legged_rl.eval import kinds
from legged_rl.eval.policy import load_policy
from legged_rl.eval.robot import Robot

POLICIES = {
    "velocity": REPO_ROOT / "tests/data/velocity_flat_quadruped_v2.onnx",
    "motion": REPO_ROOT / "assets/policies/tracking_g1_walk/policy.onnx",
    "prompt": REPO_ROOT / "assets/policies/fb_quadruped/policy.onnx",
}


@pytest.fixture(scope="module")
def contracts() -> dict[str, Contract]:
    return {kind: load_policy(path)[1] for kind, path in POLICIES.items()}


UNSHIPPED_KINDS = ("motion_window",)
"""Built-in kinds with no shipped policy yet (the universal tracker: tests/test_motion_window.py)."""


def test_every_kind_is_one_schema_in_both_registries(contracts) -> None:
    built_in = tuple(sorted([*POLICIES, *UNSHIPPED_KINDS]))
    assert kinds.known_kinds() == contract_kinds.known_kinds() == built_in
    for name in built_in:
        kind = kinds.command_kind(name)
        assert kind.name == name and kind.schema is contract_kinds.kind_schema(name)
    for name in POLICIES:
        assert contracts[name].command_kind == name


def test_a_kinds_own_fields_are_its_alone() -> None:
    assert contract_kinds.field_owners() == {"success": "velocity", "backward": "prompt", "prompts": "prompt"}
    fields = [f for name in POLICIES for f in contract_kinds.kind_schema(name).fields]
    assert len(fields) == len(set(fields)) and set(fields) <= {f.name for f in dataclasses.fields(Contract)}


@pytest.mark.parametrize(
    "kind, field, donor",
    [
        ("velocity", "backward", "prompt"),
        ("velocity", "prompts", "prompt"),
        ("prompt", "success", None),
        ("motion", "backward", "prompt"),
    ],
)
def test_another_kinds_field_is_refused_in_one_line(contracts, kind: str, field: str, donor) -> None:
    value = getattr(contracts[donor], field) if donor else {"episodes": 10}
    assert value, "the borrowed field must be non-empty for the test to mean anything"
    broken = dataclasses.replace(contracts[kind], **{field: value})
    owner = contract_kinds.field_owners()[field]
    with pytest.raises(ContractError) as err:
        broken.validate()
    assert str(err.value) == f"contract '{field}' is for {owner} policies; a {kind} policy's must be {{}}"


def test_the_kind_checks_its_own_fields_against_the_rest_of_the_contract(contracts) -> None:
    """A motion prompt's reference must have one column per policy joint: the prompt kind's check,
    which sees the whole contract."""
    fb = contracts["prompt"]
    joints = fb.num_actions
    z = [[0.0] * len(next(iter(fb.prompts.values()))["z"])] * 2
    reference = {
        "fps": 1.0 / fb.control_dt_s,
        "joint_pos": [[0.0] * (joints - 1)] * 2,
        "root_pos": [[0.0, 0.0, 0.3]] * 2,
        "root_quat": [[1.0, 0.0, 0.0, 0.0]] * 2,
    }
    prompt = {"kind": "motion", "z": z, "source": {}, "reference": reference}
    with pytest.raises(
        ContractError, match=f"joint_pos must be 2 rows \\(one per z row\\) of {joints} finite"
    ):
        dataclasses.replace(fb, prompts={**fb.prompts, "m": prompt}).validate()
    reference["joint_pos"] = [[0.0] * joints] * 2
    dataclasses.replace(fb, prompts={**fb.prompts, "m": prompt}).validate()


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_the_robot_starts_with_the_kinds_command_and_its_schedule_keeps_the_width(contracts, name) -> None:
    contract = contracts[name]
    kind = kinds.command_kind(name)
    robot = Robot(contract)
    assert robot.command.shape == (kind.schema.command_size,) and not robot.command.any()
    assert (robot.motion is not None) == (name == "motion")
    params = contract.command_params
    if name == "prompt":  # the evaluator's params once a prompt is chosen
        from legged_rl.eval.prompt import prompt_params

        params = prompt_params(contract, POLICIES[name], sorted(contract.prompts)[0], 0.5)
    kind.validate(params)
    schedule = kind.schedule(params, contract.control_dt_s, np.random.default_rng(0))
    robot.reset()
    schedule.reset(robot, 0)
    for step in range(3):
        assert np.asarray(schedule.command(step, robot)).shape == (kind.schema.command_size,)


ALLOWED = {"__future__", "collections", "dataclasses", "json", "math", "typing", "numpy"}


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            found.add(node.module or "")
    return found


def test_the_contract_schema_imports_only_itself_numpy_and_the_standard_library() -> None:
    """The env, the exporters and the evaluator all read it: it must stand below all three, torch-free."""
    assert ALLOWED - {"numpy"} <= set(sys.stdlib_module_names)
    paths = sorted((REPO_ROOT / "legged_rl/contract").glob("*.py"))
    assert {p.name for p in paths} >= {"schema.py", "rules.py", "kinds.py", "velocity.py", "motion.py"}
    for path in paths:
        for module in _imports(path):
            ours = module == "legged_rl.contract" or module.startswith("legged_rl.contract.")
            assert ours or module.split(".")[0] in ALLOWED, f"{path.name} imports {module}"
