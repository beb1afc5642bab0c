"""The `Contract`: every field an exported policy carries, how it is stored and read, and its checks.

Each field is stored as one ONNX `metadata_props` entry whose value is JSON. `validate` checks the
fields every policy has, then hands the `command` block and the kind's own fields to the command
kind (`kinds.kind_schema`). Plain Python: deployments and the evaluator read it without torch.
"""

from __future__ import annotations

import json
from dataclasses import MISSING, asdict, dataclass, field, fields

from legged_rl.contract.kinds import field_owners, kind_schema
from legged_rl.contract.rules import (
    FINITE,
    MAX_HISTORY_LENGTH,
    NON_NEGATIVE,
    POSITIVE,
    ContractError,
    KindSchema,
    is_int,
    is_number,
    is_range,
    matrix_shape,
    require,
    short,
    validate_dt,
    validate_names,
    validate_numbers,
    validate_terms,
)
from legged_rl.contract.velocity import OLDER_VELOCITY_RESET, velocity_command_block

CONTRACT_VERSION = 5
READABLE_VERSIONS = (2, 3, 4, 5)
"""v2 files lack `estimates` and `privileged` (they default to none); v2 and v3 files carry the
velocity command as `command_ranges`, `command_resample_s` and `standing_fraction`, which
`from_metadata` turns into the v4 `command` block; files before v5 lack `held_joints_mode`,
`action_latency_steps`, `reset` and `success` (`older_defaults` says what those exports did)."""
KEY_PREFIX = "legged_rl."
LEGACY_COMMAND_KEYS = ("command_ranges", "command_resample_s", "standing_fraction")
"""The v2/v3 velocity-only fields the v4 `command` block replaced."""
FIELD_SINCE = {
    "estimates": 3,
    "privileged": 3,
    "held_joints_mode": 5,
    "action_latency_steps": 5,
    "reset": 5,
    "success": 5,
}
"""The version that added each field with a default; a file of that version or later must carry it."""
OPTIONAL_FIELDS = ("backward", "prompts", "height_map", "recurrent_state", "diagnostics")
"""Fields added to v5 later (with the FB export and its `prompt` command kind; the elevation map; a
recurrent policy's state; outputs for people to look at):
written by every export since, read as {} where absent (earlier v5 files); readers that predate them
ignore the keys (and refuse the `prompt` kind, or the map terms, as unknown)."""
HEIGHT_MAP_KEYS = ("points", "shape", "offset_m", "ray_start_m", "max_range_m", "fill_m")
RECURRENT_STATE_KEYS = ("input", "output", "size")
MAX_STATE_SIZE = 65536
DIAGNOSTIC_KINDS = ("map_attention",)
"""What a `diagnostics` output may be: `map_attention`, (1, H·W) weights over the height map's points
(summing to 1, row by row as `height_map.points`): where the policy looks, drawn in the eval video."""
"""A recurrent state wider than this is refused (no policy here comes near; a corrupt file might)."""
HELD_JOINTS_MODES = ("welded", "servoed")
"""How training held the `held_joints`: welded at `target_pos` (no dofs), or servoed there by PD."""
RESET_KEYS = ("base_yaw_rad", "joint_pos_noise_rad", "base_vel_noise")
PER_JOINT_RULES = {
    "default_joint_pos": FINITE,
    "action_scale": FINITE,
    "kp": NON_NEGATIVE,  # a negative gain pushes the joint away from its target
    "kd": NON_NEGATIVE,
    "torque_limit": POSITIVE,  # the actuator's force range is [-limit, limit]
}
"""The per-joint lists and what each entry must be."""


@dataclass
class Contract:
    version: int
    task: str
    robot: str
    default_model: str
    """Training MJCF, relative to the legged_rl repository root (or `pkg://...`)."""
    target_model: str
    """The sim2sim target MJCF of the same robot, or "" when the robot has none."""
    joint_names: list[str]
    """Actuated joints in action (and observation) order."""
    default_joint_pos: list[float]
    action_scale: list[float]
    """Joint target = default_joint_pos + action_scale * action, rad."""
    kp: list[float]
    kd: list[float]
    torque_limit: list[float]
    control_dt_s: float
    sim_dt_s: float
    integrator: str
    """MuJoCo integrator the policy trained with ("" = the model file's own)."""
    observation: list[dict]
    """Terms in order: {name, size, scale, clip}; value = clip(raw * scale, -clip, clip)."""
    history_length: int
    command: dict
    """What the policy is commanded with: {kind, params}; `params` is the kind's own (velocity:
    {lin_vel_x, lin_vel_y, ang_vel_yaw, resample_s, standing_fraction}). (Since v4.)"""
    init_base_height_m: float
    min_base_height_m: float
    max_tilt_rad: float
    held_joints: dict
    """Actuated joints the policy does not command: {names, target_pos, kp, kd, torque_limit}."""
    gait_period_s: float
    """Period of the stride clock the `gait_phase` observation term reads."""
    estimates: list[dict] = field(default_factory=list)
    """What the policy's second output, `estimate`, predicts, in order: {name, size, scale} terms of
    the simulator's state (DreamWaq: base_lin_vel). Empty: the policy has one output. (Since v3.)"""
    privileged: dict = field(default_factory=dict)
    """For a teacher whose policy reads privileged terms: {foot_bodies, contact_threshold_n,
    height_scan_points, height_scan_offset_m}, so an evaluator can compute them. (Since v3.)"""
    held_joints_mode: str = ""
    """How training held `held_joints`: "welded" (locked at target_pos, no dofs) or "servoed" (by
    their PD law); "" in a file before v5 (not recorded). An evaluator servoes them either way. (Since v5.)"""
    action_latency_steps: list[int] | None = None
    """[lo, hi]: training delayed each action by a whole number of control steps drawn uniformly from
    this range per episode; the evaluator applies none. None in a file before v5. (Since v5.)"""
    reset: dict = field(default_factory=dict)
    """Training's randomisation of the default-pose reset: {base_yaw_rad: [lo, hi],
    joint_pos_noise_rad, base_vel_noise}; the evaluator resets without it. {} for kinds that reset
    elsewhere (motion: on the reference). (Since v5.)"""
    success: dict = field(default_factory=dict)
    """The sim2sim success protocol for a velocity policy: {episodes, duration_s, command_ranges,
    max_lin_vel_rmse_mps, max_yaw_rate_rmse_radps}; {} for other kinds and files before v5. (Since v5.)"""
    backward: dict = field(default_factory=dict)
    """A `prompt` policy's backward map B, a second ONNX file: {file (beside the policy), observation
    (its input terms, as `observation`'s), hand_sites (only where a term reads them: [{name, body,
    offset}])}; {} for other kinds. (v5, optional.)"""
    height_map: dict = field(default_factory=dict)
    """The elevation map that the `height_map` and `height_map_mask` terms read: {points: [[x, y] in
    the base's yaw frame, row by row], shape: [H, W], offset_m, ray_start_m, max_range_m, fill_m}
    (`legged_rl/terms/height_map.py` says what each ray measures); {} for a policy without the map.
    (v5, optional.)"""
    recurrent_state: dict = field(default_factory=dict)
    """A recurrent policy's memory (PIE's GRU): {input, output, size}: the graph's input named `input`
    takes a (1, size) float32 state, zeros at each episode start, and its output named `output` is the
    state to feed at the next control step. {} for a policy without memory. (v5, optional.)"""
    diagnostics: dict = field(default_factory=dict)
    """Graph outputs for people, not for the motors: {kind (one of DIAGNOSTIC_KINDS): output name},
    after `actions` (and `estimate`), before a recurrent state, in this order. {} for none. (v5,
    optional.)"""
    prompts: dict = field(default_factory=dict)
    """A `prompt` policy's prompts by name: {kind: "reward" | "goal" | "motion", z: [d floats] ([[d
    floats] x T] for motion), source: {...}, reward: {function, params} (reward prompts only),
    reference: {fps, joint_pos, root_pos, root_quat} (motion prompts only)}; {} for other kinds.
    (v5, optional.)"""

    @property
    def obs_dim(self) -> int:
        return sum(int(t["size"]) for t in self.observation) * self.history_length

    @property
    def num_actions(self) -> int:
        return len(self.joint_names)

    @property
    def decimation(self) -> int:
        return int(round(self.control_dt_s / self.sim_dt_s))

    @property
    def command_kind(self) -> str:
        return self.command["kind"]

    @property
    def command_params(self) -> dict:
        return self.command["params"]

    @property
    def estimate_dim(self) -> int:
        return sum(int(t["size"]) for t in self.estimates)

    def to_metadata(self) -> dict[str, str]:
        return {KEY_PREFIX + k: json.dumps(v) for k, v in asdict(self).items()}

    @classmethod
    def from_metadata(cls, meta: dict[str, str]) -> Contract:
        """Read and validate a contract. An older readable version is upgraded to the current
        layout (so the result's `version` is always CONTRACT_VERSION): its velocity fields become
        the `command` block; fields added since take `older_defaults`."""
        version = _load(meta, "version")
        if not is_int(version) or version not in READABLE_VERSIONS:
            raise ContractError(f"contract version {version}; this evaluator reads {READABLE_VERSIONS}")
        values = {}
        for f in fields(cls):
            added = FIELD_SINCE.get(f.name, 1)
            if f.name in OPTIONAL_FIELDS and KEY_PREFIX + f.name not in meta:
                continue  # the default: a file from before these fields
            if f.name == "command" and version < 4:
                values["command"] = velocity_command_block(*(_load(meta, k) for k in LEGACY_COMMAND_KEYS))
            elif KEY_PREFIX + f.name in meta or version >= added:
                values[f.name] = _load(meta, f.name)
            elif f.default is MISSING and f.default_factory is MISSING:
                raise ContractError(
                    f"policy metadata lacks '{KEY_PREFIX + f.name}' (not a legged_rl export?)"
                )
        if version < 5:
            values = {**older_defaults(values), **values}
        values["version"] = CONTRACT_VERSION
        contract = cls(**values)
        contract.validate()
        return contract

    def validate(self) -> None:
        """Every field's type, length and value range (docs/contract.md, "Value rules"): a file is
        data from anyone, so a bad value is one ContractError naming its field, never a traceback,
        a hang or a NaN in a report. The fields every policy has are checked here; the command's
        params and the kind's own fields by the kind's schema (another kind's fields must be {})."""
        if self.version != CONTRACT_VERSION:
            raise ContractError(
                f"contract version {self.version}; a Contract is always version {CONTRACT_VERSION} "
                "(Contract.from_metadata upgrades older files)"
            )
        for name in ("task", "robot", "default_model", "target_model", "integrator"):
            require(isinstance(getattr(self, name), str), name, getattr(self, name), "a string")
        validate_names("joint_names", self.joint_names)
        n = self.num_actions
        for name, rule in PER_JOINT_RULES.items():
            validate_numbers(name, getattr(self, name), n, rule)
        validate_dt(self.control_dt_s, self.sim_dt_s)
        validate_held_joints(self.held_joints)
        validate_terms("observation", self.observation, with_clip=True)
        history = self.history_length
        require(
            is_int(history) and 1 <= history <= MAX_HISTORY_LENGTH,
            "history_length",
            history,
            f"a whole number in [1, {MAX_HISTORY_LENGTH}]",
        )
        validate_terms("estimates", self.estimates, with_clip=False)
        for name in ("init_base_height_m", "min_base_height_m", "max_tilt_rad"):
            require(is_number(getattr(self, name)), name, getattr(self, name), "a finite number")
        require(
            is_number(self.gait_period_s) and self.gait_period_s > 0,
            "gait_period_s",
            self.gait_period_s,
            "a finite number > 0",
        )
        validate_privileged(self.privileged)
        validate_height_map(self.height_map, [t["name"] for t in self.observation])
        validate_recurrent_state(self.recurrent_state)
        validate_diagnostics(self.diagnostics, self.height_map, self.recurrent_state)
        schema = validate_command(self.command)
        if self.held_joints_mode not in (*HELD_JOINTS_MODES, ""):
            raise ContractError(
                f"contract 'held_joints_mode' is {self.held_joints_mode!r};"
                f" it must be one of {HELD_JOINTS_MODES}"
            )
        validate_latency(self.action_latency_steps)
        validate_reset(self.reset)
        for name, owner in field_owners().items():  # another kind's field stays empty
            if owner != schema.name and getattr(self, name) != {}:
                raise ContractError(
                    f"contract '{name}' is for {owner} policies; a {schema.name} policy's must be {{}}"
                )
        schema.check(self)


def validate_command(block: object) -> KindSchema:
    """The `command` block's shape, then its params by the kind's own validator; the kind's schema."""
    if not isinstance(block, dict) or set(block) != {"kind", "params"}:
        raise ContractError(f"contract 'command' is {block!r}; it must be {{'kind': str, 'params': dict}}")
    kind, params = block["kind"], block["params"]
    if not isinstance(kind, str) or not isinstance(params, dict):
        raise ContractError(f"contract 'command' is {block!r}; it must be {{'kind': str, 'params': dict}}")
    schema = kind_schema(kind)
    schema.validate_params(params)
    return schema


def validate_held_joints(held: object) -> None:
    """{names, target_pos, kp, kd, torque_limit}: equally long, with the policy joints' rules."""
    keys = ("names", "target_pos", "kp", "kd", "torque_limit")
    if not (isinstance(held, dict) and set(held) == set(keys) and isinstance(held["names"], list)):
        raise ContractError(f"contract 'held_joints' needs equally long lists {keys}")
    validate_names("held_joints.names", held["names"])
    rules = {"target_pos": FINITE, "kp": NON_NEGATIVE, "kd": NON_NEGATIVE, "torque_limit": POSITIVE}
    for key, rule in rules.items():
        validate_numbers(f"held_joints.{key}", held[key], len(held["names"]), rule)


def validate_privileged(block: object) -> None:
    """{} or a teacher's {foot_bodies, contact_threshold_n, height_scan_points: [[x, y]...],
    height_scan_offset_m}."""
    if block == {}:
        return
    keys = ("foot_bodies", "contact_threshold_n", "height_scan_points", "height_scan_offset_m")
    if not isinstance(block, dict) or set(block) != set(keys):
        raise ContractError(f"contract 'privileged' is {short(block)}; it must be {{}} or have {keys}")
    validate_names("privileged.foot_bodies", block["foot_bodies"])
    for key in ("contact_threshold_n", "height_scan_offset_m"):
        require(is_number(block[key]), f"privileged.{key}", block[key], "a finite number")
    points = block["height_scan_points"]
    shape = matrix_shape(points)
    require(
        points == [] or (shape is not None and shape[1] == 2),
        "privileged.height_scan_points",
        points,
        "a list of [x, y] finite numbers",
    )


def validate_height_map(block: object, observed: list[str]) -> None:
    """{} (no map term observed) or HEIGHT_MAP_KEYS: H x W points [x, y], ray lengths > 0."""
    reads = sorted({"height_map", "height_map_mask"} & set(observed))
    if block == {}:
        if reads:
            raise ContractError(f"contract observes {reads} but has no 'height_map' block")
        return
    if not isinstance(block, dict) or set(block) != set(HEIGHT_MAP_KEYS):
        raise ContractError(
            f"contract 'height_map' is {short(block)}; it must be {{}} or have {HEIGHT_MAP_KEYS}"
        )
    size = block["shape"]
    require(
        isinstance(size, list) and len(size) == 2 and all(is_int(v) and v >= 1 for v in size),
        "height_map.shape",
        size,
        "[H, W] whole numbers >= 1",
    )
    points = block["points"]
    require(
        matrix_shape(points) == (size[0] * size[1], 2),
        "height_map.points",
        points,
        f"{size[0] * size[1]} [x, y] finite numbers (H x W)",
    )
    for key in ("offset_m", "fill_m"):
        require(is_number(block[key]), f"height_map.{key}", block[key], "a finite number")
    for key in ("ray_start_m", "max_range_m"):
        require(is_number(block[key]) and block[key] > 0, f"height_map.{key}", block[key], "a number > 0")


def validate_recurrent_state(block: object) -> None:
    """{} or RECURRENT_STATE_KEYS: two distinct tensor names other than the observation's and the
    outputs' own, and a state width in [1, MAX_STATE_SIZE]."""
    if block == {}:
        return
    if not isinstance(block, dict) or set(block) != set(RECURRENT_STATE_KEYS):
        raise ContractError(
            f"contract 'recurrent_state' is {short(block)}; it must be {{}} or have {RECURRENT_STATE_KEYS}"
        )
    reserved = ("obs", "z", "actions", "estimate")
    for key in ("input", "output"):
        name = block[key]
        require(
            isinstance(name, str) and name != "" and name not in reserved,
            f"recurrent_state.{key}",
            name,
            f"a tensor name other than {reserved}",
        )
    require(
        block["input"] != block["output"], "recurrent_state.output", block["output"], "not the input's name"
    )
    size = block["size"]
    require(
        is_int(size) and 1 <= size <= MAX_STATE_SIZE,
        "recurrent_state.size",
        size,
        f"a whole number in [1, {MAX_STATE_SIZE}]",
    )


def validate_diagnostics(block: object, height_map: dict, state: dict) -> None:
    """{} or {kind in DIAGNOSTIC_KINDS: a tensor name no other input or output has}; `map_attention`
    needs the map it weighs."""
    if block == {}:
        return
    if not isinstance(block, dict) or not block or not set(block) <= set(DIAGNOSTIC_KINDS):
        raise ContractError(
            f"contract 'diagnostics' is {short(block)}; it must be {{}} or map some of {DIAGNOSTIC_KINDS}"
            " to output names"
        )
    taken = {"obs", "z", "actions", "estimate", *(state.get(k) for k in ("input", "output") if state)}
    names = list(block.values())
    for kind, name in block.items():
        require(
            isinstance(name, str) and name != "" and name not in taken and names.count(name) == 1,
            f"diagnostics.{kind}",
            name,
            f"a tensor name of its own (not one of {sorted(n for n in taken if n)})",
        )
    if "map_attention" in block and not height_map:
        raise ContractError("contract 'diagnostics' has map_attention but no 'height_map' for it to weigh")


def validate_reset(block: object) -> None:
    """{} or exactly RESET_KEYS: a [lo, hi] yaw range and two noise half-widths >= 0."""
    if block == {}:
        return
    if not isinstance(block, dict) or set(block) != set(RESET_KEYS):
        raise ContractError(f"contract 'reset' is {block!r}; it must be {{}} or have exactly {RESET_KEYS}")
    if not is_range(block["base_yaw_rad"]):
        raise ContractError(
            f"contract 'reset.base_yaw_rad' is {block['base_yaw_rad']!r}; it must be [lo, hi]"
        )
    for key in ("joint_pos_noise_rad", "base_vel_noise"):
        if not (is_number(block[key]) and block[key] >= 0):
            raise ContractError(f"contract 'reset.{key}' is {block[key]!r}; it must be a number >= 0")


def validate_latency(steps: object) -> None:
    """None (not recorded) or [lo, hi] whole control steps with 0 <= lo <= hi."""
    if steps is None:
        return
    ok = isinstance(steps, list) and len(steps) == 2 and all(map(is_int, steps)) and 0 <= steps[0] <= steps[1]
    if not ok:
        raise ContractError(
            f"contract 'action_latency_steps' is {steps!r}; it must be [lo, hi] steps, 0 <= lo <= hi"
        )


def older_defaults(values: dict) -> dict:
    """The v5 fields of a file written before v5, as those exports actually trained: held-joint
    mode and latency were not recorded; a velocity policy reset with the then-fixed noise."""
    command = values.get("command")
    velocity = isinstance(command, dict) and command.get("kind") == "velocity"
    return {"reset": dict(OLDER_VELOCITY_RESET) if velocity else {}}


def _load(meta: dict[str, str], name: str):
    key = KEY_PREFIX + name
    if key not in meta:
        raise ContractError(f"policy metadata lacks '{key}' (not a legged_rl export?)")
    try:
        return json.loads(meta[key], parse_constant=_no_constant)
    except json.JSONDecodeError as err:
        raise ContractError(f"policy metadata '{key}' is not valid JSON") from err
    except ValueError as err:  # NaN or Infinity: Python's json reads them, JSON has no such numbers
        raise ContractError(f"policy metadata '{key}' holds {err}; every number must be finite") from None


def _no_constant(name: str):
    raise ValueError(name)
