"""The `prompt` command kind's part of the contract: a forward-backward policy pi(obs, z), its
backward map B (`backward`: a second ONNX file and its input terms) and its prompts (`prompts`:
each a z and what it was made from).

The FB exporter (`legged_rl/export/fb_export.py`) writes both fields; `legged_rl/eval/prompt.py`
runs and scores a prompt. The `command.params` are {} in a file. Plain Python.
"""

from __future__ import annotations

import math

from legged_rl.contract.rules import (
    ContractError,
    ContractFields,
    KindSchema,
    is_number,
    matrix_shape,
    short,
    validate_terms,
)

PROMPT_KINDS = ("reward", "goal", "motion")
"""What a prompt's z was computed from: a reward function over buffer states, a goal state, or a
motion clip (one z per control step, with the clip as `reference`)."""
MOTION_REFERENCE_KEYS = ("fps", "joint_pos", "root_pos", "root_quat")
"""A motion prompt's reference at the control rate: joint positions in the contract's joint order,
root position and orientation (w x y z) in the world, one row per z row."""
HAND_SITE_KEYS = ("name", "body", "offset")
"""A `backward.hand_sites` entry: a site of the training model by its parent body and its position
in that body's frame, so any model of the robot with that body can place it."""
BACKWARD_KEYS = {"file", "observation", "hand_sites"}
SELECTED_KEYS = ("name", "prompt", "backward", "backward_path", "goal_threshold")
"""What the evaluator adds to the (empty) params once a prompt is chosen (`eval/prompt.py:prompt_params`)."""


def validate_prompt_params(params: dict) -> None:
    """{} in a contract; the evaluator's own keys once a prompt is chosen."""
    unknown = sorted(set(params) - set(SELECTED_KEYS))
    if unknown:
        raise ContractError(f"prompt command params must be {{}}; they have {', '.join(unknown)}")


def validate_backward(block: object) -> None:
    """{} (no B), or {file, observation} and, where a term reads them, the hand sites."""
    if block == {}:
        return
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
            f"contract 'backward.file' is {short(name)}; it must be the bare name of an ONNX file"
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


def validate_prompts(prompts: object, backward: object) -> None:
    """{}, or with a `backward` block (its terms are what prompts are scored on) each prompt's kind,
    z (all of one width; a motion prompt's one row per step) and source, and a reward prompt's
    reward function and parameters (a motion prompt's reference: see `check`)."""
    if not isinstance(prompts, dict):
        raise ContractError(f"contract 'prompts' is {prompts!r}; it must map name -> prompt")
    if prompts and not backward:
        raise ContractError("contract 'prompts' needs a 'backward' block (B's file and terms)")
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
    shape = matrix_shape(z)
    if shape is None:
        raise ContractError(f"{where}: a motion prompt's z must be T >= 1 rows of d finite numbers")
    return shape[1]


def z_width(prompt: dict) -> int:
    """The width d of a (validated) prompt's z."""
    return len(prompt["z"][0]) if prompt["kind"] == "motion" else len(prompt["z"])


def validate_motion_reference(
    reference: object,
    steps: int,
    where: str,
    joints: int | None = None,
    control_dt_s: float | None = None,
) -> None:
    """A motion prompt's reference: exactly MOTION_REFERENCE_KEYS, fps > 0, and `steps` rows (one per
    z row) of joint_pos, root_pos (3) and unit root_quat (4); given the policy's joint count and
    control step, joint_pos one column per joint and fps its control rate."""
    if not isinstance(reference, dict) or set(reference) != set(MOTION_REFERENCE_KEYS):
        raise ContractError(f"{where}: reference must have exactly {', '.join(MOTION_REFERENCE_KEYS)}")
    fps = reference["fps"]
    if not (is_number(fps) and fps > 0):
        raise ContractError(f"{where}: reference.fps is {fps!r}; it must be a number > 0")
    if control_dt_s is not None and abs(fps * control_dt_s - 1.0) > 1e-6:
        raise ContractError(
            f"{where}: reference at {fps:g} fps; it must be at the policy's {1 / control_dt_s:g} Hz"
        )
    for key, width in (("joint_pos", joints), ("root_pos", 3), ("root_quat", 4)):
        shape = matrix_shape(reference[key])
        if shape is None or shape[0] != steps or (width is not None and shape[1] != width):
            cols = width if width is not None else "J"
            raise ContractError(
                f"{where}: reference.{key} must be {steps} rows (one per z row) of {cols} finite numbers"
            )
    norms = [math.sqrt(sum(x * x for x in q)) for q in reference["root_quat"]]
    if any(abs(n - 1.0) > 1e-3 for n in norms):
        raise ContractError(f"{where}: reference.root_quat rows must be unit quaternions (w x y z)")


def check(contract: ContractFields) -> None:
    """B's block, the prompts, and each motion prompt's reference against the policy's joints and rate."""
    validate_backward(contract.backward)
    validate_prompts(contract.prompts, contract.backward)
    for name, prompt in contract.prompts.items():
        if prompt["kind"] == "motion":
            where, steps = f"contract prompt '{name}'", len(prompt["z"])
            validate_motion_reference(
                prompt["reference"], steps, where, contract.num_actions, contract.control_dt_s
            )


SCHEMA = KindSchema(
    "prompt",
    validate_params=validate_prompt_params,
    command_size=0,
    fields=("backward", "prompts"),
    check=check,
)
"""No command vector: the policy's second input is the prompt's z."""
