# Every target bootstraps .venv/ on a fresh clone: only python3.11, pip and make are needed.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export OPENBLAS_NUM_THREADS ?= 1
export DIFFPROCAM_DATA ?= $(abspath ../shared/data)
export JAX_COMPILATION_CACHE_DIR ?= $(abspath .cache/jax)

.PHONY: install test demo bench experiments lint clean

install: $(STAMP)

# pyproject.toml states compatible ranges; constraints.txt pins the exact versions the tests run against.
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]' -c constraints.txt
	@echo 'compiling the forward warp (numba caches it on disk; about a minute, once) ...'
	$(PY) -c 'import diffprocam.render; diffprocam.render.compile_warp()'
	touch $(STAMP)

test: $(STAMP)
	@# pytest exits 5 when it collected nothing: report that as a failure, not a pass.
	$(PY) -m pytest -q; rc=$$?; if [ $$rc -eq 5 ]; then echo 'make test: pytest collected no tests' >&2; exit 1; fi; exit $$rc

demo: $(STAMP)
	$(VENV)/bin/diffprocam demo --out out/demo

bench: $(STAMP)
	$(PY) -m bench

# The error-model and calibration studies: each rewrites its report experiments/NAME.md and the PNGs beside
# it (about 16 minutes on 2 cores). QUICK=1 runs the CI-sized versions into out/experiments instead, so that
# the recorded reports stay as they are.
EXPERIMENTS_OUT = $(if $(QUICK),out/experiments,experiments)
experiments: $(STAMP)
	$(PY) -m experiments.error_models_procam $(if $(QUICK),--quick) --out $(EXPERIMENTS_OUT)
	$(PY) -m experiments.error_models_projection_mapping $(if $(QUICK),--quick) --out $(EXPERIMENTS_OUT)
	$(PY) -m experiments.trifocal_accuracy $(if $(QUICK),--quick) --out $(EXPERIMENTS_OUT)
	$(PY) -m experiments.corner_detector_error $(if $(QUICK),--quick) --out $(EXPERIMENTS_OUT)
	$(PY) -m experiments.error_models_images $(if $(QUICK),--quick) --out $(EXPERIMENTS_OUT)
	$(PY) -m experiments.kamino410_cross_validation --simulated --out $(EXPERIMENTS_OUT)

lint: $(STAMP)
	$(VENV)/bin/ruff check diffprocam runtime tests bench experiments
	$(VENV)/bin/ruff format --check diffprocam runtime tests bench experiments

clean:
	rm -rf $(VENV) out .cache
