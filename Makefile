# Two commands on a fresh machine: `make run` (venv, install, main job) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out

.PHONY: run test venv models bench lint clean system-deps

$(BIN)/tensegrity-mj: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,dask,perf,gym,engines,flight]'
	@touch $@

venv: $(BIN)/tensegrity-mj

# Headless rendering needs EGL or OSMesa; installs the Debian packages when they are missing.
system-deps:
	@bash .ci/system-deps.sh

# The main job on the paper's defaults: models, statics (both variants, Fig. 3), controller
# bounds, trims, the experiments on MuJoCo (Figs 4-11), the validation report, a video and
# $(OUT)/index.md (the paper's claims beside our numbers). Exit status 1 if a check fails.
run: venv
	@bash .ci/system-deps.sh
	$(BIN)/tensegrity-mj reproduce -o $(OUT)

test: venv
	@bash .ci/system-deps.sh
	$(BIN)/python -m pytest

models: venv
	$(BIN)/tensegrity-mj generate -o models/tensegrity_simulator.xml --scene

bench: venv
	$(BIN)/python benchmarks/run.py

lint: venv
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .hypothesis
