# The two commands a new user runs (README, "Quick start"):
#   make run    -> set up and train the embedded default (synthetic data, CPU, minutes)
#   make test   -> set up and run the test suite
PYTHON ?= python3
VENV ?= .venv
# The exact CPU wheel lies on the project's development machines (pip finds it through
# PIP_FIND_LINKS); elsewhere the same pin resolves to PyPI's normal (CUDA) build.
# Override with `make TORCH=torch` to keep whatever torch pip would pick.
TORCH ?= torch==2.13.0
BIN := $(VENV)/bin

.PHONY: venv run test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install "$(TORCH)"
	$(BIN)/python -m pip install -e ".[dev,launchers]"
	touch $@

# The test set-up adds the viewer extra (rerun-sdk, ~500 MB), so that the recording's tests
# run in CI; `make run` and a plain install stay without it.
$(VENV)/.viewer: $(VENV)/.installed
	$(BIN)/python -m pip install -e ".[viewer]"
	touch $@

venv: $(VENV)/.installed

run: venv
	$(BIN)/python -m vo.train

test: venv $(VENV)/.viewer
	$(BIN)/python -m pytest -n 2

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: venv
	$(BIN)/python tools/bench.py

clean:
	rm -rf $(VENV) .pytest_cache
