# legged_rl: `make train` trains, exports and evaluates the default task; `make test` runs the suite.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
RUN_DIR ?= runs/quickstart-$(shell date +%Y%m%d-%H%M%S)

.PHONY: install train test test-all lint format clean

$(BIN)/legged-rl: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

install: $(BIN)/legged-rl

# Train the default task (TinyQuad, flat ground, a few minutes on 2 cores), export, evaluate.
train: install
	$(BIN)/legged-rl train run_dir=$(RUN_DIR)
	$(BIN)/legged-rl export $(RUN_DIR)
	$(BIN)/legged-rl eval $(RUN_DIR)/policy.onnx
	$(BIN)/legged-rl plot $(RUN_DIR)

# The suite CI runs: unit tests, every-task smoke tests and a short learning run.
test: install
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

format: install
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
