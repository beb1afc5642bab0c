"""Export an FB run: the prompted actor and the backward map B as two ONNX files, with the contract.

`export_run(run_dir)` writes RUN/policy.onnx, the actor pi(obs, z) with inputs `obs` (batch, policy
width) and `z` (batch, d) and output `actions` in the env's action units (the actor's [-1, 1] output
times the run's `algo.action_bound`, if the config has one), and RUN/policy_backward.onnx, B with
input `obs` (batch, backward width) and output `z` (batch, d) of norm sqrt(d). Both graphs hold the
observation normaliser. The policy's contract (`docs/contract.md`) names B's file and observation
terms (`backward`, with the sites a `hand_height` term reads placed on their bodies) and carries
every prompt of RUN/prompts/*.json as its z (`prompts`; a motion prompt's z per control step and its
reference clip), so the sim2sim evaluator needs nothing else.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import torch
from torch import nn

from legged_rl.algos.fb.agent import FBAgent
from legged_rl.algos.fb.config import FBAlgoConfig
from legged_rl.checkpoint import load_checkpoint
from legged_rl.config import TrainConfig
from legged_rl.contract.prompt import PROMPT_KINDS, validate_motion_reference, validate_prompt_z
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import Contract
from legged_rl.errors import UserError, one_line
from legged_rl.export.onnx_export import build_contract, stage_onnx
from legged_rl.train import latest_checkpoint, load_run_config, make_env

PROMPTS_DIR = "prompts"
"""RUN/prompts/<name>.json: the prompts `legged-rl prompt` wrote, {name, kind, z, source}."""


class PromptedActor(nn.Module):
    """The deployed graph: pi(obs, z) in the env's action units."""

    def __init__(self, actor: nn.Module, action_bound: float) -> None:
        super().__init__()
        self.actor, self.action_bound = actor, action_bound

    def forward(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return self.actor(obs, z) * self.action_bound


def export_run(run_dir: Path, out: Path | None = None, checkpoint: Path | None = None) -> Path:
    """Write the actor to `out` (default RUN/policy.onnx) and B beside it (`<stem>_backward.onnx`),
    each checked against torch; returns the actor's path."""
    run_dir = Path(run_dir)
    cfg = load_run_config(run_dir)
    if cfg.task.family != "fb":
        raise UserError(f"{run_dir} is a '{cfg.task.family}' run; the FB export needs an FB task's run")
    checkpoint = checkpoint or latest_checkpoint(run_dir)
    env = make_env(cfg, num_envs=1)
    widths = group_widths(cfg, env)
    agent = load_agent(cfg.algo, load_checkpoint(checkpoint), checkpoint, widths)
    out = Path(out) if out is not None else run_dir / "policy.onnx"
    backward_out = out.with_name(f"{out.stem}_backward.onnx")
    z_dim = agent.cfg.z_dim
    contract = fb_contract(cfg, env, backward_out.name, read_prompts(run_dir, cfg, z_dim))
    actor = PromptedActor(agent.actor, float(getattr(cfg.algo, "action_bound", 1.0))).eval()
    staged = stage_onnx(actor, {"obs": widths["obs"], "z": z_dim}, ["actions"], out, contract.to_metadata())
    try:
        staged_backward = stage_onnx(agent.backward_net.eval(), {"obs": widths["goal"]}, ["z"], backward_out)
    except BaseException:
        staged.unlink(missing_ok=True)
        raise
    os.replace(staged_backward, backward_out)
    os.replace(staged, out)  # the actor last: its contract names B's file
    return out


def group_widths(cfg: TrainConfig, env) -> dict[str, int]:
    """Widths of the env's policy group (the actor's input) and backward group (B's)."""
    sizes = {
        group: sum(int(env.observation_terms[t.name](env).shape[-1]) for t in terms)
        for group, terms in (
            ("obs", cfg.task.group_terms("policy")),
            ("goal", cfg.task.group_terms("backward")),
        )
    }
    return {"obs": sizes["obs"] * cfg.task.history_length_of("policy"), "goal": sizes["goal"]}


# ----- the agent from a checkpoint -----
def load_agent(algo: FBAlgoConfig, checkpoint: dict, path: Path, widths: dict[str, int]) -> FBAgent:
    """An FBAgent of the checkpoint's own dimensions, its state loaded; UserError (one line) where
    the checkpoint is not an FB agent's or its networks do not read the run's observation groups."""
    state = checkpoint.get("agent")
    if not isinstance(state, dict) or "actor" not in state or "backward_net" not in state:
        raise UserError(f"checkpoint {path} holds no FB agent (no 'agent' with an actor and B)")
    dims = agent_dims(state, algo.z_dim)
    for name, group in (("obs", "policy"), ("goal", "backward")):
        if dims[name] != widths[name]:
            raise UserError(
                f"checkpoint {path} reads {dims[name]} {group} features; the run's {group} group"
                f" has {widths[name]}"
            )
    # B reads its own group (and has its own normaliser) unless the agent was built without one.
    separate = "goal_normalizer" in state or dims["goal"] != dims["obs"]
    goal = {"goal_dim": dims["goal"]} if separate else {}
    try:
        agent = FBAgent(algo, dims["obs"], dims["act"], **goal)
        agent.load_state_dict(state)
    except Exception as err:
        raise UserError(f"checkpoint {path} does not fit the run's algo config: {one_line(err)}") from err
    return agent


def agent_dims(state: dict, z_dim: int) -> dict[str, int]:
    """{obs, goal, act} widths of an FBAgent state_dict: the actor's and B's normaliser widths,
    and the actor's output layer (the last 2-d weight of its state)."""
    actor, backward = state["actor"], state["backward_net"]
    obs_dim = int(actor["normalizer.mean"].shape[0])
    first_in = int(actor["net.0.0.weight"].shape[1])
    if first_in != obs_dim + z_dim:
        raise UserError(f"the checkpoint's actor reads {first_in} inputs, not obs {obs_dim} + z {z_dim}")
    head = [w for k, w in actor.items() if k.endswith("weight") and w.dim() == 2][-1]
    return {"obs": obs_dim, "goal": int(backward["normalizer.mean"].shape[0]), "act": int(head.shape[0])}


# ----- the contract -----
def fb_contract(cfg: TrainConfig, env, backward_file: str, prompts: dict) -> Contract:
    """The run's contract (`build_contract`) with B's file and terms and the prompts."""
    base = build_contract(cfg, env)
    backward = {
        "file": backward_file,
        "observation": [
            {
                "name": t.name,
                "size": int(env.observation_terms[t.name](env).shape[-1]),
                "scale": t.scale,
                "clip": t.clip,
            }
            for t in cfg.task.group_terms("backward")
        ],
    }
    if getattr(cfg.task, "hand_sites", None):
        backward["hand_sites"] = hand_sites(cfg.task.hand_sites, env.model)
    contract = dataclasses.replace(base, backward=backward, prompts=prompts)
    try:
        contract.validate()
    except ContractError as err:
        raise UserError(f"the FB export's contract is refused: {err}") from err
    return contract


def hand_sites(names: list[str], model) -> list[dict]:
    """Each site as {name, body, offset}: its parent body and its position in that body's frame in
    the training model. The sites are the training scene's own (Menagerie's G1 has none); their bodies
    are the robot's, so the evaluator places them in whatever model it runs."""
    sites = []
    for name in names:
        site = model.site(name)
        body = model.body(int(site.bodyid[0])).name
        sites.append({"name": name, "body": body, "offset": [float(x) for x in site.pos]})
    return sites


def read_prompts(run_dir: Path, cfg: TrainConfig, z_dim: int) -> dict[str, dict]:
    """Every RUN/prompts/*.json as a contract `prompts` entry (a reward prompt also names its reward
    function and parameters, from the run's `task.prompts`), by name."""
    prompts = {}
    for path in sorted((run_dir / PROMPTS_DIR).glob("*.json")):
        try:
            saved = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise UserError(f"prompt file {path} is not readable JSON: {one_line(err)}") from err
        name = saved.get("name") if isinstance(saved, dict) else None
        if not isinstance(name, str) or not name:
            raise UserError(f"prompt file {path} has no name")
        prompts[name] = prompt_entry(saved, path, cfg, z_dim)
    return prompts


def prompt_entry(saved: dict, path: Path, cfg: TrainConfig, z_dim: int) -> dict:
    kind, z = saved.get("kind"), saved.get("z")
    if kind not in PROMPT_KINDS:
        raise UserError(f"prompt file {path}: kind {kind!r} is not one of {PROMPT_KINDS}")
    try:
        width = validate_prompt_z(kind, z, f"prompt file {path}")
    except ContractError as err:
        raise UserError(str(err)) from None
    if width != z_dim:
        rows = "each z row" if kind == "motion" else "z"
        raise UserError(f"prompt file {path}: {rows} must be {z_dim} finite numbers (the agent's z_dim)")
    entry = {"kind": kind, "z": _floats(z), "source": dict(saved.get("source") or {})}
    if kind == "reward":
        name = saved["name"]
        if name not in cfg.task.prompts:
            raise UserError(
                f"prompt file {path}: reward prompt '{name}' is not in the run's task.prompts"
                f" (known: {sorted(cfg.task.prompts)})"
            )
        prompt = cfg.task.prompts[name]
        entry["reward"] = {
            "function": prompt.reward,
            "params": {k: float(v) for k, v in prompt.params.items()},
        }
    elif kind == "motion":
        reference = saved.get("reference")
        try:  # its width and rate against the contract's joints are checked with the contract
            validate_motion_reference(reference, len(z), f"prompt file {path}")
        except ContractError as err:
            raise UserError(str(err)) from None
        entry["reference"] = {k: _floats(v) for k, v in reference.items()}
    return entry


def _floats(x):
    """A number or (nested) list of numbers as floats (JSON ints become floats)."""
    return [_floats(v) for v in x] if isinstance(x, list) else float(x)
