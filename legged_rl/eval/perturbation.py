"""What a deployer changes about the evaluated robot, in one place: physics step, friction, payload,
PD gains, action latency, and an elevation map's errors. `Robot` applies a `Perturbation` right
after `prepare_model`; the default changes nothing. numpy + MuJoCo C only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np


class PerturbationError(ValueError):
    """A perturbation that cannot be applied (a physics step that does not divide the control step)."""


@dataclass(frozen=True)
class Perturbation:
    physics_dt_s: float | None = None
    """Physics step of the evaluated model, s (None: the contract's sim_dt_s); the control step
    must be a whole multiple of it."""
    friction_scale: float = 1.0
    """Factor on every geom's sliding friction."""
    payload_kg: float = 0.0
    """Mass added to the floating base body, kg (its inertia grows in proportion)."""
    kp_scale: float = 1.0
    """Factor on the contract's PD gains kp and kd (policy and held joints): weaker or stiffer motors."""
    latency_steps: int = 0
    """Control steps between the policy's action and the actuators receiving it."""
    map_noise_m: float = 0.0
    """An elevation-map policy: half-width of uniform noise on each known point's height, per step."""
    map_dropout: float = 0.0
    """An elevation-map policy: probability that a point is unknown at a step."""
    map_drift_m: float = 0.0
    """An elevation-map policy: half-width of a per-episode offset of the whole map, horizontal
    (each axis) and vertical (a drifting pose estimate)."""

    def __post_init__(self) -> None:
        if self.physics_dt_s is not None and not self.physics_dt_s > 0:
            raise PerturbationError(f"physics dt is {self.physics_dt_s}; it must be > 0")
        for name in ("friction_scale", "kp_scale"):
            if not getattr(self, name) > 0:
                raise PerturbationError(f"{name} is {getattr(self, name)}; it must be > 0")
        if not self.payload_kg >= 0:
            raise PerturbationError(f"payload is {self.payload_kg} kg; it must be >= 0")
        if not (isinstance(self.latency_steps, int) and self.latency_steps >= 0):
            raise PerturbationError(f"latency is {self.latency_steps} steps; it must be a whole number >= 0")
        for name in ("map_noise_m", "map_drift_m"):
            if not getattr(self, name) >= 0:
                raise PerturbationError(f"{name} is {getattr(self, name)}; it must be >= 0")
        if not 0.0 <= self.map_dropout < 1.0:
            raise PerturbationError(f"map_dropout is {self.map_dropout}; it must be in [0, 1)")

    def as_dict(self) -> dict:
        """Every field, for a report."""
        return asdict(self)

    def changes(self) -> dict:
        """The fields that differ from the nominal robot's."""
        nominal = asdict(Perturbation())
        return {k: v for k, v in asdict(self).items() if v != nominal[k]}

    def physics_substeps(self, control_dt_s: float, sim_dt_s: float) -> tuple[float, int]:
        """The physics step and how many of them make one control step."""
        dt = self.physics_dt_s if self.physics_dt_s is not None else sim_dt_s
        substeps = int(round(control_dt_s / dt))
        if substeps < 1 or abs(substeps * dt - control_dt_s) > 1e-9:
            raise PerturbationError(
                f"physics dt {dt} s does not divide the policy's control dt {control_dt_s} s"
            )
        return dt, substeps

    def scaled_gains(self, kp: list[float], kd: list[float]) -> tuple[np.ndarray, np.ndarray]:
        return self.kp_scale * np.asarray(kp, dtype=np.float64), self.kp_scale * np.asarray(
            kd, dtype=np.float64
        )

    def apply(self, model: mujoco.MjModel, base_body: int) -> None:
        """Edit the model in place: friction and payload (the PD gains and the step are set when the
        model is prepared)."""
        if self.friction_scale != 1.0:
            model.geom_friction[:, 0] *= self.friction_scale
        if self.payload_kg > 0:
            add_payload(model, base_body, self.payload_kg)


def add_payload(model: mujoco.MjModel, body: int, mass_kg: float) -> None:
    """Add mass at a body's centre of mass; its inertia grows by the same factor, as if the load
    were spread like the body's own mass (a point mass would leave the inertia too small)."""
    factor = (model.body_mass[body] + mass_kg) / model.body_mass[body]
    model.body_mass[body] += mass_kg
    model.body_inertia[body] *= factor
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)  # subtree masses, invweights, actuator_acc0 follow the new mass


def standard_payload_kg(model: mujoco.MjModel) -> float:
    """10 % of the robot's total mass, rounded to 0.5 kg (at least 0.5 kg)."""
    return max(0.5, round(0.1 * mujoco.mj_getTotalmass(model) / 0.5) * 0.5)
