"""Typed configuration: every knob a user can set, with its default and a one-line docstring.

Hydra composes `configs/` over these dataclasses (registered as `train_schema`), so a wrong type
(`num_envs=abc`) or an unknown key is rejected before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, ClassVar

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from legged_rl.terrain.config import TerrainConfig

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO_ROOT / "configs"


@dataclass
class ObsTerm:
    """One observation term: a named function, then `clip(value * scale, -clip, clip)`."""

    name: str = MISSING
    scale: float = 1.0
    clip: float = 100.0
    noise: float = 0.0
    """Half-width of uniform noise added to the raw value in training (in a group with `noise` on)."""


@dataclass
class ObsGroup:
    """One observation group: its terms' values, each `clip(value * scale, -clip, clip)`, side by side.

    The env builds every group of `task.observations` the same way; rsl-rl reads them by name
    (`policy`, `critic`, ...), the exporter and the evaluator read the `policy` group."""

    terms: list[ObsTerm] = field(default_factory=list)
    """The group's terms, side by side in this order (any registered term; `policy`: deployable ones)."""
    noise: bool = False
    """Add each term's `noise` in training (what a deployed policy reads); off: noise-free values."""
    history_length: int = 1
    """Above 1, the env also yields `<name>_history`: the group's last H frames, oldest first,
    (N, H * width), or (N, H * C, height, width) for a 2-D group (frames stacked as channels); its
    newest frame is this step's, noise and all. A new episode's history starts filled with its first
    frame."""
    shape: list[int] = field(default_factory=list)
    """Empty: a flat (N, width) group. [C, H, W]: a 2-D group (N, C, H, W), channels first as
    rsl-rl's CNNModel reads it, each term filling whole channels of H x W cells in order (row by
    row); the default `height_scan` grid is [1, 17, 11]: 17 points forward (x), 11 to the left (y)."""

    def __post_init__(self) -> None:
        if self.history_length < 1:
            raise ValueError(f"an observation group's history_length must be >= 1, not {self.history_length}")
        if self.shape and (len(self.shape) != 3 or min(self.shape) < 1):
            raise ValueError(f"an observation group's shape is [C, H, W], positive, not {list(self.shape)}")


LEGACY_OBSERVATION_FIELDS = {
    "policy_obs": "policy",
    "critic_obs": "critic",
    "estimator_obs": "estimator_target",
    "teacher_obs": "teacher",
    "backward_obs": "backward",
}
"""The observation fields of configs before `observations` (saved runs still have them) -> their group."""


def migrate_observations(task: Any) -> None:
    """Move a task config's old observation fields into `task.observations` and clear them:
    `policy_obs` -> `policy` (noise on), `history_length` -> `policy.history_length`, `critic_obs` ->
    `critic`, `observation_groups.K` -> `K`, `estimator_obs` -> `estimator_target`, `teacher_obs` ->
    `teacher`, `backward_obs` -> `backward` (all but `policy` noise-free). An old field given beside
    the new group (an old-form file over a new-form one) replaces that group's terms, keeping its
    other settings, as a later config file's value would."""
    groups = dict(task.observations)
    moved = {name: getattr(task, key, None) for key, name in LEGACY_OBSERVATION_FIELDS.items()}
    moved |= task.observation_groups
    for name, terms in moved.items():
        if terms:
            old = groups.get(name, ObsGroup(noise=name == "policy"))
            groups[name] = replace(old, terms=list(terms))
    for key in LEGACY_OBSERVATION_FIELDS:
        if hasattr(task, key):
            setattr(task, key, [])
    task.observation_groups = {}
    if task.history_length != 1:
        if "policy" not in groups:
            raise ValueError("task.history_length is the policy group's: the task has no policy group")
        groups["policy"] = replace(groups["policy"], history_length=task.history_length)
        task.history_length = 1
    task.observations = groups


@dataclass
class CommandConfig:
    """Velocity command generator (body frame: forward, left, yaw rate)."""

    lin_vel_x: list[float] = field(default_factory=lambda: [-0.5, 1.0])
    lin_vel_y: list[float] = field(default_factory=lambda: [-0.3, 0.3])
    ang_vel_yaw: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    resample_s: float = 5.0
    """Seconds between command resamples within an episode."""
    standing_fraction: float = 0.1
    """Fraction of resamples that command standing still."""


@dataclass
class RobotConfig:
    """A robot: its MJCF, actuated joints in policy order, PD law and fall limits."""

    name: str = MISSING
    mjcf: str = MISSING
    """Training MJCF: a path relative to the repository root, or `pkg://<package>/<file>`."""
    sim2sim_mjcf: str = ""
    """The sim2sim target: another model of the same robot the policy never trained on (may be empty)."""
    joint_names: list[str] = MISSING
    default_joint_pos: list[float] = MISSING
    kp: list[float] = MISSING
    """Position gain per joint, N·m/rad."""
    kd: list[float] = MISSING
    """Damping gain per joint, N·m·s/rad."""
    torque_limit: list[float] = MISSING
    """Torque limit per joint, N·m."""
    action_scale: float = 0.25
    """Joint target = default_joint_pos + action_scale * action (rad)."""
    joint_action_scale: list[float] = field(default_factory=list)
    """One action scale per joint (the armature rule's 0.25·τ_max/kp); when set, replaces action_scale."""
    imu_site: str = "imu"
    foot_sites: list[str] = field(default_factory=list)
    """One site per foot, at the sole: foot position and velocity (height, slip) are read there."""
    foot_bodies: list[str] = field(default_factory=list)
    """The body of each foot, in foot_sites order: a contact sensor on it says the foot is down."""
    undesired_contact_bodies: list[str] = field(default_factory=list)
    """Bodies that should never touch anything (thighs, shanks, torso)."""
    contact_threshold_n: float = 1.0
    """A body is in contact when the normal force on it exceeds this."""
    init_base_height_m: float = MISSING
    sim_dt_s: float = 0.005
    decimation: int = 4
    """Physics substeps per control step."""
    integrator: str = ""
    """Override the MJCF's integrator ("euler", "implicitfast", ...); empty keeps the file's."""
    lock_held_joints: bool = False
    """Weld the actuated joints outside joint_names at their home pose in training (fewer dofs,
    faster physics). The contract still lists them as held, so a sim2sim target holds them by PD."""
    held_joint_kp: float = 0.0
    """PD gain for every held joint, in training (unless locked) and in the contract; 0 keeps the
    scene's own servos. A policy trained with them locked needs them held stiffly."""
    held_joint_kd: float = 0.0
    min_base_height_m: float = MISSING
    """A base below this height counts as a fall."""
    max_tilt_rad: float = 1.0
    """A base tilted further than this from upright counts as a fall."""

    def action_scales(self) -> list[float]:
        """The action scale of each joint, in joint_names order."""
        return list(self.joint_action_scale) or [self.action_scale] * len(self.joint_names)


@dataclass
class RandomizationConfig:
    """Domain randomisation, drawn per env when the env is built (ranges are [low, high])."""

    friction: list[float] = field(default_factory=lambda: [1.0, 1.0])
    """Scale of every geom's sliding friction."""
    added_base_mass_kg: list[float] = field(default_factory=lambda: [0.0, 0.0])
    base_com_offset_m: float = 0.0
    """Half-width of a uniform shift of the base's centre of mass, per axis."""
    kp_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])
    """Motor strength: scale of the policy joints' position gain."""
    kd_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])
    joint_damping_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])
    armature_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])
    action_latency_steps: list[int] = field(default_factory=lambda: [0, 0])
    """Control steps between the policy's action and the motors seeing it, drawn per env at reset."""
    push_interval_s: float = 0.0
    """Seconds between random base-velocity kicks; 0 turns pushes off."""
    push_vel_xy_mps: float = 0.5
    """Half-width of the planar velocity kick."""


@dataclass
class HeightScanConfig:
    """Terrain heights sampled on a yaw-aligned grid around the base (privileged observation)."""

    size_x_m: float = 1.6
    size_y_m: float = 1.0
    resolution_m: float = 0.1
    offset_m: float = 0.5
    """Subtracted from base height minus terrain height, so flat ground at nominal height reads ~0."""


@dataclass
class HeightMapConfig:
    """An egocentric elevation map a deployed robot could have (the deployable `height_map` and
    `height_map_mask` terms, `legged_rl/envs/height_map.py`): the terrain measured by vertical rays
    on a yaw-aligned grid around the base, with the errors a real map has. Its geometry goes into the
    contract (`height_map`), so an evaluator casts the same rays on its own model."""

    size_x_m: float = 1.6
    """Extent of the grid along the heading (H rows of points, `resolution_m` apart)."""
    size_y_m: float = 1.0
    """Extent across the heading (W columns)."""
    resolution_m: float = 0.1
    center_x_m: float = 0.0
    """Where the grid's centre is along the heading from the base: > 0 looks ahead."""
    offset_m: float = 0.0
    """Subtracted from base height minus terrain height, so flat ground at nominal height reads ~0."""
    ray_start_m: float = 0.5
    """Rays start this far above the base and go straight down."""
    max_range_m: float = 2.0
    """A ray that meets nothing within this length leaves its point unknown (mask 0): a deep gap."""
    noise_m: float = 0.0
    """Training: half-width of uniform noise on each known point's height, per step."""
    dropout: float = 0.0
    """Training: probability that a point is unknown at a step (its mask 0, its height `fill_m`)."""
    latency_steps: list[int] = field(default_factory=lambda: [0, 0])
    """Training: [lo, hi] control steps the map lags the robot, drawn per episode."""
    drift_xy_m: float = 0.0
    """Training: half-width of a per-episode horizontal offset of the whole map (a drifting pose
    estimate places the map wrongly under the robot)."""
    drift_z_m: float = 0.0
    """Training: half-width of a per-episode vertical offset of the whole map."""
    fill_m: float = 0.0
    """The height value of an unknown point (read it with the mask)."""

    def __post_init__(self) -> None:
        where = "task.height_map"
        for key in ("size_x_m", "size_y_m", "resolution_m", "ray_start_m", "max_range_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{where}.{key} must be > 0, not {getattr(self, key)}")
        for key in ("noise_m", "drift_xy_m", "drift_z_m"):
            if getattr(self, key) < 0:
                raise ValueError(f"{where}.{key} must be >= 0, not {getattr(self, key)}")
        if min(self.size_x_m, self.size_y_m) < self.resolution_m:
            raise ValueError(
                f"{where}: the grid ({self.size_x_m} x {self.size_y_m} m) is finer than one cell"
            )
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"{where}.dropout must be in [0, 1), not {self.dropout}")
        lo_hi = list(self.latency_steps)
        if len(lo_hi) != 2 or not 0 <= lo_hi[0] <= lo_hi[1]:
            raise ValueError(f"{where}.latency_steps must be [lo, hi] with 0 <= lo <= hi, not {lo_hi}")
        if self.max_range_m <= self.ray_start_m:
            raise ValueError(
                f"{where}.max_range_m ({self.max_range_m}) must exceed ray_start_m ({self.ray_start_m})"
            )


@dataclass
class TaskConfig:
    """What every task family shares: its class, observations, weighted reward terms, episodes and
    randomisation. Each family extends it with its own typed schema (`VelocityTaskConfig`,
    `TrackingTaskConfig`), named first in the task file's defaults list."""

    name: str = MISSING
    description: str = MISSING
    entry_point: str = MISSING
    """`module:Class` of the task, e.g. `tasks.locomotion.velocity:VelocityTask`."""
    family: str = MISSING
    """Which family's schema this is (set by the schema): a saved run's config is read with it."""
    episode_length_s: float = 20.0
    observations: dict[str, ObsGroup] = field(default_factory=dict)
    """Observation groups by name: `policy` (the actor, what is exported; deployable terms only
    unless `privileged_policy`), `critic`, and any other a learner reads: `estimator_target`
    (DreamWaq), `teacher` (distillation), `backward` (FB's B), a discriminator's (AMP: a group with
    history_length 2 gives (s, s') as `<name>_history`), a 2-D height map (`shape: [C, H, W]`)."""
    policy_obs: list[ObsTerm] = field(default_factory=list)
    """Old form of `observations.policy` (saved runs): moved there when the config is typed."""
    critic_obs: list[ObsTerm] = field(default_factory=list)
    """Old form of `observations.critic`: moved there when the config is typed."""
    observation_groups: dict[str, list[ObsTerm]] = field(default_factory=dict)
    """Old form of further `observations` groups (noise-free): moved there when the config is typed."""
    rewards: dict[str, Any] = field(default_factory=dict)
    """Registered reward terms (`legged_rl.terms.registry`; any task may name any of them), each
    `name: weight` or `name: {weight: W, params: {...}}`; the per-step reward is the weighted sum
    times the control dt. Terms with weight 0 are not computed."""
    only_positive_rewards: bool = False
    """Clip each step's summed reward, the `termination` term aside, at 0 (legged_gym's rule): early
    on, when the penalties outweigh the tracking terms, ending an episode at once would otherwise
    score best; the `termination` term is added after the clip, so a fall still costs that."""
    terminations: dict[str, Any] | None = None
    """Registered termination terms (`legged_rl.terms.registry`), each `name: {}` or
    `name: {params: {...}}`: any one that fires ends the episode (time-outs are not terminations).
    None: the family's `default_terminations`. Drop one with `~task.terminations.NAME`."""
    default_terminations: ClassVar[tuple[str, ...]] = ("fall",)
    """The terminations of a config that names none (a run saved before they were config lines)."""
    soft_joint_limit: float = 0.9
    """Default `soft_limit` of `joint_limits`: fraction of each joint's range beyond which the
    penalty starts."""
    gait_period_s: float = 0.8
    """For the gait clock (`gait_phase` observation, `gait_contact` reward): one full stride."""
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    height_scan: HeightScanConfig = field(default_factory=HeightScanConfig)
    height_map: HeightMapConfig = field(default_factory=HeightMapConfig)
    """The deployable elevation map's grid and errors (read only by tasks whose groups use it)."""
    history_length: int = 1
    """Old form of `observations.policy.history_length`: moved there when the config is typed."""
    estimator_obs: list[ObsTerm] = field(default_factory=list)
    """Old form of `observations.estimator_target` (what DreamWaq's estimator learns to predict)."""
    privileged_policy: bool = False
    """A teacher: its policy may read privileged terms. It is distilled into a student, not deployed."""
    teacher_obs: list[ObsTerm] = field(default_factory=list)
    """Old form of `observations.teacher` (a student's teacher's policy terms, filled from the teacher
    run's config when training starts)."""
    reset_joint_noise_rad: float = 0.1
    reset_base_vel_noise: float = 0.1
    max_qvel: float = 1000.0
    """An env whose |qvel| exceeds this (or is not finite) is counted as exploded and reset."""

    def __post_init__(self) -> None:
        migrate_observations(self)

    def group_terms(self, name: str) -> list[ObsTerm]:
        """The terms of observation group `name`, in order ([] when the task has no such group)."""
        group = self.observations.get(name)
        return list(group.terms) if group is not None else []

    def history_length_of(self, name: str = "policy") -> int:
        """Frames of group `name` its `<name>_history` group holds (1: no history group)."""
        group = self.observations.get(name)
        return group.history_length if group is not None else 1


@dataclass
class VelocityTaskConfig(TaskConfig):
    """Velocity locomotion: joystick commands and the knobs of its reward terms."""

    family: str = "velocity"
    commands: CommandConfig = field(default_factory=CommandConfig)
    tracking_sigma: float = 0.25
    """Default `sigma` of `track_lin_vel_xy` and `track_ang_vel_z`: width of their exp kernel,
    (m/s)^2 (a term's `params` override such knobs)."""
    feet_air_time_target_s: float = 0.2
    """Default `target_s` of `feet_air_time`: air time a step should last."""
    base_height_target_m: float = 0.0
    """Default `target_m` of `base_height`: the base's height above the terrain under it."""
    foot_clearance_target_m: float = 0.08
    """Default `target_m` of `feet_clearance`: swing-foot height above the terrain to reach."""
    deviation_joints: list[str] = field(default_factory=list)
    """Default `joints` of `joint_deviation`: those held near the default pose (empty: all policy
    joints)."""
    success_command_ranges: dict[str, list[float]] | None = None
    """Command ranges of the sim2sim success protocol (the exported contract's `success` block),
    {lin_vel_x, lin_vel_y, ang_vel_yaw: [lo, hi]}; None: the training ranges in `commands`."""


@dataclass
class EstimatorConfig:
    """DreamWaq's β-VAE context estimator (Nahrendra et al. 2023) and the weights of its loss."""

    latent_dim: int = 16
    encoder_hidden_dims: list[int] = field(default_factory=lambda: [128, 64])
    decoder_hidden_dims: list[int] = field(default_factory=lambda: [64, 128])
    velocity_loss_weight: float = 1.0
    """λ_v of MSE(v̂, v)."""
    reconstruction_loss_weight: float = 1.0
    """λ_r of MSE(ô_{t+1}, o_{t+1})."""
    kl_weight: float = 0.1
    """β of the KL term; the paper gives none, reimplementations use 0.1 to 10."""
    learning_rate: float = 1.0e-3


@dataclass
class AlgoConfig:
    """Settings of the rsl-rl-lib algorithms: ppo, dreamwaq and distillation."""

    name: str = "ppo"
    """The algorithm (`legged_rl.algorithms`); another algorithm brings its own schema."""
    num_steps_per_env: int = 24
    save_interval: int = 50
    """Iterations between checkpoints."""
    actor_hidden_dims: list[int] = field(default_factory=lambda: [128, 128, 128])
    critic_hidden_dims: list[int] = field(default_factory=lambda: [128, 128, 128])
    activation: str = "elu"
    init_noise_std: float = 1.0
    obs_normalization: bool = True
    learning_rate: float = 1.0e-3
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.01
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    mixed_precision: bool = False
    """The update's forward passes and losses under bfloat16 autocast (rsl-rl-lib's
    `use_mixed_precision`, in PPO and distillation; the rollout stays float32). On a CPU with
    AVX512-BF16 or AMX (AMD Zen 4, Intel Sapphire Rapids) the matrix work runs about twice as fast
    (`python -m legged_rl.bench.precision` measures it and the precision lost); elsewhere it is
    emulated and slower."""
    estimator: EstimatorConfig = field(default_factory=lambda: EstimatorConfig())
    """algo=dreamwaq: the context estimator and its loss."""
    gradient_length: int = 15
    """algo=distillation: per-step batches summed into one student gradient step (rsl-rl's default)."""
    loss_type: str = "mse"
    """algo=distillation: "mse" or "huber" between student and teacher actions."""


@dataclass
class BackendConfig:
    """Physics backend."""

    name: str = "native"
    num_threads: int = 0
    """native: worker threads; 0 uses every core."""
    x64: bool = False
    """mjx: run JAX in float64 (MJX defaults to float32)."""
    num_devices: int = 1
    """mjx: shard the envs over this many JAX devices; 0 uses all."""


@dataclass
class TrainConfig:
    """Top level of `legged-rl train`: the knobs everyone touches, then the config groups."""

    num_envs: int = 512
    max_iterations: int = 150
    seed: int = 1
    run_dir: str = ""
    """Where the run is written; empty means runs/<task>/<timestamp>. A run's saved config leaves it
    empty (the folder holding it is the run); `load_run_config` fills it in."""
    resume: bool = False
    """Continue the run in run_dir from its latest checkpoint."""
    device: str = "cpu"
    progress: bool = True
    """Show a progress bar instead of rsl-rl's per-iteration console block."""
    log_git_diff: bool = False
    """Copy the legged_rl checkout's uncommitted changes into RUN/git/<checkout>.diff (rsl-rl's code
    state). Off by default: a run folder is often shared, and the diff may hold anything."""
    init_from: str = ""
    """A PPO run folder (its latest checkpoint) or checkpoint file whose actor and critic weights
    start this fresh run: fine-tuning, e.g. the flat G1 onto stairs. Its iterations, optimiser and
    env state are not taken; the observation groups must have the same widths."""
    teacher_run: str = ""
    """algo=distillation: the teacher's run folder (its latest checkpoint and its observation terms)."""
    task: TaskConfig = MISSING
    robot: RobotConfig = MISSING
    algo: Any = MISSING
    """Typed by the schema its `name` registers (`legged_rl.algorithms.algo_schema`): `AlgoConfig`
    for ppo, dreamwaq and distillation. Hydra composes it untyped; `compose.typed_config` types it."""
    backend: BackendConfig = MISSING
    terrain: TerrainConfig = field(default_factory=TerrainConfig)

    def __post_init__(self) -> None:
        # Checked when a config is typed (compose, a saved run's config), before any folder is made.
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, not {self.num_envs}")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be at least 1, not {self.max_iterations}")
        if not 0 <= self.seed < 2**32:  # numpy's and torch's seed range
            raise ValueError(f"seed must be in [0, 2**32), not {self.seed}")


@dataclass
class MotionConfig:
    """The reference motion a tracker follows and how episodes start on it."""

    clip: str = MISSING
    """Clip file: our NPZ, a G1 Moves CSV, or the dataset's NPZ; relative paths are looked up in
    the repository, then in the motion data folder (LEGGED_RL_MOTION_DIR)."""
    anchor_body: str = "torso_link"
    """The body whose pose the policy is told the reference's error in (BeyondMimic: the torso)."""
    body_names: list[str] = field(default_factory=list)
    """Bodies whose pose and velocity the rewards and the critic track."""
    end_effector_bodies: list[str] = field(default_factory=list)
    """Bodies whose height deviation ends an episode (feet, hands)."""
    start: str = "adaptive"
    """Where episodes start: "adaptive" (reference-state init, hard segments more often),
    "uniform" (reference-state init at uniform times) or "start" (always the clip's first frame)."""
    bin_s: float = 1.0
    """Width of the adaptive sampler's bins, seconds of motion."""
    sampler_alpha: float = 0.001
    sampler_uniform_share: float = 0.1
    sampler_kernel_lambda: float = 0.8
    sampler_kernel_size: int = 3
    init_joint_noise_rad: float = 0.05
    """Half-width of uniform noise on the reference joint angles at a reset."""
    init_base_vel_noise: float = 0.1
    """Half-width of uniform noise on the reference base velocity at a reset (m/s, rad/s)."""
    clips: list[str] = field(default_factory=list)
    """A universal tracker's training library (`tracking_g1_universal`): clip paths or globs, relative
    to the repository or the motion data folder (as `task.amp_clips`); `clip` is then only the
    default clip its exported policy carries for `legged-rl eval` without `--motion`."""
    validation_clips: list[str] = field(default_factory=list)
    """Held-out clips (paths or globs) never trained on: removed from what `clips` matches; a clip
    named in both lists is refused."""
    window_offsets: list[int] = field(default_factory=lambda: [0, 1, 2, 5, 10, 25, 50])
    """A universal tracker's reference window: the control steps ahead of the current frame it is
    shown (`legged_rl/contract/motion_window.py:DEFAULT_OFFSETS` says why these)."""


@dataclass
class TrackingTaskConfig(TaskConfig):
    """Motion tracking (DeepMimic / BeyondMimic): follow one reference clip."""

    family: str = "tracking"
    episode_length_s: float = 10.0
    motion: MotionConfig = field(default_factory=MotionConfig)
    default_terminations: ClassVar[tuple[str, ...]] = (
        "anchor_height_error",
        "anchor_ori_error",
        "end_effector_height_error",
    )
    """BeyondMimic's tracking failures (`tasks/tracking/terminations.py`), not the base's fall."""
    anchor_pos_sigma_m: float = 0.3
    """Default `sigma` of `motion_anchor_pos` (each `motion_*` reward has one, in its unit)."""
    anchor_ori_sigma_rad: float = 0.4
    body_pos_sigma_m: float = 0.3
    body_ori_sigma_rad: float = 0.4
    body_lin_vel_sigma: float = 1.0
    body_ang_vel_sigma: float = 3.14
    anchor_height_limit_m: float = 0.25
    """An episode ends when the anchor's height is off the reference's by more than this."""
    anchor_gravity_limit: float = 0.8
    """... or the z components of the anchors' projected gravity differ by more than this."""
    end_effector_height_limit_m: float = 0.25
    """... or any end effector's height is off the reference's by more than this."""


@dataclass
class PromptConfig:
    """One reward prompt of an FB task: a reward function of `legged_rl.terms.prompts`, its parameters."""

    reward: str = MISSING
    """The function: stand_still, walk, turn, crouch or raise_hand."""
    params: dict[str, float] = field(default_factory=dict)
    """Its parameters, e.g. {vx: 0.5}; those left out take the function's defaults."""


@dataclass
class FBTaskConfig(TaskConfig):
    """Reward-free tasks for forward-backward (FB) agents, and the reward prompts they are asked."""

    family: str = "fb"
    episode_length_s: float = 10.0
    backward_obs: list[ObsTerm] = field(default_factory=list)
    """Old form of `observations.backward` (what B reads and prompt rewards are computed from)."""
    prompts: dict[str, PromptConfig] = field(default_factory=dict)
    """Reward prompts by name, e.g. walk: {reward: walk, params: {vx: 0.5}} (names without dots, so
    `task.prompts.walk.params.vx=0.7` overrides)."""
    reward_prompt: str = ""
    """When set, the env's reward is this prompt's reward times the control dt (a PPO baseline of
    one prompt); empty: the weighted `rewards` as usual (none for FB)."""
    hand_sites: list[str] = field(default_factory=list)
    """Sites whose height above the terrain the `hand_height` term reads (raise_hand prompts)."""
    expert_clips: list[str] = field(default_factory=list)
    """FB-CPR's expert set: robot motion clips (paths or globs, relative to the repository or the
    motion data folder), encoded into backward rows by the env itself (tasks/fb/expert.py)."""
    heldout_clips: list[str] = field(default_factory=list)
    """Clips kept out of the expert set (even where `expert_clips` matches them): the unseen clips
    that goal and tracking prompts are judged on."""
    reset_from_clips: float = 0.0
    """Share of episodes that start at a random frame of the expert set (reference-state
    initialisation) instead of the default pose; prompts are still scored from the default pose."""


@dataclass
class AMPTaskConfig(VelocityTaskConfig):
    """Velocity locomotion in the style of motion clips (AMP): the `amp` observation group, with
    history_length 2, is what the discriminator reads as (s, s'), computed by the same terms from
    the env and from every clip (tasks/amp/expert.py)."""

    family: str = "amp"
    amp_clips: list[str] = field(default_factory=list)
    """The expert motions: robot clips (paths or globs, relative to the repository or the motion data
    folder) of this task's robot, in any format `legged-rl motion info` reads."""
    key_bodies: list[str] = field(default_factory=list)
    """Bodies whose base-frame positions the `key_body_pos_b` term gives (feet, hands), in order."""
    reset_from_clips: float = 0.0
    """Share of episodes that start at a random frame of the clips (reference-state initialisation,
    as AMP does) instead of the default pose."""


def without_clip_starts(cfg: TrainConfig) -> TrainConfig:
    """`cfg` with every episode of an FB task starting in the default pose (scratch envs, scoring)."""
    if getattr(cfg.task, "reset_from_clips", 0.0) == 0.0:
        return cfg
    return replace(cfg, task=replace(cfg.task, reset_from_clips=0.0))


TASK_SCHEMAS: dict[str, type[TaskConfig]] = {
    "velocity": VelocityTaskConfig,
    "tracking": TrackingTaskConfig,
    "fb": FBTaskConfig,
    "amp": AMPTaskConfig,
}
"""Each task family's typed schema, by `TaskConfig.family`."""


def task_schema(family: str) -> type[TaskConfig]:
    if family not in TASK_SCHEMAS:
        raise ValueError(f"unknown task family '{family}' (known: {sorted(TASK_SCHEMAS)})")
    return TASK_SCHEMAS[family]


def register_configs() -> None:
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    # Each family's schema, named first in its task files' defaults (`- velocity_schema`).
    for family, schema in TASK_SCHEMAS.items():
        cs.store(group="task", name=f"{family}_schema", node=schema)
