# Two entry points (see README): `make reproduce` and `make test`.
# Both create the virtual environment and install the project on a fresh machine.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RAY_STAMP := $(VENV)/.installed-ray
export DVC_NO_ANALYTICS := 1
export MPLBACKEND := Agg
# DVC stages run `python ...`: it must be the project's interpreter.
export PATH := $(abspath $(VENV))/bin:$(PATH)

# Offscreen OpenGL for rendering videos (MuJoCo with MUJOCO_GL=egl: Mesa's EGL, software
# rasteriser on machines without a GPU). Installed with apt-get on Debian when missing; elsewhere
# install the equivalent (or libosmesa6 and MUJOCO_GL=osmesa) by hand.
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1

.PHONY: install install-ray reproduce test lint format bench mutation clean-venv system-packages

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# torch goes first and pinned: the project machines carry the CPU build of 2.13.0 on disk;
# letting the resolver pick torch would download a CUDA build of several GB.
$(STAMP): pyproject.toml | $(BIN)/python
	$(MAKE) --no-print-directory system-packages
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev,media,ur]'
	touch $(STAMP)

system-packages:
	@missing=$$(for p in $(GL_PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null \
	    | grep -q 'install ok installed' || echo $$p; done); \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	    echo "installing $$missing (offscreen OpenGL for videos)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	        --no-install-recommends $$missing; \
	else \
	    echo "warning: missing $$missing (offscreen OpenGL); videos will not render" >&2; \
	fi

install: $(STAMP)

# The optional Ray backend (pyproject extra `ray`): tests need it (the local-vs-Ray identity
# test), `make reproduce` does not.
$(RAY_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[dev,media,ur,ray]'
	touch $(RAY_STAMP)

install-ray: $(RAY_STAMP)

reproduce: install
	$(BIN)/dvc repro

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: install-ray lint
	$(BIN)/pytest

# Mutation testing of the core modules ([tool.mutmut] in pyproject.toml; docs/testing.md):
# resumable (mutmut keeps its state in mutants/), then the score per module.
mutation: install
	$(BIN)/mutmut run --max-children $$(nproc)
	$(BIN)/python benchmarks/tools/mutation_scores.py --markdown docs/mutation-scores.md

format: install
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: install
	for script in benchmarks/*.py; do $(BIN)/python $$script || exit 1; done

clean-venv:
	rm -rf $(VENV)
