"""An exported policy as the evaluator runs it: the ONNX session, its contract, its input history.

`load_policy` checks that the file's graph fits its contract (input width, output widths) and that
every term it reads or estimates is one this evaluator can compute; `Policy` turns a robot state
into the policy's input (history included) and runs it. No torch, no MuJoCo.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort

from legged_rl.contract.prompt import z_width
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import Contract
from legged_rl.eval import observations as eval_obs


def load_policy(policy_path: Path) -> tuple[ort.InferenceSession, Contract]:
    """The ONNX session and its validated contract; ContractError where they do not fit."""
    if not Path(policy_path).is_file():
        raise ContractError(f"policy file not found: {policy_path}")
    try:
        # One thread: a policy MLP is too small to gain from more, and idle pool threads spin.
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        session = ort.InferenceSession(str(policy_path), options, providers=["CPUExecutionProvider"])
    except Exception as err:
        raise ContractError(
            f"{policy_path} is not a loadable ONNX model: {str(err).splitlines()[0]}"
        ) from err
    contract = Contract.from_metadata(dict(session.get_modelmeta().custom_metadata_map))
    in_dim = session.get_inputs()[0].shape[-1]
    out_dim = session.get_outputs()[0].shape[-1]
    if in_dim != contract.obs_dim:
        raise ContractError(
            f"ONNX input has {in_dim} features; the contract's observation layout has {contract.obs_dim}"
        )
    if out_dim != contract.num_actions:
        raise ContractError(
            f"ONNX output has {out_dim} actions; the contract names {contract.num_actions} joints"
        )
    for term in contract.observation:
        privileged = term["name"] in eval_obs.PRIVILEGED_TERMS and bool(contract.privileged)
        if term["name"] not in eval_obs.TERMS and not privileged:
            raise ContractError(f"observation term '{term['name']}' is unknown to this evaluator")
    check_extra_inputs(session, contract)
    check_state_output(session, contract)
    check_diagnostic_outputs(session, contract)
    for term in contract.estimates:
        if term["name"] not in eval_obs.TRUTH_TERMS:
            raise ContractError(f"estimate term '{term['name']}' is unknown to this evaluator")
    outputs = session.get_outputs()
    if contract.estimates and (len(outputs) < 2 or outputs[1].shape[-1] != contract.estimate_dim):
        raise ContractError(f"the contract promises a second output of {contract.estimate_dim} estimates")
    return session, contract


def check_extra_inputs(session: ort.InferenceSession, contract: Contract) -> None:
    """After the observation the graph takes a `prompt` policy's `z` (as wide as its prompts' z's,
    with B's terms ones this evaluator computes), then a recurrent policy's state (as wide as the
    contract says); nothing else."""
    inputs = session.get_inputs()
    state = contract.recurrent_state
    expected = ["z"] if contract.command_kind == "prompt" else []
    expected += [state["input"]] if state else []
    names = [i.name for i in inputs[1:]]
    if names != expected:
        memory = " with memory" if state else ""
        raise ContractError(
            f"ONNX graph takes {['obs', *names]}; a {contract.command_kind} policy{memory} takes"
            f" {['obs', *expected]}"
        )
    if state and inputs[-1].shape[-1] != state["size"]:
        raise ContractError(
            f"ONNX input {state['input']} has {inputs[-1].shape[-1]} features; the contract's"
            f" recurrent state has {state['size']}"
        )
    if contract.command_kind != "prompt":
        return
    widths = {z_width(p) for p in contract.prompts.values()}
    if widths and widths != {inputs[1].shape[-1]}:
        raise ContractError(
            f"ONNX input z has {inputs[1].shape[-1]} features; the prompts' z's have {widths}"
        )
    for term in contract.backward.get("observation", []):
        if term["name"] not in eval_obs.BACKWARD_TERMS:
            raise ContractError(f"backward observation term '{term['name']}' is unknown to this evaluator")


def check_state_output(session: ort.InferenceSession, contract: Contract) -> None:
    """A recurrent graph's last output is its next state, as wide as its input state."""
    state = contract.recurrent_state
    if not state:
        return
    last = session.get_outputs()[-1]
    if last.name != state["output"] or last.shape[-1] != state["size"]:
        raise ContractError(
            f"a recurrent policy's last ONNX output must be {state['output']} of {state['size']} features"
        )


def check_diagnostic_outputs(session: ort.InferenceSession, contract: Contract) -> None:
    """Each `diagnostics` output is the graph's, as wide as its kind says (`map_attention`: one
    weight per map point)."""
    outputs = {o.name: o.shape[-1] for o in session.get_outputs()}
    for kind, name in contract.diagnostics.items():
        width = contract.height_map["shape"][0] * contract.height_map["shape"][1]
        if outputs.get(name) != width:
            raise ContractError(
                f"the contract's {kind} output {name} of {width} features is not in the ONNX graph"
                f" (outputs: {outputs})"
            )


class Policy:
    """`reset` at an episode start, then each control step t `act(observe(state), t)`."""

    def __init__(self, policy_path: Path) -> None:
        self.path = Path(policy_path)
        self.session, self.contract = load_policy(self.path)
        c = self.contract
        self.input_name = self.session.get_inputs()[0].name
        self.z_input = "z" if c.command_kind == "prompt" else None
        self.z: np.ndarray | None = None
        """A prompt policy's z's, (T, d) float32 (see `eval/prompt.py`): row min(t, T - 1) is fed
        with the observation of control step t (one row: a fixed z)."""
        self.state_input = c.recurrent_state.get("input")
        self.state = np.zeros((1, c.recurrent_state.get("size", 0)), dtype=np.float32)
        """A recurrent policy's memory, fed with the next step's observation; zeros after a reset."""
        frame_dim = c.obs_dim // c.history_length
        self.history = np.zeros((c.history_length, frame_dim), dtype=np.float32)
        """The policy's input frames, oldest first; refilled with the first frame after a reset."""
        self._history_fresh = True
        self.estimate: np.ndarray | None = None
        """The policy's last `estimate` output, unscaled (None for a policy without one)."""
        self._estimate_scale = np.concatenate([np.full(t["size"], t["scale"]) for t in c.estimates] or [[]])
        names = [o.name for o in self.session.get_outputs()]
        self._attention_index = names.index(c.diagnostics["map_attention"]) if c.diagnostics else None
        self.map_attention: np.ndarray | None = None
        """(H·W,) the policy's last weights over its map points, for a policy that outputs them."""

    def reset(self) -> None:
        self._history_fresh = True
        self.estimate = None
        self.map_attention = None
        self.state[:] = 0.0

    def observe(self, state: eval_obs.RobotState) -> np.ndarray:
        """This control step's policy input, (obs_dim,) float32. Call once per step: it also pushes
        the new frame into the history (for a policy that reads one)."""
        frame = eval_obs.build_observation(self.contract.observation, state)
        if self._history_fresh:
            self.history[:] = frame
            self._history_fresh = False
        else:
            self.history = np.roll(self.history, -1, axis=0)
            self.history[-1] = frame
        return self.history.reshape(-1).copy()

    def act(self, obs: np.ndarray, step: int) -> np.ndarray:
        """The action of control step `step` (0 = the first since the reset: which z row a prompt
        policy is fed), (num_actions,) float64; also keeps the policy's `estimate` where it has one."""
        feed = {self.input_name: obs[None]}
        if self.z_input is not None:
            if self.z is None:
                raise ContractError("this prompt policy has no z: choose one of its prompts (--prompt NAME)")
            rows = np.atleast_2d(self.z)
            feed[self.z_input] = rows[min(step, len(rows) - 1)][None]
        if self.state_input is not None:
            feed[self.state_input] = self.state
        outputs = self.session.run(None, feed)
        if self.state_input is not None:
            if not np.isfinite(outputs[-1]).all():
                raise ContractError(f"{self.path} output a non-finite recurrent state at step {step}")
            self.state = outputs[-1].astype(np.float32)
        # The observation is finite (a clipped, finite state), so a non-finite output is the file's:
        # refused, rather than sent to the motors or into the report as NaN.
        if not all(np.isfinite(out).all() for out in outputs[: 1 + bool(self.contract.estimates)]):
            raise ContractError(f"{self.path} output a non-finite action or estimate at step {step}")
        if self.contract.estimates:
            self.estimate = outputs[1][0].astype(np.float64) / self._estimate_scale
        if self._attention_index is not None:
            self.map_attention = outputs[self._attention_index][0].astype(np.float64)
        return outputs[0][0].astype(np.float64)

    def true_estimates(self, state: eval_obs.RobotState) -> np.ndarray:
        """The simulator's values of what the policy estimates (same layout as `estimate`)."""
        return np.concatenate([eval_obs.TRUTH_TERMS[t["name"]](state) for t in self.contract.estimates])
