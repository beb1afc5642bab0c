"""The policy metadata contract: what an exported ONNX file promises about its inputs and outputs.

Each field is stored as one ONNX `metadata_props` entry whose value is JSON. Plain Python and
numpy only: deployments and the evaluator read it without torch. `docs/contract.md` describes
every field (type, units, frame, since which version).
"""

from __future__ import annotations

import json
import math
from dataclasses import MISSING, asdict, dataclass, field, fields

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
OPTIONAL_FIELDS = ("backward", "prompts")
"""Fields added to v5 later (with the FB export and its `prompt` command kind): written by every
export since, read as {} where absent (earlier v5 files); readers that predate them ignore the keys
and refuse the `prompt` kind as unknown."""
PROMPT_KINDS = ("reward", "goal", "motion")
"""What a prompt's z was computed from: a reward function over buffer states, a goal state, or a
motion clip (one z per control step, with the clip as `reference`)."""
MOTION_REFERENCE_KEYS = ("fps", "joint_pos", "root_pos", "root_quat")
"""A motion prompt's reference at the control rate: joint positions in the contract's joint order,
root position and orientation (w x y z) in the world, one row per z row."""
HAND_SITE_KEYS = ("name", "body", "offset")
"""A `backward.hand_sites` entry: a site of the training model by its parent body and its position
in that body's frame, so any model of the robot with that body can place it."""
HELD_JOINTS_MODES = ("welded", "servoed")
"""How training held the `held_joints`: welded at `target_pos` (no dofs), or servoed there by PD."""
VELOCITY_AXES = ("lin_vel_x", "lin_vel_y", "ang_vel_yaw")
RESET_KEYS = ("base_yaw_rad", "joint_pos_noise_rad", "base_vel_noise")
OLDER_VELOCITY_RESET = {
    "base_yaw_rad": [-math.pi, math.pi],
    "joint_pos_noise_rad": 0.1,
    "base_vel_noise": 0.1,
}
"""What every velocity export before v5 trained with: `TaskConfig`'s reset defaults, which no
shipped task config overrode, and a heading drawn over the full circle."""
SUCCESS_PROTOCOL = {
    "episodes": 10,
    "duration_s": 20.0,
    "max_lin_vel_rmse_mps": 0.2,
    "max_yaw_rate_rmse_radps": 0.3,
}
"""The sim2sim success protocol's fixed numbers; the command ranges come from the task."""
SUCCESS_KEYS = ("episodes", "duration_s", "command_ranges", "max_lin_vel_rmse_mps", "max_yaw_rate_rmse_radps")


class ContractError(ValueError):
    """An ONNX policy whose metadata is missing, malformed, or does not fit the model."""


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
        a hang or a NaN in a report."""
        if self.version != CONTRACT_VERSION:
            raise ContractError(
                f"contract version {self.version}; a Contract is always version {CONTRACT_VERSION} "
                "(Contract.from_metadata upgrades older files)"
            )
        for name in ("task", "robot", "default_model", "target_model", "integrator"):
            _require(isinstance(getattr(self, name), str), name, getattr(self, name), "a string")
        validate_names("joint_names", self.joint_names)
        n = self.num_actions
        for name, rule in PER_JOINT_RULES.items():
            validate_numbers(name, getattr(self, name), n, rule)
        validate_dt(self.control_dt_s, self.sim_dt_s)
        validate_held_joints(self.held_joints)
        validate_terms("observation", self.observation, with_clip=True)
        history = self.history_length
        _require(
            is_int(history) and 1 <= history <= MAX_HISTORY_LENGTH,
            "history_length",
            history,
            f"a whole number in [1, {MAX_HISTORY_LENGTH}]",
        )
        validate_terms("estimates", self.estimates, with_clip=False)
        for name in ("init_base_height_m", "min_base_height_m", "max_tilt_rad"):
            _require(is_number(getattr(self, name)), name, getattr(self, name), "a finite number")
        _require(
            is_number(self.gait_period_s) and self.gait_period_s > 0,
            "gait_period_s",
            self.gait_period_s,
            "a finite number > 0",
        )
        validate_privileged(self.privileged)
        validate_command(self.command)
        if self.command_kind == "motion":  # its reference's joints are the policy's, in order
            width = len(self.command_params["reference"]["joint_pos"][0])
            _require(width == n, "command.params.reference.joint_pos", f"{width} columns", f"{n} columns")
        if self.held_joints_mode not in (*HELD_JOINTS_MODES, ""):
            raise ContractError(
                f"contract 'held_joints_mode' is {self.held_joints_mode!r};"
                f" it must be one of {HELD_JOINTS_MODES}"
            )
        validate_latency(self.action_latency_steps)
        validate_reset(self.reset)
        validate_success(self.success, self.command_kind)
        validate_backward(self.backward, self.command_kind)
        validate_prompts(self.prompts, self.command_kind, self.backward)
        for name, prompt in self.prompts.items():
            if prompt["kind"] == "motion":
                where = f"contract prompt '{name}'"
                validate_motion_reference(prompt["reference"], len(prompt["z"]), where, self)


FINITE = (lambda x: True, "finite numbers")
NON_NEGATIVE = (lambda x: x >= 0, "finite numbers >= 0")
POSITIVE = (lambda x: x > 0, "finite numbers > 0")
PER_JOINT_RULES = {
    "default_joint_pos": FINITE,
    "action_scale": FINITE,
    "kp": NON_NEGATIVE,  # a negative gain pushes the joint away from its target
    "kd": NON_NEGATIVE,
    "torque_limit": POSITIVE,  # the actuator's force range is [-limit, limit]
}
"""The per-joint lists and what each entry must be."""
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
    _require(
        is_number(control_dt_s) and control_dt_s >= MIN_CONTROL_DT_S,
        "control_dt_s",
        control_dt_s,
        f"a finite number >= {MIN_CONTROL_DT_S:g} s",
    )
    _require(is_number(sim_dt_s) and sim_dt_s > 0, "sim_dt_s", sim_dt_s, "a finite number > 0 s")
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
    _require(ok and len(set(names)) == len(names), where, names, "a list of distinct names")


def validate_numbers(where: str, values: object, length: int, rule: tuple = FINITE) -> None:
    """`length` numbers, each passing `rule` (FINITE, NON_NEGATIVE or POSITIVE)."""
    if not isinstance(values, list) or len(values) != length:
        count = len(values) if isinstance(values, list) else "no list of"
        raise ContractError(f"contract '{where}' has {count} entries for {length} joints")
    test, text = rule
    bad = [x for x in values if not (is_number(x) and test(x))]
    if bad:
        raise ContractError(f"contract '{where}' holds {_short(bad[0])}; its entries must be {text}")


def validate_held_joints(held: object) -> None:
    """{names, target_pos, kp, kd, torque_limit}: equally long, with the policy joints' rules."""
    keys = ("names", "target_pos", "kp", "kd", "torque_limit")
    if not (isinstance(held, dict) and set(held) == set(keys) and isinstance(held["names"], list)):
        raise ContractError(f"contract 'held_joints' needs equally long lists {keys}")
    validate_names("held_joints.names", held["names"])
    rules = {"target_pos": FINITE, "kp": NON_NEGATIVE, "kd": NON_NEGATIVE, "torque_limit": POSITIVE}
    for key, rule in rules.items():
        validate_numbers(f"held_joints.{key}", held[key], len(held["names"]), rule)


def validate_terms(where: str, terms: object, with_clip: bool) -> None:
    """Observation-style terms {name, size, scale[, clip]}: a name, a whole size >= 1, a finite
    non-zero scale (the evaluator divides estimates and B's features by it) and a finite clip > 0."""
    keys = {"name", "size", "scale", "clip"} if with_clip else {"name", "size", "scale"}
    if not isinstance(terms, list):
        raise ContractError(f"contract '{where}' is {_short(terms)}; it must be a list of terms")
    for term in terms:
        if not (isinstance(term, dict) and keys <= set(term)):
            raise ContractError(f"{where} term {_short(term)} lacks {'/'.join(sorted(keys))}")
        ok = isinstance(term["name"], str) and is_int(term["size"]) and term["size"] >= 1
        ok = ok and is_number(term["scale"]) and term["scale"] != 0
        if with_clip:
            ok = ok and is_number(term["clip"]) and term["clip"] > 0
        if not ok:
            raise ContractError(
                f"{where} term {_short(term)}: name a string, size a whole number >= 1, scale a finite"
                " non-zero number" + (", clip a finite number > 0" if with_clip else "")
            )


def validate_privileged(block: object) -> None:
    """{} or a teacher's {foot_bodies, contact_threshold_n, height_scan_points: [[x, y]...],
    height_scan_offset_m}."""
    if block == {}:
        return
    keys = ("foot_bodies", "contact_threshold_n", "height_scan_points", "height_scan_offset_m")
    if not isinstance(block, dict) or set(block) != set(keys):
        raise ContractError(f"contract 'privileged' is {_short(block)}; it must be {{}} or have {keys}")
    validate_names("privileged.foot_bodies", block["foot_bodies"])
    for key in ("contact_threshold_n", "height_scan_offset_m"):
        _require(is_number(block[key]), f"privileged.{key}", block[key], "a finite number")
    points = block["height_scan_points"]
    shape = _matrix_shape(points)
    _require(
        points == [] or (shape is not None and shape[1] == 2),
        "privileged.height_scan_points",
        points,
        "a list of [x, y] finite numbers",
    )


def older_defaults(values: dict) -> dict:
    """The v5 fields of a file written before v5, as those exports actually trained: held-joint
    mode and latency were not recorded; a velocity policy reset with the then-fixed noise."""
    command = values.get("command")
    velocity = isinstance(command, dict) and command.get("kind") == "velocity"
    return {"reset": dict(OLDER_VELOCITY_RESET) if velocity else {}}


def velocity_command_block(
    ranges: dict[str, list[float]], resample_s: float, standing_fraction: float
) -> dict:
    """The v4 `command` block of a velocity policy, from the v2/v3 fields (or a task's config)."""
    if not isinstance(ranges, dict):
        raise ContractError(f"contract 'command_ranges' is {ranges!r}; it must map axis -> [lo, hi]")
    return {
        "kind": "velocity",
        "params": {**ranges, "resample_s": resample_s, "standing_fraction": standing_fraction},
    }


def success_block(command_ranges: dict[str, list[float]]) -> dict:
    """The `success` block of a velocity policy judged on `command_ranges`."""
    values = {
        **SUCCESS_PROTOCOL,
        "command_ranges": {a: [float(x) for x in command_ranges[a]] for a in VELOCITY_AXES},
    }
    return {key: values[key] for key in SUCCESS_KEYS}


def validate_success(block: object, command_kind: str) -> None:
    """{} or, for a velocity policy, exactly SUCCESS_KEYS with positive numbers and [lo, hi] ranges."""
    if block == {}:
        return
    if command_kind != "velocity":
        raise ContractError(
            f"contract 'success' is for velocity policies; a {command_kind} policy's must be {{}}"
        )
    if not isinstance(block, dict) or set(block) != set(SUCCESS_KEYS):
        raise ContractError(
            f"contract 'success' is {block!r}; it must be {{}} or have exactly {SUCCESS_KEYS}"
        )
    episodes, duration = block["episodes"], block["duration_s"]
    _require(
        is_int(episodes) and 1 <= episodes <= MAX_EPISODES,
        "success.episodes",
        episodes,
        f"an integer in [1, {MAX_EPISODES}]",
    )
    _require(
        is_number(duration) and 0 < duration <= MAX_DURATION_S,
        "success.duration_s",
        duration,
        f"a number in (0, {MAX_DURATION_S:g}] s",
    )
    for key in ("max_lin_vel_rmse_mps", "max_yaw_rate_rmse_radps"):
        if not (is_number(block[key]) and block[key] > 0):
            raise ContractError(f"contract 'success.{key}' is {block[key]!r}; it must be a number > 0")
    ranges = block["command_ranges"]
    if not isinstance(ranges, dict) or set(ranges) != set(VELOCITY_AXES):
        raise ContractError(
            f"contract 'success.command_ranges' is {ranges!r}; it must map {VELOCITY_AXES} to [lo, hi]"
        )
    for axis in VELOCITY_AXES:
        if not is_range(ranges[axis]):
            raise ContractError(
                f"contract 'success.command_ranges.{axis}' is {ranges[axis]!r};"
                " it must be [lo, hi] with lo <= hi"
            )


def validate_backward(block: object, command_kind: str) -> None:
    """{} (no B), or for a `prompt` policy {file, observation} and, where a term reads them, the
    hand sites."""
    if block == {}:
        return
    if command_kind != "prompt":
        raise ContractError(
            f"contract 'backward' is for prompt policies; a {command_kind} policy's must be {{}}"
        )
    if not isinstance(block, dict) or not {"file", "observation"} <= set(block) <= BACKWARD_KEYS:
        raise ContractError(
            f"contract 'backward' is {block!r}; it must be {{}} or have file, observation (and hand_sites)"
        )
    name = block["file"]
    # A name beside the policy, nothing else: a path would let a shared file point the evaluator
    # at any file on the machine.
    bare = isinstance(name, str) and name not in ("", ".", "..") and not set(name) & set("/\\\0")
    if not bare:
        raise ContractError(
            f"contract 'backward.file' is {_short(name)}; it must be the bare name of an ONNX file"
            " beside the policy (no folder, not absolute)"
        )
    terms = block["observation"]
    if not isinstance(terms, list) or not terms:
        raise ContractError("contract 'backward.observation' must list B's input terms")
    validate_terms("backward observation", terms, with_clip=True)
    sites = block.get("hand_sites", [])
    validate_hand_sites(sites)
    for term in terms:
        if term["name"] == "hand_height" and term["size"] != len(sites):
            raise ContractError(
                f"backward term 'hand_height' has size {term['size']}; it needs one"
                f" 'backward.hand_sites' entry per hand (there are {len(sites)})"
            )


BACKWARD_KEYS = {"file", "observation", "hand_sites"}


def validate_hand_sites(sites: object) -> None:
    """A list of {name, body, offset: [x, y, z] m}, names distinct."""
    if not isinstance(sites, list):
        raise ContractError(f"contract 'backward.hand_sites' is {sites!r}; it must be a list")
    for site in sites:
        ok = isinstance(site, dict) and set(site) == set(HAND_SITE_KEYS)
        ok = ok and all(isinstance(site[k], str) and site[k] for k in ("name", "body"))
        ok = ok and isinstance(site["offset"], list) and len(site["offset"]) == 3
        if not ok or not all(map(is_number, site["offset"])):
            raise ContractError(
                f"contract hand site {site!r} must be {{name: str, body: str, offset: [x, y, z]}}"
            )
    names = [site["name"] for site in sites]
    if len(set(names)) != len(names):
        raise ContractError(f"contract 'backward.hand_sites' names a site twice: {names}")


def validate_prompts(prompts: object, command_kind: str, backward: dict) -> None:
    """{}, or for a `prompt` policy with a `backward` block (its terms are what prompts are scored
    on) each prompt's kind, z (all of one width; a motion prompt's one row per step) and source, and
    a reward prompt's reward function and parameters (a motion prompt's reference: see `validate`)."""
    if not isinstance(prompts, dict):
        raise ContractError(f"contract 'prompts' is {prompts!r}; it must map name -> prompt")
    if prompts and not backward:
        raise ContractError("contract 'prompts' needs a 'backward' block (B's file and terms)")
    if prompts and command_kind != "prompt":
        raise ContractError(
            f"contract 'prompts' is for prompt policies; a {command_kind} policy's must be {{}}"
        )
    lengths = set()
    for name, prompt in prompts.items():
        where = f"contract prompt '{name}'"
        if not isinstance(prompt, dict):
            raise ContractError(f"{where} is {prompt!r}; it must be a dict")
        extra = {"reward": {"reward"}, "motion": {"reference"}}.get(prompt.get("kind"), set())
        keys = {"kind", "z", "source"} | extra
        if set(prompt) != keys:
            raise ContractError(f"{where} must have exactly {sorted(keys)} (kind one of {PROMPT_KINDS})")
        if prompt["kind"] not in PROMPT_KINDS:
            raise ContractError(f"{where}: kind {prompt['kind']!r} is not one of {PROMPT_KINDS}")
        lengths.add(validate_prompt_z(prompt["kind"], prompt["z"], where))
        if not isinstance(prompt["source"], dict):
            raise ContractError(f"{where}: source must be a dict")
        if prompt["kind"] == "reward":
            reward = prompt["reward"]
            ok = isinstance(reward, dict) and set(reward) == {"function", "params"}
            ok = ok and isinstance(reward["function"], str) and isinstance(reward["params"], dict)
            if not ok or not all(map(is_number, reward["params"].values())):
                raise ContractError(f"{where}: reward must be {{function: str, params: {{name: number}}}}")
    if len(lengths) > 1:
        raise ContractError(f"contract prompts' z's differ in length: {sorted(lengths)}")


def validate_prompt_z(kind: str, z: object, where: str) -> int:
    """A prompt's z width d: a non-empty list of finite numbers, or for a motion prompt a non-empty
    list of such rows of one length (the z of each control step)."""
    if kind != "motion":
        if not (isinstance(z, list) and z and all(map(is_number, z))):
            raise ContractError(f"{where}: z must be a non-empty list of finite numbers")
        return len(z)
    shape = _matrix_shape(z)
    if shape is None:
        raise ContractError(f"{where}: a motion prompt's z must be T >= 1 rows of d finite numbers")
    return shape[1]


def z_width(prompt: dict) -> int:
    """The width d of a (validated) prompt's z."""
    return len(prompt["z"][0]) if prompt["kind"] == "motion" else len(prompt["z"])


def validate_motion_reference(
    reference: object, steps: int, where: str, contract: Contract | None = None
) -> None:
    """A motion prompt's reference: exactly MOTION_REFERENCE_KEYS, fps > 0, and `steps` rows (one per
    z row) of joint_pos, root_pos (3) and unit root_quat (4); given the contract, fps its control
    rate and joint_pos one column per joint."""
    if not isinstance(reference, dict) or set(reference) != set(MOTION_REFERENCE_KEYS):
        raise ContractError(f"{where}: reference must have exactly {', '.join(MOTION_REFERENCE_KEYS)}")
    fps = reference["fps"]
    if not (is_number(fps) and fps > 0):
        raise ContractError(f"{where}: reference.fps is {fps!r}; it must be a number > 0")
    if contract is not None and abs(fps * contract.control_dt_s - 1.0) > 1e-6:
        raise ContractError(
            f"{where}: reference at {fps:g} fps; it must be at the policy's {1 / contract.control_dt_s:g} Hz"
        )
    joints = contract.num_actions if contract is not None else None
    for key, width in (("joint_pos", joints), ("root_pos", 3), ("root_quat", 4)):
        shape = _matrix_shape(reference[key])
        if shape is None or shape[0] != steps or (width is not None and shape[1] != width):
            cols = width if width is not None else "J"
            raise ContractError(
                f"{where}: reference.{key} must be {steps} rows (one per z row) of {cols} finite numbers"
            )
    norms = [math.sqrt(sum(x * x for x in q)) for q in reference["root_quat"]]
    if any(abs(n - 1.0) > 1e-3 for n in norms):
        raise ContractError(f"{where}: reference.root_quat rows must be unit quaternions (w x y z)")


def _matrix_shape(x: object) -> tuple[int, int] | None:
    """(rows, cols) of a non-empty list of equally long non-empty lists of finite numbers, else None."""
    if not (isinstance(x, list) and x and all(isinstance(row, list) and row for row in x)):
        return None
    if len({len(row) for row in x}) != 1 or not all(is_number(v) for row in x for v in row):
        return None
    return len(x), len(x[0])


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


def is_number(x: object) -> bool:
    """A finite int or float (not a bool, not a string, not NaN or infinite)."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def is_int(x: object) -> bool:
    """An int, not a bool (JSON's 1e6 is a float: not a whole number here)."""
    return isinstance(x, int) and not isinstance(x, bool)


def _short(value: object, limit: int = 60) -> str:
    """`value`'s repr cut to one short line (a crafted value may be megabytes)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _require(ok: bool, name: str, value: object, rule: str) -> None:
    if not ok:
        raise ContractError(f"contract '{name}' is {_short(value)}; it must be {rule}")


def is_range(r: object) -> bool:
    """[lo, hi] of finite numbers with lo <= hi."""
    return isinstance(r, list) and len(r) == 2 and all(map(is_number, r)) and r[0] <= r[1]


def validate_command(block: object) -> None:
    """The `command` block's shape, then its params by the kind's own validator."""
    if not isinstance(block, dict) or set(block) != {"kind", "params"}:
        raise ContractError(f"contract 'command' is {block!r}; it must be {{'kind': str, 'params': dict}}")
    kind, params = block["kind"], block["params"]
    if not isinstance(kind, str) or not isinstance(params, dict):
        raise ContractError(f"contract 'command' is {block!r}; it must be {{'kind': str, 'params': dict}}")
    # Imported here: the registry's built-in kinds import this module (for ContractError).
    from legged_rl.eval.kinds import command_kind

    command_kind(kind).validate(params)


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
