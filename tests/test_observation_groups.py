"""Observation groups declared in config (`task.observations`): the env builds each the same way,
flat or 2-D, with its own noise and history; saved configs of the old form still load; and the
shared array terms (deployable, privileged, quaternions) run the same on torch, numpy and JAX."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import array_api_compat.numpy
import array_api_compat.torch
import numpy as np
import pytest
import torch
import yaml
from omegaconf import OmegaConf

from legged_rl.compose import compose_config
from legged_rl.config import LEGACY_OBSERVATION_FIELDS, ObsGroup, ObsTerm
from legged_rl.envs import observations as obs_terms
from legged_rl.envs.observations import SimTruth
from legged_rl.errors import UserError
from legged_rl.terms import privileged, quat
from legged_rl.terms.observations import TERMS
from legged_rl.train import CONFIG_FILE, load_run_config, make_env
from tasks.fb.fb_task import FBTask

TINY = ["task=velocity_flat_tiny_quad", "num_envs=4", "progress=false"]


def tiny(*overrides: str):
    return compose_config([*TINY, *overrides])


def with_groups(cfg, **groups: ObsGroup):
    return dataclasses.replace(
        cfg, task=dataclasses.replace(cfg.task, observations={**cfg.task.observations, **groups})
    )


def steps(env, n: int, seed: int = 0, scale: float = 0.3):
    gen = torch.Generator().manual_seed(seed)
    out = None
    for _ in range(n):
        out = env.step(scale * torch.randn(env.num_envs, env.num_actions, generator=gen))
    return out


# ----- the config: new form, old form -----
def _old_form(container: dict) -> dict:
    """A typed config's container written the way configs were before `task.observations`."""
    task = dict(container["task"])
    groups = task.pop("observations")
    by_group = {group: key for key, group in LEGACY_OBSERVATION_FIELDS.items()}
    further = {}
    for name, group in groups.items():
        if name in by_group and (name != "backward" or task["family"] == "fb"):
            task[by_group[name]] = group["terms"]
        else:
            further[name] = group["terms"]
    task["observation_groups"] = further
    task["history_length"] = groups["policy"]["history_length"]
    for key in list(task):
        if key in by_group.values() and not task[key]:
            del task[key]  # an old file left empty fields out
    return {**container, "task": task}


@pytest.mark.parametrize(
    "overrides",
    [
        ["task=velocity_flat_tiny_quad"],
        ["task=dreamwaq_quadruped"],  # policy history and the estimator's group
        ["task=fb_tiny_quad"],  # the backward group
    ],
)
def test_a_saved_config_of_the_old_form_loads_as_the_new_form(tmp_path: Path, overrides) -> None:
    cfg = compose_config(overrides)
    container = OmegaConf.to_container(OmegaConf.structured(cfg))
    old = _old_form(container)
    assert "observations" not in old["task"] and old["task"]["policy_obs"]
    (tmp_path / CONFIG_FILE).write_text(yaml.safe_dump(old))
    loaded = load_run_config(tmp_path)
    assert loaded.task.observations == cfg.task.observations
    assert OmegaConf.to_container(OmegaConf.structured(dataclasses.replace(loaded, run_dir=""))) == container
    # What a resumed run writes back is the new form, and it reads back the same.
    (tmp_path / CONFIG_FILE).write_text(yaml.safe_dump(container))
    assert load_run_config(tmp_path).task.observations == cfg.task.observations


def test_the_old_fields_map_onto_their_groups() -> None:
    cfg = compose_config(
        ["task=velocity_flat_tiny_quad", "task.history_length=3", "task.estimator_obs=[{name: base_lin_vel}]"]
    )
    reference = {"reference": [ObsTerm(name="joint_pos_rel")]}
    cfg = dataclasses.replace(cfg, task=dataclasses.replace(cfg.task, observation_groups=reference))
    groups = cfg.task.observations
    assert groups["policy"].noise and groups["policy"].history_length == 3
    assert not groups["estimator_target"].noise and groups["estimator_target"].terms[0].name == "base_lin_vel"
    assert [t.name for t in groups["reference"].terms] == ["joint_pos_rel"]
    assert cfg.task.history_length == 1 and cfg.task.estimator_obs == [] and cfg.task.observation_groups == {}
    # An old field over a new-form group (an old-form file on top of a shipped one) replaces its terms
    # and keeps its other settings, as a later file's value does.
    replaced = dataclasses.replace(cfg.task, policy_obs=[ObsTerm(name="joint_vel")])
    assert [t.name for t in replaced.observations["policy"].terms] == ["joint_vel"]
    assert replaced.observations["policy"].noise and replaced.observations["policy"].history_length == 3


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("task.observations.policy.history_length=0", "history_length must be >= 1"),
        ("task.observations.policy.shape=[3,4]", "shape is \\[C, H, W\\]"),
        (
            "task.observations.policy.terms.0.name=no_such_term",
            "unknown observation term 'no_such_term' in task.obs",
        ),
    ],
)
def test_a_bad_group_is_a_one_line_error(override: str, match: str) -> None:
    with pytest.raises(UserError, match=match) as err:
        make_env(tiny(override))
    assert "\n" not in str(err.value)


def test_a_task_without_a_policy_group_or_with_an_empty_group_is_refused() -> None:
    with pytest.raises(UserError, match="task.observations.extra has no terms"):
        make_env(with_groups(tiny(), extra=ObsGroup(noise=True)))
    cfg = tiny()
    cfg.task.observations.pop("policy")
    with pytest.raises(UserError, match="no policy group"):
        make_env(cfg)


# ----- the env builds every declared group -----
def test_noise_is_a_setting_of_each_group() -> None:
    noisy_terms = [ObsTerm(name="joint_pos_rel", noise=0.5), ObsTerm(name="base_ang_vel")]
    cfg = with_groups(
        tiny(),
        noisy=ObsGroup(terms=noisy_terms, noise=True),
        clean=ObsGroup(terms=noisy_terms, noise=False),
    )
    env = make_env(cfg)
    obs = env.get_observations()
    clean = env.observe_group("clean")
    assert torch.equal(obs["clean"], clean)
    delta = (obs["noisy"] - clean).abs()
    j = env.num_actions
    assert delta[:, :j].max() > 0.05 and delta[:, :j].max() <= 0.5 + 1e-6
    assert torch.equal(obs["noisy"][:, j:], clean[:, j:]), "a term without noise is untouched"
    env.add_noise = False
    assert torch.equal(env.get_observations()["noisy"], clean)


def test_a_discriminator_reads_state_pairs_from_a_two_frame_history() -> None:
    # AMP's (s, s'): a group with history_length 2 gives `<name>_history` = [previous, current].
    amp = ObsGroup(terms=[ObsTerm(name="joint_pos_rel"), ObsTerm(name="base_ang_vel")], history_length=2)
    cfg = with_groups(tiny("task.episode_length_s=0.2"), amp=amp)
    env = make_env(cfg)
    width = env.num_actions + 3
    first = env.get_observations()
    # A fresh episode's pair is its first state twice.
    assert torch.equal(first["amp_history"], torch.cat([first["amp"], first["amp"]], dim=-1))
    previous = first["amp"]
    saw_final = False
    gen = torch.Generator().manual_seed(1)
    for _ in range(12):
        obs, _, done, extras = env.step(0.3 * torch.randn(env.num_envs, env.num_actions, generator=gen))
        assert obs["amp_history"].shape == (env.num_envs, 2 * width)
        going = done == 0
        torch.testing.assert_close(obs["amp_history"][going, :width], previous[going], rtol=0, atol=0)
        torch.testing.assert_close(obs["amp_history"][:, width:], obs["amp"], rtol=0, atol=0)
        reset = ~going
        torch.testing.assert_close(obs["amp_history"][reset, :width], obs["amp"][reset], rtol=0, atol=0)
        if "final_observation" in extras:  # the ended episode's last pair: (s_{T-1}, s_T)
            ids = extras["final_observation_ids"]
            final = extras["final_observation"]
            torch.testing.assert_close(final["amp_history"][:, :width], previous[ids], rtol=0, atol=0)
            torch.testing.assert_close(final["amp_history"][:, width:], final["amp"], rtol=0, atol=0)
            saw_final = True
        previous = obs["amp"]
    assert saw_final


def _sloped_ground(env) -> None:
    """Terrain heights that vary along x and y (so a transposed or mirrored map shows)."""
    env.terrain.height_at = lambda xy: 0.1 * xy[..., 0] + 0.02 * xy[..., 1] ** 2


def test_a_2d_group_is_the_height_scan_as_an_h_by_w_map() -> None:
    cfg = tiny(
        "task.height_scan.size_x_m=0.6", "task.height_scan.size_y_m=0.4", "task.height_scan.resolution_m=0.2"
    )
    # x: -0.3, -0.1, 0.1, 0.3 (H = 4, forward); y: -0.2, 0, 0.2 (W = 3, left).
    terms = [ObsTerm(name="height_scan"), ObsTerm(name="height_scan", scale=2.0)]
    cfg = with_groups(cfg, height_map=ObsGroup(terms=terms, shape=[2, 4, 3], history_length=3))
    env = make_env(cfg)
    _sloped_ground(env)
    steps(env, 3)
    obs = env.get_observations()
    hmap = obs["height_map"]
    assert hmap.shape == (env.num_envs, 2, 4, 3)  # (N, C, H, W), as rsl-rl's CNNModel reads it
    base, yaw = env.base_pos.double(), quat.yaw_angle(env.base_quat)
    offset = cfg.task.height_scan.offset_m
    for n in range(env.num_envs):
        c, s = math.cos(float(yaw[n])), math.sin(float(yaw[n]))
        for i, px in enumerate([-0.3, -0.1, 0.1, 0.3]):
            for j, py in enumerate([-0.2, 0.0, 0.2]):
                x = float(base[n, 0]) + c * px - s * py
                y = float(base[n, 1]) + s * px + c * py
                want = float(base[n, 2]) - (0.1 * x + 0.02 * y * y) - offset
                assert float(hmap[n, 0, i, j]) == pytest.approx(want, abs=1e-6)
                assert float(hmap[n, 1, i, j]) == pytest.approx(2.0 * want, abs=2e-6)
    # The map is the flat scan's points, row by row (x major), one channel per term.
    flat = env.observe_group("height_map")
    torch.testing.assert_close(hmap.reshape(env.num_envs, -1), flat, rtol=0, atol=0)
    # Its history stacks the frames' channels, oldest first: (N, 3 * C, H, W).
    history = obs["height_map_history"]
    assert history.shape == (env.num_envs, 6, 4, 3)
    torch.testing.assert_close(history[:, 4:], hmap, rtol=0, atol=0)
    obs = steps(env, 1)[0]
    torch.testing.assert_close(obs["height_map_history"][:, 2:4], hmap, rtol=0, atol=0)


def test_rsl_rl_cnn_model_reads_a_2d_group_beside_the_flat_policy_group() -> None:
    from rsl_rl.models import CNNModel

    cfg = with_groups(tiny(), height_map=ObsGroup(terms=[ObsTerm(name="height_scan")], shape=[1, 17, 11]))
    env = make_env(cfg)
    obs = env.get_observations()
    cnn = {"output_channels": [4], "kernel_size": 3, "global_pool": "avg"}
    model = CNNModel(obs, {"actor": ["policy", "height_map"]}, "actor", env.num_actions, [32], cnn_cfg=cnn)
    assert model.obs_groups_2d == ["height_map"] and model.obs_channels_2d == [1]
    assert tuple(model.obs_dims_2d[0]) == (17, 11)
    assert model(obs).shape == (env.num_envs, env.num_actions)


def test_a_2d_group_whose_terms_do_not_fill_the_grid_is_refused() -> None:
    cfg = with_groups(tiny(), bad=ObsGroup(terms=[ObsTerm(name="height_scan")], shape=[1, 10, 10]))
    with pytest.raises(
        UserError, match="task.observations.bad.shape \\[1, 10, 10\\]: its terms give \\[187\\]"
    ):
        make_env(cfg)
    mixed = [ObsTerm(name="height_scan"), ObsTerm(name="base_ang_vel")]
    cfg = with_groups(tiny(), bad=ObsGroup(terms=mixed, shape=[2, 17, 11]))
    with pytest.raises(UserError, match="not whole 17x11 channels"):
        make_env(cfg)
    # A deployed policy reads a flat policy group: the contract has no 2-D form.
    from legged_rl.export.onnx_export import build_contract

    cfg = tiny("task.observations.policy.shape=[33,1,1]")  # its 33 values as 1 x 1 channels
    with pytest.raises(UserError, match="no 2-D observation"):
        build_contract(cfg, make_env(cfg))


# ----- FB's backward group is a declaration -----
def test_the_fb_task_declares_its_backward_group_instead_of_overriding_the_core() -> None:
    for method in ("_observations", "_check_obs_terms", "_observe", "get_observations", "_term_widths"):
        assert method not in vars(FBTask), method
    cfg = compose_config(["task=fb_tiny_quad", "num_envs=4"])
    assert "backward" in cfg.task.observations and not cfg.task.observations["backward"].noise
    env = make_env(cfg)
    obs = env.get_observations()
    torch.testing.assert_close(obs["backward"], env.backward_observation(), rtol=0, atol=0)
    assert env.backward_widths == env.term_widths(cfg.task.group_terms("backward"))
    noisy = dataclasses.replace(cfg.task.observations["backward"], noise=True)
    with pytest.raises(UserError, match="noise-free"):
        make_env(with_groups(cfg, backward=noisy))
    cfg.task.observations.pop("backward")
    with pytest.raises(UserError, match="needs task.observations.backward"):
        make_env(cfg)


# ----- the shared terms run the same on torch, numpy and JAX -----
class NumpyMirror:
    """A torch state (an env, its SimTruth, its motion reference) with every tensor as numpy."""

    def __init__(self, state) -> None:
        self._state = state

    def __getattr__(self, name: str):
        value = getattr(self._state, name)
        if isinstance(value, torch.Tensor):
            return value.numpy()
        if name == "motion":
            return NumpyMirror(value)
        if name == "ground_height":
            return lambda xy: value(torch.from_numpy(np.asarray(xy))).numpy()
        return value


@pytest.fixture(scope="module")
def stepped_env():
    # The G1 legs task: its policy reads the gait clock too.
    cfg = compose_config(["task=velocity_flat_g1_legs", "num_envs=4", "task.height_scan.size_x_m=0.4"])
    env = make_env(cfg)
    _sloped_ground(env)
    steps(env, 4, scale=0.2)
    return env


@pytest.mark.parametrize(
    "name", sorted(n for n, t in TERMS.items() if t.command not in ("motion", "motion_window"))
)
def test_every_deployable_term_gives_torch_and_numpy_the_same_numbers(stepped_env, name: str) -> None:
    # Every registered term is in here by itself: a new one that reads state the numpy side cannot
    # give fails. (Motion terms: tests/test_tracking_eval.py's lockstep runs them on a tracker; the
    # window terms: tests/test_motion_window.py's lockstep.)
    torch_value = TERMS[name](stepped_env).numpy()
    numpy_value = TERMS[name](NumpyMirror(stepped_env))
    assert isinstance(numpy_value, np.ndarray) and numpy_value.shape == torch_value.shape
    # One code path; numpy's and torch's sin/cos may round the last bit differently.
    np.testing.assert_allclose(numpy_value, torch_value, rtol=0, atol=1e-12)


# hand_height and key_body_pos_b read a task's own bodies (FB's hands, AMP's key bodies); the AMP
# test compares key_body_pos_b between the env and a clip.
@pytest.mark.parametrize("name", sorted(set(privileged.TERMS) - {"hand_height", "key_body_pos_b"}))
def test_every_shared_privileged_term_gives_torch_and_numpy_the_same_numbers(stepped_env, name: str) -> None:
    torch_value = obs_terms.ALL_TERMS[name](stepped_env).numpy()
    numpy_value = privileged.TERMS[name](NumpyMirror(SimTruth(stepped_env)))
    assert isinstance(numpy_value, np.ndarray) and numpy_value.shape == torch_value.shape
    np.testing.assert_allclose(numpy_value, torch_value, rtol=0, atol=1e-12)


def test_the_evaluator_runs_the_shared_privileged_terms_on_its_robot_state(stepped_env) -> None:
    """The evaluator's privileged terms are the shared ones, and its `RobotState` (one robot, numpy)
    gives them what the env gives them: the same numbers."""
    from legged_rl.eval import observations as eval_obs

    env, n = stepped_env, 1
    ground = NumpyMirror(SimTruth(env)).ground_height
    state = eval_obs.RobotState(
        qpos=env.qpos[n].numpy(),
        qvel=env.qvel[n].numpy(),
        root_qpos=env.root_qpos,
        root_dof=env.root_dof,
        joint_qpos_adr=env.qpos_idx.numpy(),
        joint_dof_adr=env.dof_idx.numpy(),
        default_joint_pos=env.default_joint_pos.numpy(),
        command=env.velocity_command[n].numpy(),
        last_action=env.last_action[n].numpy(),
        foot_forces=env.sensordata[n, env.foot_contact_idx].numpy(),
        contact_threshold_n=env.robot_cfg.contact_threshold_n,
        scan_points=env.height_scan_points.numpy(),
        scan_offset_m=env.task_cfg.height_scan.offset_m,
        ground_height=ground,
    )
    for name in ("base_lin_vel", "base_height", "foot_contact", "height_scan"):
        assert eval_obs.ALL_TERMS[name] is getattr(privileged, name)
        np.testing.assert_allclose(
            eval_obs.ALL_TERMS[name](state), obs_terms.ALL_TERMS[name](env)[n].numpy(), rtol=0, atol=1e-12
        )


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


QUAT_FUNCTIONS = {
    "rotate_inverse": lambda xp, q, v: quat.rotate_inverse(q, v),
    "rotate": lambda xp, q, v: quat.rotate(q, v),
    "gravity_in_body": lambda xp, q, v: quat.gravity_in_body(q),
    "quat_multiply": lambda xp, q, v: quat.quat_multiply(q, xp.flip(q, axis=0)),
    "quat_to_matrix": lambda xp, q, v: quat.quat_to_matrix(q),
    "rotation_matrix_first_two_columns": lambda xp, q, v: quat.rotation_matrix_first_two_columns(q),
    "yaw_only": lambda xp, q, v: quat.yaw_only(q),
    "quat_error_angle": lambda xp, q, v: quat.quat_error_angle(q, xp.flip(q, axis=0)),
    "quat_to_axis_angle": lambda xp, q, v: quat.quat_to_axis_angle(q),
    "slerp": lambda xp, q, v: quat.slerp(q, xp.flip(q, axis=0), 0.3),
    "quat_normalize": lambda xp, q, v: quat.quat_normalize(2.0 * q),
}


@pytest.mark.parametrize("name", sorted(QUAT_FUNCTIONS))
def test_each_quaternion_helper_is_one_function_for_numpy_torch_and_jax(name: str) -> None:
    import jax
    import jax.numpy as jnp

    q, v = _random_quats(64), np.random.default_rng(1).normal(size=(64, 3))
    fn = QUAT_FUNCTIONS[name]
    with_numpy = fn(array_api_compat.numpy, q, v)
    with_torch = fn(array_api_compat.torch, torch.from_numpy(q), torch.from_numpy(v)).numpy()
    # One code path; numpy's and torch's sin/atan2/sqrt may round the last bit differently.
    np.testing.assert_allclose(with_torch, with_numpy, rtol=0, atol=1e-14)
    with jax.enable_x64(True):
        with_jax = np.asarray(fn(jnp, jnp.asarray(q), jnp.asarray(v)))
    np.testing.assert_allclose(with_jax, with_numpy, rtol=0, atol=1e-14)


def test_quaternion_helpers_against_hand_computed_values() -> None:
    yaw90 = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(quat.rotate(yaw90, x), y, atol=1e-15)  # x turns into y
    np.testing.assert_allclose(quat.rotate_inverse(yaw90, y), x, atol=1e-15)  # y is the body's x
    assert quat.yaw_angle(yaw90) == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(quat.quat_to_axis_angle(yaw90), [0, 0, math.pi / 2], atol=1e-15)
    np.testing.assert_allclose(quat.quat_to_matrix(yaw90), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    pitch = np.array([math.cos(0.2), 0.0, math.sin(0.2), 0.0])  # 0.4 rad nose down about y
    np.testing.assert_allclose(quat.gravity_in_body(pitch), [math.sin(0.4), 0.0, -math.cos(0.4)], atol=1e-15)
    np.testing.assert_allclose(quat.yaw_only(quat.quat_multiply(yaw90, pitch)), yaw90, atol=1e-15)
    assert quat.quat_error_angle(yaw90, -yaw90) == pytest.approx(0.0, abs=1e-12)  # q and -q: one rotation
