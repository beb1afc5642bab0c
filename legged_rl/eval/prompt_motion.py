"""How closely an FB policy run with a motion (tracking) prompt follows the prompt's reference clip.

A motion prompt is one z per control step, encoded from a clip, and the clip itself at the control
rate (`reference`: root position and orientation in the world, joint positions in the contract's
order). The robot starts in its own reset pose, where and facing where the evaluator puts it; the
clip's first frame stands for that start. As `legged-rl prompt` scores a motion prompt, z_t acts at
control step t and the state it reaches is compared with frame t + 1 (z_t is encoded from the frames
after t), the last frame held once the clip runs out. Per episode:

- `joint_pos_rmse_rad`: the RMSE over joints of each step, averaged over steps (`legged-rl prompt`'s
  `joint_pos_rmse`);
- `joint_error_rad`: mean absolute joint-angle error (as the `motion` tracker reports it);
- `root_height_error_m`: mean |root height above the ground - the reference root's height|;
- `root_drift_m`: at the episode's end, the horizontal distance between the root's displacement
  since the start and the reference's since its first frame, turned by the start headings'
  difference (B's terms are heading-free: no prompt can ask for a place or heading in the world).

numpy only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from legged_rl.terms.quat import yaw_angle

if TYPE_CHECKING:
    from legged_rl.eval.episode import Episode
    from legged_rl.eval.robot import Robot


class MotionPromptErrors:
    """Tracking errors of one episode against a motion prompt's reference (module docstring)."""

    def __init__(self, reference: dict) -> None:
        self.joint_pos = np.asarray(reference["joint_pos"], dtype=np.float64)
        self.root_pos = np.asarray(reference["root_pos"], dtype=np.float64)
        self.root_quat = np.asarray(reference["root_quat"], dtype=np.float64)
        self.num_frames = len(self.joint_pos)

    def reset(self, robot: Robot) -> None:
        self.start_xy = robot.base_position()[:2]
        turn = robot.heading() - float(yaw_angle(self.root_quat[0]))
        c, s = np.cos(turn), np.sin(turn)
        self.turn = np.array([[c, -s], [s, c]])
        """Rotates the reference's world frame onto the robot's start heading."""
        self.joint_rmse: list[float] = []
        self.joint_abs: list[float] = []
        self.height_err: list[float] = []
        self.drift = 0.0

    def after_step(self, robot: Robot, step: int) -> None:
        k = min(step + 1, self.num_frames - 1)  # z_t, encoded from the frames after t, aims at t + 1
        joint_err = robot.data.qpos[robot.joints.qpos_adr] - self.joint_pos[k]
        self.joint_rmse.append(float(np.sqrt(np.mean(joint_err**2))))
        self.joint_abs.append(float(np.mean(np.abs(joint_err))))
        base = robot.base_position()
        height = base[2] - float(robot.ground_height(base[:2]))
        self.height_err.append(abs(height - self.root_pos[k, 2]))
        ref_moved = self.turn @ (self.root_pos[k, :2] - self.root_pos[0, :2])
        self.drift = float(np.linalg.norm(base[:2] - self.start_xy - ref_moved))

    def score(self, episode: Episode) -> dict:
        return {
            "joint_pos_rmse_rad": float(np.mean(self.joint_rmse)),
            "joint_error_rad": float(np.mean(self.joint_abs)),
            "root_height_error_m": float(np.mean(self.height_err)),
            "root_drift_m": self.drift,
        }
