# Two commands on a fresh machine: `make run` (venv, install, main job) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out

.PHONY: run test venv models bench lint clean system-deps

$(BIN)/tensegrity-mj: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,dask]'
	@touch $@

venv: $(BIN)/tensegrity-mj

# Headless rendering needs EGL or OSMesa; installs the Debian packages when they are missing.
system-deps:
	@bash .ci/system-deps.sh

# The main job on the paper's defaults, with what exists so far: model, statics (both
# variants, Fig. 3), controller bounds, and the six experiments on MuJoCo with their plots.
EXPERIMENTS := elevator flap throttle robust-nominal robust-plus robust-minus
run: venv
	mkdir -p $(OUT)/runs $(OUT)/figures
	$(BIN)/tensegrity-mj generate -o $(OUT)/tensegrity_simulator.xml --scene
	$(BIN)/tensegrity-mj design
	$(BIN)/tensegrity-mj statics --model paper --json > $(OUT)/statics_paper.json
	$(BIN)/tensegrity-mj statics --model rigid --json > $(OUT)/statics_rigid.json
	$(BIN)/tensegrity-mj continuation --mass-max 300 -o $(OUT)/figures/fig3_continuation.png
	$(BIN)/tensegrity-mj bounds
	$(BIN)/tensegrity-mj bounds --json > $(OUT)/bounds.json
	for e in $(EXPERIMENTS); do \
	  $(BIN)/tensegrity-mj simulate $$e -o $(OUT)/runs/$$e.npz --summary-json $(OUT)/runs/$$e.json \
	    --plot $(OUT)/figures || exit 1; \
	done
	$(BIN)/tensegrity-mj robustness-figure -o $(OUT)/figures/fig11_robustness.png

test: venv
	$(BIN)/python -m pytest

models: venv
	$(BIN)/tensegrity-mj generate -o models/tensegrity_simulator.xml --scene

bench: venv
	$(BIN)/python benchmarks/run.py

lint: venv
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .hypothesis
