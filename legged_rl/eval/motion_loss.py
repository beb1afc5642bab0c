"""Why a tracker lost its clip: the evaluator's account of an episode that ended early.

The account names the moment (`lost_at_s`, the control step the tracking test first failed, or the
fall), the test that failed (`lost_test`: "anchor height", "anchor tilt", "<end effector> height" or
"fall"), and a cause (`lost_cause`) found in the reference from LOOK_BACK_S before that moment to
LOOK_AHEAD_S after it, the first that applies:

- "joint range": a reference joint goes beyond the model's range by more than 0.01 rad (the clip
  checks' limit, `motion/checks.py`): a pose this robot cannot take;
- "ground contact": the reference rests a body other than the feet on the floor (a collision geom
  within CONTACT_HEIGHT_M of it: kneeling, sitting, a hand down), a contact the tracking rewards
  and tests do not ask for and the robot's policy never learnt to use;
- "fall": the anchor's height or tilt test fired, or the robot fell: balance was lost on motion the
  robot could follow;
- "drift": only an end effector's height was off while the anchor held.

`lost_detail` says what was found (which joint by how much, which body, at what time). numpy and
MuJoCo only, as the evaluator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from legged_rl.motion import fk
from legged_rl.motion.checks import CollisionGeoms, joint_range_excess

if TYPE_CHECKING:
    from legged_rl.eval.robot import Robot

LOOK_BACK_S = 1.0
LOOK_AHEAD_S = 0.2
JOINT_RANGE_TOLERANCE_RAD = 0.01
CONTACT_HEIGHT_M = 0.03
NO_LOSS = {"lost_at_s": None, "lost_test": None, "lost_cause": None, "lost_detail": None}


class LossExplainer:
    """Looks at the reference around the moment a tracker lost it (see the module docstring)."""

    def __init__(self, robot: Robot, ref: Any, control_dt_s: float) -> None:
        """`ref`: the reference as arrays (`eval/motion.py:Reference`: root_pos, root_quat,
        joint_pos in the policy's joint order, num_frames); not imported, since that module uses this one."""
        from legged_rl.motion.data import ROBOTS

        self.model, self.ref, self.dt = robot.model, ref, control_dt_s
        self.scratch = mujoco.MjData(self.model)
        self.root_qpos, self.qpos_adr = robot.root_qpos, robot.joints.qpos_adr
        self.scratch.qpos[:] = robot.data.qpos  # held joints keep their targets
        self.joint_names = list(robot.contract.joint_names)
        self.joint_ids = fk.joint_ids(self.model, self.joint_names)
        self.geoms = CollisionGeoms(self.model)
        self.geom_body_ids = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, n) for n in self.geoms.body_names
        ]
        self.geom_bodies = [self.model.body(int(b)).name for b in self.model.geom_bodyid[self.geoms.ids]]
        spec = ROBOTS.get(robot.contract.robot)
        feet = set(spec.foot_bodies) if spec is not None else None
        # Without known feet the contact cause cannot be told from standing: it is not looked for.
        self.off_feet = None if feet is None else np.array([b not in feet for b in self.geom_bodies])

    def account(self, frame: int, test: str) -> dict:
        """The loss at reference frame `frame`, where `test` failed."""
        first = max(0, frame - round(LOOK_BACK_S / self.dt))
        last = min(self.ref.num_frames - 1, frame + round(LOOK_AHEAD_S / self.dt))
        frames = np.arange(first, last + 1)
        out = {"lost_at_s": round(frame * self.dt, 3), "lost_test": test}
        cause = self._joint_range(frames) or self._ground_contact(frames)
        if cause is None:
            anchor = test in ("anchor height", "anchor tilt", "fall")
            cause = ("fall", "balance lost") if anchor else ("drift", f"{test} off the reference")
        out["lost_cause"], out["lost_detail"] = cause
        return out

    def _joint_range(self, frames: np.ndarray) -> tuple[str, str] | None:
        excess = joint_range_excess(self.model, self.joint_ids, self.ref.joint_pos[frames])
        t, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
        if excess[t, j] <= JOINT_RANGE_TOLERANCE_RAD:
            return None
        at = frames[t] * self.dt
        return "joint range", f"{self.joint_names[j]} {excess[t, j]:.2f} rad beyond its range at {at:.1f} s"

    def _ground_contact(self, frames: np.ndarray) -> tuple[str, str] | None:
        if self.off_feet is None or not self.off_feet.any():
            return None
        for k in frames:
            lowest = self._lowest_points(int(k))[self.off_feet]
            if lowest.min() < CONTACT_HEIGHT_M:
                body = np.asarray(self.geom_bodies)[self.off_feet][int(np.argmin(lowest))]
                return "ground contact", f"the reference rests {body} on the floor at {k * self.dt:.1f} s"
        return None

    def _lowest_points(self, k: int) -> np.ndarray:
        """(G,) the lowest z of each collision geom with the robot posed as reference frame k."""
        d, r = self.scratch, self.root_qpos
        d.qpos[r : r + 3] = self.ref.root_pos[k]
        d.qpos[r + 3 : r + 7] = self.ref.root_quat[k]
        d.qpos[self.qpos_adr] = self.ref.joint_pos[k]
        mujoco.mj_kinematics(self.model, d)
        ids = self.geom_body_ids
        lowest, _ = self.geoms.lowest_points(d.xpos[ids][None], d.xquat[ids][None])
        return lowest[0]
