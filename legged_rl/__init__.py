"""legged_rl: GPU-free reinforcement learning for legged robots on MuJoCo.

Import layers, lowest first; a module imports only from its own layer or lower ones, and no
imports form a cycle (tests/test_layers.py checks both, counting imports inside functions and
under TYPE_CHECKING):

    core < config < sim < terms < motion < contract < envs < tasks < algorithms < train, export, eval < cli

- core: `errors`, `atomic`, `run_lock`, `checkpoint`, `distributed`, `compat`, `logging`, `terrain`
  (the height-field geometry), this package's `__init__`: tools that know no config.
- config: `config` (the typed settings), `registry` (tasks), `algorithms` (the algorithm registry),
  `compose` (Hydra composition, typed by both registries). The registries name the code above them
  as `"module:attr"` strings, resolved when used, so they import none of it.
- sim: the MuJoCo backends and model building. terms: observation and prompt terms.
- motion: clips, their data folder, kinematics and retargeting (read by tasks and the evaluator).
- contract: the policy contract's schema, read by the env's commands, the exporter and the evaluator.
- envs: the env core, its backends, commands, randomisation, and the gym and brax adapters.
- tasks: the task families (`tasks/`). algorithms: `algos` (DreamWaq, FB) and `models`.
- train, export, eval: training runs, ONNX export, the evaluator; with them `bench` and
  `algos.fb.prompting` (`legged-rl prompt`, which reads a finished run as export and eval do).
- cli: `legged-rl`.
"""

import os

# Headless offscreen rendering by default (software EGL works on machines without a screen).
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
