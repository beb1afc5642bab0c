# legged_rl: `make train` trains, exports and evaluates the default task; `make test` runs the suite,
# `make test-fast` the quick part of it (no training, no subprocesses) while working.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
RUN_DIR ?= runs/quickstart-$(shell date +%Y%m%d-%H%M%S)

.PHONY: install train test test-fast test-all lint format clean

$(BIN)/legged-rl: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# MuJoCo 3's one wheel and MuJoCo 4's split ones share files: upgrading a venv of MuJoCo 3 in
	# place leaves `mujoco` without its core, so an older MuJoCo (and mjbatch) goes first.
	$(BIN)/python -c "import mujoco, sys; sys.exit(int(mujoco.__version__ < '4'))" 2>/dev/null \
		|| $(BIN)/pip uninstall --quiet --yes mujoco mjbatch mujoco-mjx 2>/dev/null || true
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

install: $(BIN)/legged-rl

# Train the default task (TinyQuad, flat ground, a few minutes on 2 cores), export, evaluate.
train: install
	$(BIN)/legged-rl train run_dir=$(RUN_DIR)
	$(BIN)/legged-rl export $(RUN_DIR)
	$(BIN)/legged-rl eval $(RUN_DIR)/policy.onnx
	$(BIN)/legged-rl plot $(RUN_DIR)

# The suite CI runs (.ci/run): everything, the `slow` tests included: unit tests, every-task smoke
# tests, learning runs. Two workers (pytest-xdist), a test file each at a time, one torch thread
# each: on 2 cores about half the time of one worker, without the two oversubscribing the cores.
test: install
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=15

# Unit and lockstep tests only, under 3 minutes on 2 cores: the tests marked `slow` (training,
# subprocesses, MJX compiles, long evaluations) are left out; tests/conftest.py fails an unmarked test
# that trains or starts a process.
test-fast: install
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -m "not slow" --durations=10

lint: install
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

format: install
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
