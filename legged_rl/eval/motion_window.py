"""The `motion_window` command kind in the evaluator: a tracker commanded by the next K frames of a
clip, built here from the clip at evaluation time (its contract part: `legged_rl/contract/motion_window.py`).

The episode runs as the `motion` kind's does (`eval/motion.py`: start on the clip's first frame,
one frame per control step, training's failure limits, the same scores); only what the policy is
shown differs: at step t the window of frames min(t + offset, T - 1) for each of the contract's
offsets (past the clip's end the last frame is held). `legged-rl eval POLICY --motion CLIP` tracks
any G1 clip (G1 Moves CSV or NPZ, or our NPZ), since nothing of the training clips is needed.
numpy only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from legged_rl.contract.motion import REFERENCE_FIELDS
from legged_rl.eval.motion import MotionSchedule, MotionScorer
from legged_rl.eval.observations import WindowFrame, window_frame

if TYPE_CHECKING:
    from legged_rl.eval.robot import Robot


class MotionWindowSchedule(MotionSchedule):
    """The `motion` schedule, giving the robot the window of frames ahead of the current one."""

    def __init__(self, params: dict, control_dt_s: float, rng: np.random.Generator) -> None:
        super().__init__(params, control_dt_s, rng)
        self.offsets = np.asarray(params["window"]["offsets"], dtype=np.int64)
        self.arrays = {name: getattr(self.ref, name) for name in REFERENCE_FIELDS}

    def window_indices(self, frame: int) -> np.ndarray:
        """(K,) the reference frames of the window at `frame`, the clip's last held past its end."""
        return np.minimum(frame + self.offsets, self.ref.num_frames - 1)

    def frame_state(self, robot: Robot) -> WindowFrame:
        k, anchor = self.frame, self.bodies(robot)[0]
        d = robot.data
        return window_frame(
            self.arrays, k, self.window_indices(k), d.xpos[anchor].copy(), d.xquat[anchor].copy()
        )


class MotionWindowScorer(MotionScorer):
    """The `motion` kind's measures (success, MPJPE in the anchor frame and globally, joint error,
    root drift), on the clip being tracked."""
