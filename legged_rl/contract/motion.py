"""The `motion` command kind's part of the contract: a tracker's reference clip at the control rate,
its tracked bodies and training's tracking-failure limits, all in `command.params`.

The tracking task's command term writes the block; `legged_rl/eval/motion.py` plays and scores it.
Plain Python and numpy.
"""

from __future__ import annotations

import numpy as np

from legged_rl.contract.rules import ContractError, ContractFields, KindSchema, is_number, require

REFERENCE_FIELDS = ("root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel")
REFERENCE_FIELDS += ("body_pos", "body_quat")
MOTION_PARAMS = ("fps", "anchor_body", "body_names", "end_effector_bodies", "anchor_height_limit_m")
MOTION_PARAMS += ("anchor_gravity_limit", "end_effector_height_limit_m", "clip", "reference")
REFERENCE_WIDTHS = {
    "root_pos": (3,),
    "root_quat": (4,),
    "root_lin_vel": (3,),
    "root_ang_vel": (3,),
    "joint_pos": (None,),
    "joint_vel": (None,),
    "body_pos": (None, 3),
    "body_quat": (None, 4),
}
"""Each reference array's shape after its T frames (None: the joint or tracked-body count)."""
LIMIT_PARAMS = ("anchor_height_limit_m", "anchor_gravity_limit", "end_effector_height_limit_m")


def validate_motion_params(params: dict) -> None:
    """The kind's params: every field present, fps and the failure limits finite and > 0, tracked
    bodies by name (anchor first, end effectors among them), and a reference of finite arrays that
    agree in length (>= 2 frames), joint count and body count."""
    missing = [k for k in MOTION_PARAMS if k not in params]
    if missing:
        raise ContractError(f"motion command params lack {', '.join(missing)}")
    for key in ("fps", *LIMIT_PARAMS):
        if not (is_number(params[key]) and params[key] > 0):
            raise ContractError(f"motion command {key} is {params[key]!r}; it must be a finite number > 0")
    bodies, ends = params["body_names"], params["end_effector_bodies"]
    if not (isinstance(bodies, list) and bodies and all(isinstance(b, str) for b in bodies)):
        raise ContractError("motion command body_names must be a list of body names")
    if bodies[0] != params["anchor_body"]:
        raise ContractError("motion command body_names must start with the anchor body")
    if not (isinstance(ends, list) and all(isinstance(b, str) and b in bodies for b in ends)):
        raise ContractError("motion command end_effector_bodies must be among body_names")
    ref = params["reference"]
    absent = [k for k in REFERENCE_FIELDS if k not in ref] if isinstance(ref, dict) else REFERENCE_FIELDS
    if absent:
        raise ContractError(f"motion command reference lacks {', '.join(absent)}")
    shapes = {k: _finite_shape(ref[k], k) for k in REFERENCE_FIELDS}
    lengths = {k: shape[0] for k, shape in shapes.items()}
    if len(set(lengths.values())) != 1 or min(lengths.values()) < 2:
        raise ContractError(f"motion command reference arrays differ in length or are too short: {lengths}")
    joints, tracked = shapes["joint_pos"][1], len(bodies)
    for key, width in REFERENCE_WIDTHS.items():
        count = tracked if key.startswith("body") else joints
        expected = tuple(count if w is None else w for w in width)
        if shapes[key][1:] != expected:
            raise ContractError(
                f"motion command reference {key} has shape {shapes[key]}; each frame must be {expected}"
                f" ({joints} joints, {tracked} tracked bodies)"
            )


def _finite_shape(values: object, key: str) -> tuple[int, ...]:
    """The shape of a reference array of finite numbers; ContractError for anything else."""
    try:
        array = np.asarray(values)
    except ValueError:  # ragged rows
        array = None
    if array is None or array.dtype.kind not in "iuf" or array.ndim < 2 or not np.isfinite(array).all():
        raise ContractError(f"motion command reference {key} must be T rows of finite numbers")
    return array.shape


def check(contract: ContractFields) -> None:
    """The reference's joints are the policy's, in order: one column per joint."""
    n = contract.num_actions
    width = len(contract.command_params["reference"]["joint_pos"][0])
    require(width == n, "command.params.reference.joint_pos", f"{width} columns", f"{n} columns")


SCHEMA = KindSchema("motion", validate_params=validate_motion_params, command_size=1, check=check)
"""Its command is the reference frame's index (what the rollout log records); the policy observes
the reference itself."""
