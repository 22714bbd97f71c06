# The two commands of the README: `make main` (set up, then run the whole pipeline) and
# `make test` (set up, then run the whole test suite). `make setup` alone builds .venv/ (and, as root on
# Debian, installs Xvfb and xdotool for the window tests).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

# Debian packages for the tests that open the participant's window on a real X server.
SYSTEM_PACKAGES := xvfb xdotool

.PHONY: setup system-packages main test bench clean-venv

setup: system-packages $(VENV)/.installed

system-packages:
	@if ! command -v Xvfb >/dev/null || ! command -v xdotool >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian packages: $(SYSTEM_PACKAGES)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	      apt-get install -y -qq --no-install-recommends $(SYSTEM_PACKAGES) >/dev/null; \
	  else \
	    echo "note: Xvfb or xdotool missing (Debian: apt-get install $(SYSTEM_PACKAGES));" \
	         "the real-X window tests will be skipped"; \
	  fi; \
	fi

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
