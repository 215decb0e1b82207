# Two commands on a fresh machine: `make run` (venv, install, main job) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out
# What make installs: the package with these extras, at the exact versions of the constraints
# file (users installing from pyproject.toml get ranges). `make test` checks them first.
EXTRAS := test,dask,perf,gym,engines,flight
PINS := .ci/constraints.txt

.PHONY: run test test-fast venv models bench lint typecheck lock check-pins clean system-deps

$(BIN)/tensegrity-mj: pyproject.toml $(PINS)
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c $(PINS) -e '.[$(EXTRAS)]'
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

test: venv check-pins
	@bash .ci/system-deps.sh
	$(BIN)/python -m pytest

# The edit-test loop: every test but those marked slow (about a minute on two cores; `make test`
# runs them all).
test-fast: venv
	@bash .ci/system-deps.sh
	$(BIN)/python -m pytest -m "not slow"

# The installed versions are the pinned ones (a fresh machine gets what was validated).
check-pins: venv
	@$(BIN)/python .ci/check_pins.py $(PINS) $(EXTRAS)

# A deliberate upgrade: write the .venv's versions as the new pins (then `make models`, validate, commit).
lock: venv
	@{ grep '^#' $(PINS); $(BIN)/pip freeze --exclude-editable --all | grep -v '^pip==' | LC_ALL=C sort -f; } > $(PINS).new
	@mv $(PINS).new $(PINS)
	@$(BIN)/python .ci/check_pins.py $(PINS) $(EXTRAS)

models: venv
	$(BIN)/tensegrity-mj generate -o models/tensegrity_simulator.xml --scene
	$(BIN)/tensegrity-mj generate --base stewart -o models/stewart_platform.xml --scene

bench: venv
	$(BIN)/python benchmarks/run.py

# ruff's checks and its formatter (line length 100, pyproject.toml [tool.ruff])
lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# mypy on the three packages, configured in pyproject.toml ([tool.mypy])
typecheck: venv
	$(BIN)/mypy

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .hypothesis .mypy_cache
