# The two commands of the README: `make main` (set up, then run the whole pipeline) and
# `make test` (set up, then run the whole test suite). `make setup` alone builds .venv/.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: setup main test bench clean-venv

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# the CPU build of torch first, so no other requirement pulls a CUDA build
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

main: setup
	$(BIN)/study main

test: setup
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/python -m study.bench.sim_speed

clean-venv:
	rm -rf $(VENV)
