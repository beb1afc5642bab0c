"""A `brax.envs.Env` over MJX for the velocity task, so brax's own JAX PPO can train it end to end.

Brax jits the whole training step, so everything here is JAX: the model, PD law, resets, commands
and falls come from the same config and model builder as the torch env core, and the observation
terms are the shared array code (`legged_rl.terms.observations`, `legged_rl.terms.privileged`) run
on JAX arrays, and the reward terms JAX twins of the registered ones (`tasks.locomotion.rewards`,
`legged_rl.envs.rewards`; a test holds them equal to the torch env's on the same state).
Commands are drawn once per episode here; the torch env also resamples them within an episode.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from mujoco import mjx

from legged_rl.compat import jax_brax
from legged_rl.compose import compose_config
from legged_rl.config import TrainConfig
from legged_rl.envs.legged_env import prepare_robot_model
from legged_rl.sim.model import SensorRequest, root_joint_adr
from legged_rl.terms import privileged
from legged_rl.terms.observations import TERMS
from legged_rl.terms.quat import gravity_in_body
from legged_rl.terms.registry import reward_choices, reward_weights

JAX_TERMS = (
    "base_ang_vel",
    "projected_gravity",
    "velocity_command",
    "joint_pos_rel",
    "joint_vel",
    "last_action",
)
"""The deployable terms the JAX state below has what they read for (no gait clock, no motion)."""


class _JaxState:
    """One robot's MJX data and episode info under the names the shared terms read."""

    def __init__(self, env: BraxVelocityEnv, data: mjx.Data, info: dict) -> None:
        self.env, self.data, self.info = env, data, info

    @property
    def base_quat(self) -> jax.Array:
        return self.data.qpos[self.env._root_q + 3 : self.env._root_q + 7]

    @property
    def base_ang_vel(self) -> jax.Array:
        return self.data.qvel[self.env._root_v + 3 : self.env._root_v + 6]

    @property
    def base_lin_vel_w(self) -> jax.Array:
        return self.data.qvel[self.env._root_v : self.env._root_v + 3]

    @property
    def joint_pos(self) -> jax.Array:
        return self.data.qpos[self.env._q_idx]

    @property
    def joint_vel(self) -> jax.Array:
        return self.data.qvel[self.env._v_idx]

    @property
    def default_joint_pos(self) -> jax.Array:
        return self.env._default

    @property
    def last_action(self) -> jax.Array:
        return self.info["last_action"]

    @property
    def velocity_command(self) -> jax.Array:
        return self.info["command"]


class BraxVelocityEnv(Env):
    """One robot (brax vmaps it); `info` carries command, last action and per-episode state."""

    def __init__(self, cfg: TrainConfig) -> None:
        robot, task = cfg.robot, cfg.task
        sensors = [SensorRequest("body_touch", b, f"{b}_contact") for b in robot.foot_bodies]
        model, joints, _ = prepare_robot_model(robot, sensors)
        self._mx = mjx.put_model(model)
        self._qpos0 = jnp.asarray(model.qpos0)
        self._nv = model.nv
        self._root_q, self._root_v = root_joint_adr(model)
        self._q_idx = jnp.asarray(joints.qpos_adr)
        self._v_idx = jnp.asarray(joints.dof_adr)
        self._act_idx = jnp.asarray(joints.actuator_ids)
        self._contact_idx = jnp.asarray([model.sensor(f"{b}_contact").adr[0] for b in robot.foot_bodies])
        self._default = jnp.asarray(robot.default_joint_pos)
        self._nu, self._n = model.nu, len(robot.joint_names)
        self.robot, self.task = robot, task
        self.dt = robot.sim_dt_s * robot.decimation
        c = task.commands
        self._cmd_low = jnp.asarray([c.lin_vel_x[0], c.lin_vel_y[0], c.ang_vel_yaw[0]])
        self._cmd_high = jnp.asarray([c.lin_vel_x[1], c.lin_vel_y[1], c.ang_vel_yaw[1]])
        unknown = sorted(set(task.rewards) - set(_REWARDS))
        if unknown:
            raise ValueError(f"reward terms {unknown} have no JAX twin yet (known: {sorted(_REWARDS)})")
        with_params = sorted(
            name
            for name, choice in reward_choices(task.rewards).items()
            if choice.params or choice.term != name
        )
        if with_params:  # the JAX twins read the task's knobs (tracking_sigma, ...) only
            raise ValueError(f"reward terms {with_params}: the JAX twins take no params or other terms yet")
        for term in task.group_terms("policy"):
            if term.name not in JAX_TERMS:
                raise ValueError(f"observation term '{term.name}' is not run on JAX (known: {JAX_TERMS})")

    # ----- brax.envs.Env -----
    @property
    def observation_size(self) -> int:
        return int(self._observe(self._blank_data(), self._blank_info()).shape[-1])

    @property
    def action_size(self) -> int:
        return self._n

    @property
    def backend(self) -> str:
        return "mjx"

    def reset(self, rng: jax.Array) -> State:
        rng, k_yaw, k_joint, k_vel, k_cmd, k_stand = jax.random.split(rng, 6)
        yaw = jax.random.uniform(k_yaw, minval=-jnp.pi, maxval=jnp.pi)
        qpos = self._qpos0.at[self._root_q : self._root_q + 3].set(
            jnp.array([0.0, 0.0, self.robot.init_base_height_m])
        )
        qpos = qpos.at[self._root_q + 3 : self._root_q + 7].set(
            jnp.array([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)])
        )
        noise = self.task.reset_joint_noise_rad * jax.random.uniform(k_joint, (self._n,), minval=-1, maxval=1)
        qpos = qpos.at[self._q_idx].set(self._default + noise)
        base_vel = self.task.reset_base_vel_noise * jax.random.uniform(k_vel, (6,), minval=-1, maxval=1)
        qvel = jnp.zeros(self._nv).at[self._root_v : self._root_v + 6].set(base_vel)
        ctrl = jnp.zeros(self._nu).at[self._act_idx].set(self._default)
        data = mjx.make_data(self._mx).replace(qpos=qpos, qvel=qvel, ctrl=ctrl)
        data = mjx.forward(self._mx, data)
        command = jax.random.uniform(k_cmd, (3,), minval=self._cmd_low, maxval=self._cmd_high)
        standing = jax.random.uniform(k_stand) < self.task.commands.standing_fraction
        info = {
            "rng": rng,
            "command": jnp.where(standing, 0.0, command),
            "last_action": jnp.zeros(self._n),
            "prev_joint_vel": jnp.zeros(self._n),
            "feet_air_time": jnp.zeros(len(self.robot.foot_bodies)),
        }
        zero = jnp.zeros(())
        metrics = {f"reward/{name}": zero for name in self.task.rewards}
        return State(data, self._observe(data, info), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        info["prev_joint_vel"] = state.pipeline_state.qvel[self._v_idx]
        ctrl = state.pipeline_state.ctrl.at[self._act_idx].set(
            self._default + self.robot.action_scale * action
        )
        data = state.pipeline_state.replace(ctrl=ctrl)
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(self._mx, d), None), data, None, self.robot.decimation)
        fell = self._fallen(data)
        terms = {}
        for name, weight in reward_weights(self.task.rewards).items():  # `name: {weight, params}` too
            value, info = _REWARDS[name](self, data, info, action, fell)
            terms[name] = value * weight * self.dt
        info["last_action"] = action
        reward = sum(v for name, v in terms.items() if name != "termination")
        if self.task.only_positive_rewards:  # as the native env: the clip leaves the fall's cost out
            reward = jnp.maximum(reward, 0.0)
        reward = reward + terms.get("termination", 0.0)
        # Wrappers add their own metrics (e.g. "reward"); keep them and update ours.
        metrics = {**state.metrics, **{f"reward/{name}": value for name, value in terms.items()}}
        obs = self._observe(data, info)
        return state.replace(
            pipeline_state=data,
            obs=obs,
            reward=reward,
            done=fell.astype(jnp.float32),
            metrics=metrics,
            info=info,
        )

    # ----- terms -----
    def _observe(self, data: mjx.Data, info: dict) -> jax.Array:
        parts = []
        state = _JaxState(self, data, info)
        for term in self.task.group_terms("policy"):
            value = TERMS[term.name](state)
            parts.append(jnp.clip(value * term.scale, -term.clip, term.clip))
        return jnp.concatenate(parts)

    def base_quat(self, data: mjx.Data) -> jax.Array:
        return data.qpos[self._root_q + 3 : self._root_q + 7]

    def projected_gravity(self, data: mjx.Data) -> jax.Array:
        return gravity_in_body(self.base_quat(data))

    def base_lin_vel(self, data: mjx.Data) -> jax.Array:
        return privileged.base_lin_vel(_JaxState(self, data, {}))

    def base_ang_vel(self, data: mjx.Data) -> jax.Array:
        return data.qvel[self._root_v + 3 : self._root_v + 6]

    def _fallen(self, data: mjx.Data) -> jax.Array:
        tilt = jnp.arccos(jnp.clip(-self.projected_gravity(data)[2], -1.0, 1.0))
        low = data.qpos[self._root_q + 2] < self.robot.min_base_height_m
        return low | (tilt > self.robot.max_tilt_rad)

    def _blank_data(self) -> mjx.Data:
        return mjx.make_data(self._mx).replace(qpos=self._qpos0)

    def _blank_info(self) -> dict:
        return {"command": jnp.zeros(3), "last_action": jnp.zeros(self._n)}


def _track_lin_vel_xy(env, d, info, action, fell):
    err = jnp.sum((info["command"][:2] - env.base_lin_vel(d)[:2]) ** 2)
    return jnp.exp(-err / env.task.tracking_sigma), info


def _track_ang_vel_z(env, d, info, action, fell):
    err = (info["command"][2] - env.base_ang_vel(d)[2]) ** 2
    return jnp.exp(-err / env.task.tracking_sigma), info


def _feet_air_time(env, d, info, action, fell):
    contact = d.sensordata[env._contact_idx] > env.robot.contact_threshold_n
    air = info["feet_air_time"]
    first_contact = (air > 0) & contact
    air = air + env.dt
    reward = jnp.sum((air - env.task.feet_air_time_target_s) * first_contact)
    moving = jnp.linalg.norm(info["command"][:2]) > 0.1
    return reward * moving, {**info, "feet_air_time": air * ~contact}


_REWARDS = {
    "track_lin_vel_xy": _track_lin_vel_xy,
    "track_ang_vel_z": _track_ang_vel_z,
    "lin_vel_z": lambda env, d, info, a, fell: (env.base_lin_vel(d)[2] ** 2, info),
    "ang_vel_xy": lambda env, d, info, a, fell: (jnp.sum(env.base_ang_vel(d)[:2] ** 2), info),
    "flat_orientation": lambda env, d, info, a, fell: (jnp.sum(env.projected_gravity(d)[:2] ** 2), info),
    "torques": lambda env, d, info, a, fell: (jnp.sum(d.actuator_force[env._act_idx] ** 2), info),
    "joint_acc": lambda env, d, info, a, fell: (
        jnp.sum(((d.qvel[env._v_idx] - info["prev_joint_vel"]) / env.dt) ** 2),
        info,
    ),
    "action_rate": lambda env, d, info, a, fell: (jnp.sum((a - info["last_action"]) ** 2), info),
    "feet_air_time": _feet_air_time,
    "termination": lambda env, d, info, a, fell: (fell.astype(jnp.float32), info),
}


def make_brax_env(overrides: list[str] | None = None) -> BraxVelocityEnv:
    return BraxVelocityEnv(compose_config(overrides or []))


# Small-scale settings that learn on a 2-core CPU in about a minute after the compile; brax's own
# defaults (and a GPU) suit longer runs.
BRAX_PPO_DEFAULTS = {
    "episode_length": 100,
    "num_envs": 64,
    "batch_size": 64,
    "num_minibatches": 4,
    "unroll_length": 10,
    "num_updates_per_batch": 4,
    "num_eval_envs": 16,
    "learning_rate": 1e-3,
    "entropy_cost": 1e-3,
    "discounting": 0.97,
    "normalize_observations": True,
}


def train_with_brax_ppo(
    overrides: list[str], num_timesteps: int, seed: int = 0, num_evals: int = 2, **ppo_kwargs
) -> tuple[object, list[tuple[int, float]]]:
    """Train one of our tasks with `brax.training.agents.ppo` end to end in JAX.

    Returns brax's (make_policy, params, metrics) result and the eval curve [(env steps, episode
    reward)]. `ppo_kwargs` override BRAX_PPO_DEFAULTS.
    """
    jax_brax.install()
    from brax.training.agents.ppo import train as ppo

    curve: list[tuple[int, float]] = []
    result = ppo.train(
        environment=make_brax_env(overrides),
        num_timesteps=num_timesteps,
        num_evals=num_evals,
        seed=seed,
        progress_fn=lambda step, metrics: curve.append((int(step), float(metrics["eval/episode_reward"]))),
        **{**BRAX_PPO_DEFAULTS, **ppo_kwargs},
    )
    return result, curve
