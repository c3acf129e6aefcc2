# museum_lab — every target builds/refreshes the local virtualenv first, so a fresh clone needs
# nothing but `make figures` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
EXTRAS ?= dev

# `make figures EPISODES=4 STEPS=3000` runs a quick, smaller version (separate output dirs);
# FORCE=1 recomputes every job (replacing another config's results in its folder);
# VERBOSE=1 prints the figures' full tables too (they are in the files either way);
# MARGIN=0.1 sets the claims' equivalence margin (a fraction of the baseline's mean; default 0.05).
EPISODES ?=
STEPS    ?=
FORCE    ?=
VERBOSE  ?=
MARGIN   ?=
SMALL := $(if $(EPISODES),episodes=$(EPISODES)) $(if $(STEPS),steps=$(STEPS))
ROBUSTNESS  := robustness_search robustness_readings robustness_tracking search_comm museum_memory_designs

.PHONY: help venv test test-full test-cluster figures robustness bench clean-cache clean-outputs clean

help:  ## list targets
	@grep -E '^[a-z-]+:.*##' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-14s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[$(EXTRAS)]'
	touch $@

venv: $(STAMP)  ## create/refresh .venv with the package installed editable

# The default suite on two pytest-xdist workers (1.7 x faster than one process on this 2-core
# machine, measured); tests that share a file in conf/ stay on one worker (`--dist loadgroup`).
TEST_WORKERS ?= 2

test: $(STAMP)  ## default test suite (a few minutes on 2 cores; TEST_WORKERS=0 runs it in one process)
	$(BIN)/python -m pytest -q $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadgroup)

test-full: $(STAMP)  ## everything, including slow kill/resume and 1000-example property tests
	$(BIN)/python -m pytest -q -m ''

# Ray pins cloudpickle<3 and the Optuna sweeper optuna<3 / SQLAlchemy<2: their own venv, never .venv.
CLUSTER_VENV ?= .venv-cluster
test-cluster:  ## Ray launcher + Optuna sweeper tests in .venv-cluster (installs .[dev,ray,tune] there)
	$(MAKE) venv VENV=$(CLUSTER_VENV) EXTRAS=dev,ray,tune
	$(CLUSTER_VENV)/bin/python -m pytest -q -m cluster

# museum_lab.reproduce: the sweeps of the figures' experiments on one pool of workers, each as `python -m
# museum_lab +experiment=E $(SMALL) -m` would run it (same job folders and files), then `python -m
# museum_lab.figures`, in one process: one start-up and one pool instead of one per sweep and figures.
figures: $(STAMP)  ## the paper's three sweeps and Fig. 6's (resuming; FORCE=1 recomputes), then Fig. 3-6 and claims.md in outputs/figures
	$(BIN)/python -m museum_lab.reproduce $(if $(EPISODES),--episodes $(EPISODES)) $(if $(STEPS),--steps $(STEPS)) $(if $(FORCE),--force) $(if $(MARGIN),--equivalence-margin $(MARGIN)) $(if $(VERBOSE),--verbose)

robustness: $(STAMP)  ## the claims under each interpretation (resuming; FORCE=1 recomputes): outputs/figures/robustness.{csv,md,png}
	$(BIN)/python -m museum_lab.sweep $(addprefix +experiment=,$(ROBUSTNESS)) $(SMALL) $(if $(FORCE),force=true)
	$(BIN)/python -m museum_lab.robustness $(if $(EPISODES),--episodes $(EPISODES)) $(if $(STEPS),--steps $(STEPS)) $(if $(MARGIN),--equivalence-margin $(MARGIN)) $(if $(VERBOSE),--verbose)

bench: $(STAMP)  ## kernel benchmark table (python -m museum_lab.bench)
	$(BIN)/python -m museum_lab.bench

clean-cache:  ## delete numba's on-disk caches (after edits or a killed compile)
	find museum_lab examples -name '__pycache__' -type d -prune -exec rm -rf {} + 2>/dev/null || true
	rm -rf museum_lab/.numba_cache
	$(if $(MUSEUM_LAB_CACHE_DIR),find '$(MUSEUM_LAB_CACHE_DIR)' -type f -name '*.nb[ic]*' -delete)
	$(if $(NUMBA_CACHE_DIR),find '$(NUMBA_CACHE_DIR)' -type f -name '*.nb[ic]*' -delete)

clean-outputs:  ## delete all results (keeps outputs/README.md)
	find outputs -mindepth 1 ! -name README.md -exec rm -rf {} + 2>/dev/null || true

clean: clean-cache  ## remove caches and the virtualenv
	rm -rf $(VENV) .pytest_cache .hypothesis
