# drapesim developer commands. `make demo` and `make test` work on a fresh machine:
# both depend on `setup`, which creates .venv and installs drapesim with its test extras.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.drapesim-installed

.PHONY: setup demo demo-characterise test lint examples clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job on its built-in default: the hemisphere reference case (two NCF plies,
# spec §5.2) at the default element size, results and plots in results/hemisphere
# (--overwrite: a second `make demo` replaces the first one's results).
demo: setup
	$(BIN)/drapesim form --out results/hemisphere --overwrite

# The calibration of the example picture-frame campaign (synthetic data).
demo-characterise: setup
	$(BIN)/drapesim characterise examples/picture_frame/manifest.toml --out results/characterise --overwrite

test: setup
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check .

# Regenerate the synthetic example data set (deterministic: fixed seed).
examples: setup
	$(BIN)/python examples/picture_frame/generate.py

clean:
	rm -rf $(VENV) results .pytest_cache .ruff_cache
