"""The `motion_window` command kind's part of the contract: a tracker commanded by the next K frames
of any reference clip, expressed relative to the robot, so that one policy can track clips it never
saw (SONIC / GR00T whole-body control, BeyondMimic).

`command.params` hold everything the `motion` kind holds (tracked bodies, anchor, end effectors,
training's failure limits, and one embedded `reference`: the default clip `legged-rl eval POLICY`
plays without `--motion`), plus a `window` block that says exactly what the policy reads of a clip:

    window: {offsets: [0, 1, 2, 5, 10, 25, 50],   # control steps ahead of the current frame
             frame: ["joint_pos", "anchor_ori_b", "root_lin_vel_root", "root_ang_vel_root"],
             anchor_pos: "anchor_pos_b",
             past_end: "hold_last"}

so a third party can build the window from any clip file (docs/contract.md, "motion_window").
Plain Python and numpy.
"""

from __future__ import annotations

from legged_rl.contract.motion import validate_motion_params
from legged_rl.contract.rules import ContractError, ContractFields, KindSchema, is_int, require

KIND = "motion_window"

DEFAULT_OFFSETS = (0, 1, 2, 5, 10, 25, 50)
"""Control steps ahead of the current frame (at 50 Hz: 0, 20, 40, 100, 200, 500 and 1000 ms).
Frame 0 is what the rewards score this step, so the policy sees it exactly; the near frames are
dense because the next ~0.1 s is what the PD loop can still follow; the far ones are sparse and
reach 1 s, about one stride or the wind-up of a kick or a jump, which is what balance needs to
prepare for. Seven frames keep the command at 7 x 41 = 287 numbers on the 29-joint G1."""

FRAME_QUANTITIES = ("joint_pos", "anchor_ori_b", "root_lin_vel_root", "root_ang_vel_root")
"""What each window frame holds, in this order (J + 6 + 3 + 3 numbers a frame):
- joint_pos: the reference's joint positions, rad, the policy's joint order;
- anchor_ori_b: the reference anchor's orientation in the robot anchor's frame now, as two
  rotation-matrix columns row by row [R00, R01, R10, R11, R20, R21] (as `motion_anchor_ori_b`);
- root_lin_vel_root, root_ang_vel_root: the reference root's (floating base's) linear and angular
  velocity in that frame's own root frame, m/s and rad/s: the frame and units of the robot's own
  base velocity estimate and gyro (`base_ang_vel`), so the policy compares like with like, and
  blind to the reference's global heading."""

ANCHOR_POS_QUANTITY = "anchor_pos_b"
"""The second window term (`motion_window_anchor_pos_b`, 3 numbers a frame): the reference anchor's
position relative to the robot's anchor now, in the robot anchor's frame. Kept out of the
deployable `motion_window` term: it needs a global position estimate (BeyondMimic's deployable
set has none); the critic reads it."""

PAST_END = ("hold_last",)
"""A window frame past the clip's end repeats the clip's last frame (every quantity of it)."""

MAX_OFFSET = 1000
"""The farthest frame a window may look ahead (20 s at 50 Hz): a crafted file must not choose
the evaluator's work freely."""
MAX_FRAMES = 64


def window_block(offsets: list[int]) -> dict:
    """The `window` block of a policy reading the frames `offsets` steps ahead."""
    return {
        "offsets": [int(k) for k in offsets],
        "frame": list(FRAME_QUANTITIES),
        "anchor_pos": ANCHOR_POS_QUANTITY,
        "past_end": PAST_END[0],
    }


def validate_offsets(offsets: object, where: str = "motion_window window.offsets") -> None:
    """1..MAX_FRAMES distinct whole numbers in [0, MAX_OFFSET], increasing."""
    ok = isinstance(offsets, list | tuple) and 1 <= len(offsets) <= MAX_FRAMES
    ok = ok and all(is_int(k) and 0 <= k <= MAX_OFFSET for k in offsets)
    ok = ok and all(a < b for a, b in zip(offsets, offsets[1:], strict=False))
    if not ok:
        raise ContractError(
            f"{where} is {offsets!r}; it must be 1 to {MAX_FRAMES} increasing whole numbers"
            f" in [0, {MAX_OFFSET}]"
        )


def validate_motion_window_params(params: dict) -> None:
    """The `motion` kind's params (reference, bodies, limits), then the window: offsets as
    `validate_offsets` says, and exactly the quantities and end rule this evaluator computes."""
    if not isinstance(params, dict) or "window" not in params:
        raise ContractError("motion_window command params lack window")
    validate_motion_params({k: v for k, v in params.items() if k != "window"})
    window = params["window"]
    keys = ("offsets", "frame", "anchor_pos", "past_end")
    if not isinstance(window, dict) or set(window) != set(keys):
        raise ContractError(f"motion_window command window must have exactly {', '.join(keys)}")
    validate_offsets(window["offsets"])
    if window["frame"] != list(FRAME_QUANTITIES):
        raise ContractError(
            f"motion_window window.frame is {window['frame']!r};"
            f" this evaluator builds {list(FRAME_QUANTITIES)}"
        )
    if window["anchor_pos"] != ANCHOR_POS_QUANTITY:
        raise ContractError(
            f"motion_window window.anchor_pos is {window['anchor_pos']!r}; this evaluator builds"
            f" '{ANCHOR_POS_QUANTITY}'"
        )
    if window["past_end"] not in PAST_END:
        raise ContractError(f"motion_window window.past_end is {window['past_end']!r}; known: {PAST_END}")


def frame_size(num_joints: int) -> int:
    """Numbers per window frame of the `motion_window` term."""
    return num_joints + 6 + 3 + 3


def check(contract: ContractFields) -> None:
    """The reference's joints are the policy's, in order: one column per joint."""
    n = contract.num_actions
    width = len(contract.command_params["reference"]["joint_pos"][0])
    require(width == n, "command.params.reference.joint_pos", f"{width} columns", f"{n} columns")


SCHEMA = KindSchema(KIND, validate_params=validate_motion_window_params, command_size=1, check=check)
"""Its command is the current reference frame's index (what the rollout log records); the policy
observes the window itself."""
