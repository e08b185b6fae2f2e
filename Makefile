# rlpomcp: every target creates the virtual environment when it is missing.
PY      ?= $(shell command -v python3.11 || command -v python3)
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
NAME    ?= quickstart
SIZE    ?= paper
ARGS    ?=
PYTEST_ARGS ?=

.PHONY: setup test test-slow lint bench experiment report mlflow-ui clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

setup: $(STAMP) ## create .venv and install rlpomcp with its pinned dependencies

test: $(STAMP) ## the test suite (slow tests deselected)
	RAY_AUTH_MODE=disabled $(BIN)/python -m pytest -q $(PYTEST_ARGS)

test-slow: $(STAMP) ## only the slow tests
	RAY_AUTH_MODE=disabled $(BIN)/python -m pytest -q -m slow $(PYTEST_ARGS)

lint: $(STAMP) ## ruff: lint and formatting
	$(BIN)/ruff check rlpomcp benchmarks tests scripts
	$(BIN)/ruff format --check rlpomcp benchmarks tests scripts

bench: $(STAMP) ## benchmark figures as JSON (benchmarks/, run from the checkout)
	$(BIN)/python -m benchmarks planner --scenario all --json
	RAY_AUTH_MODE=disabled $(BIN)/python -m benchmarks train --json

experiment: $(STAMP) ## train and evaluate tune_configs/$(NAME).yaml (ARGS: more flags, e.g. ARGS=--resume)
	RAY_AUTH_MODE=disabled $(BIN)/rlpomcp experiment $(NAME) $(ARGS)

report: $(STAMP) ## evaluate every trained policy of runs/$(NAME) at SIZE (paper) and write report.md (ARGS: more flags)
	$(BIN)/rlpomcp report $(NAME) --size $(SIZE) $(ARGS)

mlflow-ui: $(STAMP) ## the MLflow dashboard of mlruns/ on 127.0.0.1:5000, printing each experiment's runs-table address
	$(BIN)/rlpomcp mlflow-ui $(ARGS)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
