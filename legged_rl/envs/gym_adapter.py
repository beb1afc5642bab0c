"""Gymnasium adapters: a `LeggedEnv` as a `gymnasium.vector.VectorEnv`, or as a one-robot `gymnasium.Env`.

Both speak numpy float32 over the `policy` observation group; the privileged `critic` group rides in
the infos. The core auto-resets done envs inside `step` and returns the new episode's first
observation for them, which is gymnasium's `AutoresetMode.SAME_STEP`: the vector env puts the ended
episode's last observation in `infos["final_obs"]`, and the single env returns it as the step's
observation (the user then calls `reset()`, as usual).

The last observation is the true one, taken without changing the core: the core resets done envs
through `LeggedEnv._reset` after the physics, command and last-action updates, so the observations
computed just before that call are exactly what `step` would have returned without a reset. If the
core ever returns them itself as `extras["final_obs"]`, that is used instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from tensordict import TensorDict

from legged_rl import registry
from legged_rl.compose import compose_config
from legged_rl.config import ObsTerm, TrainConfig
from legged_rl.envs import observations as obs_terms
from legged_rl.envs.legged_env import LeggedEnv

DEFAULT_ACTION_CLIP = 1.0
"""Actions are clipped to [-1, 1]: the normalized range SB3 and squashed (SAC/TD3) policies expect and
`check_env` recommends. The core maps an action to a joint target of default + action_scale * action,
so this allows ±action_scale rad (0.25 rad on the shipped robots) around the default pose; pass a
larger `action_clip` for gaits that need more (rsl-rl's own PPO trains unclipped)."""

_FINAL_OBS_NOISE_SEED_OFFSET = 7919
"""The final observations' policy noise uses its own generator, seeded from the env seed plus this."""


def policy_obs_space(env: LeggedEnv, terms: list[ObsTerm]) -> spaces.Box:
    """The group's Box: the core clamps each term to ±clip after scale and noise, so the clips bound it."""
    high = np.concatenate(
        [np.full(obs_terms.ALL_TERMS[t.name](env).shape[-1], t.clip, dtype=np.float32) for t in terms]
    )
    return spaces.Box(-high, high, dtype=np.float32)


@dataclass
class _Transition:
    """One core step in numpy; `final_*` are the ended episodes' last observations, valid where done."""

    obs: np.ndarray
    critic: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_obs: np.ndarray | None
    final_critic: np.ndarray | None
    log: dict[str, float]

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated


class _CoreBridge:
    """What both adapters share: action clipping, seeding, and the final observations of done envs."""

    def __init__(self, env: LeggedEnv, action_clip: float) -> None:
        if action_clip <= 0:
            raise ValueError(f"action_clip must be positive, got {action_clip}")
        self.env = env
        self.action_clip = float(action_clip)
        self.action_space = spaces.Box(-self.action_clip, self.action_clip, (env.num_actions,), np.float32)
        self.observation_space = policy_obs_space(env, env.task_cfg.group_terms("policy"))
        # Noising the final observations with the env's generator would shift every later reset,
        # command and noise draw; a side generator keeps the core's random stream as it is.
        self.final_noise = torch.Generator().manual_seed(env.cfg.seed + _FINAL_OBS_NOISE_SEED_OFFSET)
        self._captured: TensorDict | None = None
        self._capturing = False
        self._capture_enabled = True
        self._core_reset = env._reset
        env._reset = self._reset_capturing  # an instance attribute: shadows the method on this env only

    def _reset_capturing(self, ids: torch.Tensor) -> None:
        if self._capturing:
            main, self.env.generator = self.env.generator, self.final_noise
            try:
                self._captured = self.env.get_observations()
            finally:
                self.env.generator = main
        self._core_reset(ids)

    def reset(self, seed: int | None) -> TensorDict:
        env = self.env
        if seed is not None:
            env.generator.manual_seed(seed)  # in place: the command generator shares this object
            self.final_noise.manual_seed(seed + _FINAL_OBS_NOISE_SEED_OFFSET)
        env.reset_all()
        for sums in env.episode_sums.values():  # reset_all leaves the episode logs' running sums
            sums.zero_()
        return env.get_observations()

    def step(self, actions: Any) -> _Transition:
        env = self.env
        a = np.asarray(actions, dtype=np.float32)
        if a.shape != (env.num_envs, env.num_actions):
            raise ValueError(f"actions of shape {a.shape}; expected {(env.num_envs, env.num_actions)}")
        if not np.isfinite(a).all():
            raise ValueError("actions must be finite")
        a = np.clip(a, -self.action_clip, self.action_clip)

        self._captured, self._capturing = None, self._capture_enabled
        try:
            obs, reward, dones, extras = env.step(torch.from_numpy(a))
        finally:
            self._capturing = False
        truncated = extras["time_outs"].bool().numpy()
        terminated = dones.bool().numpy() & ~truncated

        final = extras.get("final_obs")
        if final is not None:
            self._capture_enabled = False  # the core provides it; stop computing it twice
        else:
            final = self._captured
        final_obs = final_critic = None
        if final is not None:
            if isinstance(final, TensorDict):
                critic = final.get("critic", None)
                final_critic = None if critic is None else critic.numpy()
                final = final["policy"]
            final_obs = final.numpy()
        elif (terminated | truncated).any():
            raise RuntimeError("envs ended but the core's auto-reset left no final observation to return")
        return _Transition(
            obs["policy"].numpy(),
            obs["critic"].numpy(),
            reward.numpy(),
            terminated,
            truncated,
            final_obs,
            final_critic,
            dict(extras["log"]),
        )


class LeggedVectorEnv(gymnasium.vector.VectorEnv):
    """A `LeggedEnv` as a gymnasium vector env (SAME_STEP autoreset), numpy float32 in and out.

    `step` infos: `critic` (num_envs, critic_dim), the privileged observation matching the returned
    one; where an episode ended, `final_obs` (object array of policy observations, mask `_final_obs`)
    and `final_info` (mask `_final_info`) with that episode's last `critic` observation and the
    core's episode `log` (per-term reward and termination stats, averaged by the core over the envs
    that ended this step, so each of them carries the same values).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, env: LeggedEnv, action_clip: float = DEFAULT_ACTION_CLIP) -> None:
        self.legged_env = env
        self._bridge = _CoreBridge(env, action_clip)
        self.num_envs = env.num_envs
        self.single_observation_space = self._bridge.observation_space
        self.single_action_space = self._bridge.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env; a seed re-seeds the core's generator, so the same seed gives the same start."""
        super().reset(seed=seed)
        obs = self._bridge.reset(seed)
        return obs["policy"].numpy(), {"critic": obs["critic"].numpy()}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        t = self._bridge.step(actions)
        infos: dict[str, Any] = {"critic": t.critic}
        done = t.done
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = t.final_obs[i].copy()
            final_info: dict[str, Any] = {
                "log": {k: np.where(done, v, 0.0).astype(np.float32) for k, v in t.log.items()},
                "_log": done.copy(),
            }
            if t.final_critic is not None:
                final_info["critic"] = np.where(done[:, None], t.final_critic, 0.0).astype(np.float32)
                final_info["_critic"] = done.copy()
            infos.update(final_obs=final_obs, _final_obs=done.copy(), final_info=final_info, _final_info=done)
        return t.obs, t.reward, t.terminated, t.truncated, infos


class LeggedGymEnv(gymnasium.Env):
    """A one-robot `LeggedEnv` as a standard gymnasium env: an episode's last step returns its true last
    observation (not the next episode's first), and the user calls `reset()` to start the next one.

    Infos: `critic`, the privileged observation matching the returned one; on an episode's last step
    also `log`, the core's per-term episode stats.
    """

    metadata = {"render_modes": []}

    def __init__(self, env: LeggedEnv, action_clip: float = DEFAULT_ACTION_CLIP) -> None:
        if env.num_envs != 1:
            raise ValueError(f"LeggedGymEnv wraps a single env; got num_envs={env.num_envs}")
        self.legged_env = env
        self._bridge = _CoreBridge(env, action_clip)
        self.observation_space = self._bridge.observation_space
        self.action_space = self._bridge.action_space
        self.render_mode = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        obs = self._bridge.reset(seed)
        return obs["policy"].numpy()[0], {"critic": obs["critic"].numpy()[0]}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        t = self._bridge.step(np.asarray(action)[None])
        terminated, truncated = bool(t.terminated[0]), bool(t.truncated[0])
        if not (terminated or truncated):
            return t.obs[0], float(t.reward[0]), False, False, {"critic": t.critic[0]}
        # The core has already started the next episode; report the one that ended.
        info: dict[str, Any] = {"log": t.log}
        if t.final_critic is not None:
            info["critic"] = t.final_critic[0]
        return t.final_obs[0], float(t.reward[0]), terminated, truncated, info


def _overrides(task: str, num_envs: int, seed: int, overrides: dict[str, Any]) -> list[str]:
    def text(value: Any) -> str:
        return str(value).lower() if isinstance(value, bool) else str(value)

    extra = [f"{k}={text(v)}" for k, v in overrides.items()]
    return [f"task={task}", f"num_envs={num_envs}", f"seed={seed}", "progress=false", *extra]


def _task_env(cfg: TrainConfig) -> LeggedEnv:
    """The task's env, its class as the registry names it: what `legged_rl.train.make_env` builds
    (not imported: train sits above the envs)."""
    return registry.task_class(cfg.task.name, cfg.task.entry_point)(cfg)


def make_vector_env(
    task: str, num_envs: int, seed: int = 0, action_clip: float = DEFAULT_ACTION_CLIP, **overrides: Any
) -> LeggedVectorEnv:
    """A vector env for a registered task; `overrides` are config keys: `**{"task.episode_length_s": 5}`."""
    cfg = compose_config(_overrides(task, num_envs, seed, overrides))
    return LeggedVectorEnv(_task_env(cfg), action_clip=action_clip)


def make_gym_env(
    task: str, seed: int = 0, action_clip: float = DEFAULT_ACTION_CLIP, **overrides: Any
) -> LeggedGymEnv:
    """A single-robot env for a registered task; `overrides` as for `make_vector_env`."""
    cfg = compose_config(_overrides(task, 1, seed, overrides))
    return LeggedGymEnv(_task_env(cfg), action_clip=action_clip)
