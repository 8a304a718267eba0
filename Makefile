# biped-mj: two commands from clone to a walking robot.
#   make demo   create .venv, install, run the CPG on the default task (metrics, MP4, Rerun .rrd)
#   make test   create .venv if needed, run the test suite (slow checks: make test-slow)
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# pytest-xdist workers: the suite's tests are independent, and CI has 2 cores
TEST_WORKERS ?= 2

export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test test-slow lint bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# the CPU build on disk: a bare `torch` would pull a several-GB CUDA build
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,ray,gym,rl]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/biped-mj demo --out out

test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS)

test-slow: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) -m slow

lint: $(STAMP)
	$(VENV)/bin/ruff check biped_mj tests benchmarks train eval

bench: $(STAMP)
	$(PY) benchmarks/grid_speed.py
	$(PY) benchmarks/agreement.py

clean:
	rm -rf $(VENV) out .pytest_cache
