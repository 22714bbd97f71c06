# The two commands of the README: `make main` (set up, then run the whole pipeline) and
# `make test` (set up, then run the whole test suite). `make setup` alone builds .venv/ (and, as root on
# Debian, installs the system packages the tests use).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

# Debian packages the tests use: Xvfb and xdotool (the participant's window on a real X server);
# Chromium and poppler-utils (the HTML report printed to PDF, its text read back); pdflatex with
# booktabs (the report's LaTeX tables compiled: texlive-latex-recommended is the smallest set that
# has booktabs); slurm-wlm and munge (a single-node Slurm cluster started by the cluster tests).
SYSTEM_PACKAGES := xvfb xdotool chromium poppler-utils texlive-latex-base texlive-latex-recommended fonts-wqy-microhei slurm-wlm munge
# The programs they provide, which `system-packages` checks for (and booktabs.sty).
SYSTEM_PROGRAMS := Xvfb xdotool chromium pdftotext pdflatex slurmctld slurmd sbatch munged mungekey

.PHONY: setup system-packages main test lint bench clean-venv

setup: system-packages $(VENV)/.installed

system-packages:
	@missing=""; for p in $(SYSTEM_PROGRAMS); do command -v $$p >/dev/null || missing="$$missing $$p"; done; \
	if ! kpsewhich booktabs.sty >/dev/null 2>&1; then missing="$$missing booktabs.sty"; fi; \
	if [ ! -f /usr/share/fonts/truetype/wqy/wqy-microhei.ttc ]; then missing="$$missing wqy-microhei.ttc"; fi; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian packages: $(SYSTEM_PACKAGES)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	      apt-get install -y -qq --no-install-recommends $(SYSTEM_PACKAGES) >/dev/null; \
	  else \
	    echo "note: missing$$missing (Debian: apt-get install $(SYSTEM_PACKAGES));" \
	         "the real-X window, report print and LaTeX, and Slurm cluster tests will be skipped"; \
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

# the linter first (ruff, its rules in pyproject.toml), then the tests on two workers, each test
# file on one of them (its module fixtures are built once); a single file or test runs in one
# process as usual: `.venv/bin/python -m pytest -q tests/...`
test: setup lint
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

lint: setup
	$(BIN)/ruff check .

bench: setup
	$(BIN)/python -m study.bench.sim_speed

clean-venv:
	rm -rf $(VENV)
