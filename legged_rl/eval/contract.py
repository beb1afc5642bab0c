"""The policy metadata contract: what an exported ONNX file promises about its inputs and outputs.

Each field is stored as one ONNX `metadata_props` entry whose value is JSON. Plain Python and
numpy only: deployments and the evaluator read it without torch.
"""

from __future__ import annotations

import json
from dataclasses import MISSING, asdict, dataclass, field, fields

CONTRACT_VERSION = 3
READABLE_VERSIONS = (2, 3)
"""v2 files lack `estimates`; it defaults to none."""
KEY_PREFIX = "legged_rl."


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
    command_ranges: dict[str, list[float]]
    command_resample_s: float
    standing_fraction: float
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

    @property
    def obs_dim(self) -> int:
        return sum(int(t["size"]) for t in self.observation) * self.history_length

    @property
    def num_actions(self) -> int:
        return len(self.joint_names)

    @property
    def decimation(self) -> int:
        return int(round(self.control_dt_s / self.sim_dt_s))

    def to_metadata(self) -> dict[str, str]:
        return {KEY_PREFIX + k: json.dumps(v) for k, v in asdict(self).items()}

    @classmethod
    def from_metadata(cls, meta: dict[str, str]) -> Contract:
        values = {}
        for f in fields(cls):
            key = KEY_PREFIX + f.name
            if key not in meta:
                if f.default is not MISSING or f.default_factory is not MISSING:
                    continue  # a field added after v2
                raise ContractError(f"policy metadata lacks '{key}' (not a legged_rl export?)")
            try:
                values[f.name] = json.loads(meta[key])
            except json.JSONDecodeError as err:
                raise ContractError(f"policy metadata '{key}' is not valid JSON") from err
        contract = cls(**values)
        contract.validate()
        return contract

    def validate(self) -> None:
        if self.version not in READABLE_VERSIONS:
            raise ContractError(f"contract version {self.version}; this evaluator reads {READABLE_VERSIONS}")
        n = self.num_actions
        for name in ("default_joint_pos", "action_scale", "kp", "kd", "torque_limit"):
            if len(getattr(self, name)) != n:
                raise ContractError(
                    f"contract '{name}' has {len(getattr(self, name))} entries for {n} joints"
                )
        if self.decimation < 1 or abs(self.decimation * self.sim_dt_s - self.control_dt_s) > 1e-9:
            raise ContractError("contract control_dt_s is not a whole multiple of sim_dt_s")
        held = self.held_joints
        keys = ("names", "target_pos", "kp", "kd", "torque_limit")
        if set(held) != set(keys) or len({len(held[k]) for k in keys}) != 1:
            raise ContractError(f"contract 'held_joints' needs equally long lists {keys}")
        for term in self.observation:
            if not {"name", "size", "scale", "clip"} <= set(term):
                raise ContractError(f"observation term {term} lacks name/size/scale/clip")
        if self.history_length < 1:
            raise ContractError(f"contract history_length is {self.history_length}; it must be at least 1")
        for term in self.estimates:
            if not {"name", "size", "scale"} <= set(term):
                raise ContractError(f"estimate term {term} lacks name/size/scale")

    @property
    def estimate_dim(self) -> int:
        return sum(int(t["size"]) for t in self.estimates)
