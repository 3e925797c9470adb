# All set-up happens here: `make demo` and `make test` work on a fresh machine.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
# The CPU build of torch is on disk for this exact version; install it first so that
# the package's open range (torch>=2.3) is already satisfied and no CUDA build is pulled.
TORCH   := torch==2.13.0
# pyproject.toml keeps open ranges for library users; the make targets and CI install the
# exact versions the test suite last passed on (regenerate with `make constraints`).
CONSTRAINTS := constraints.txt
PIP     := $(BIN)/pip install -q -c $(CONSTRAINTS)
# Every extra of pyproject.toml: `make constraints` pins them all (add new extras here).
EXTRAS  := dev,fast,peers,tensorboard,ray
LOCK_VENV := .venv-constraints

.PHONY: install demo test test-fast bench coverage reproduce clean constraints

$(STAMP): pyproject.toml $(CONSTRAINTS)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(PIP) $(TORCH)
	$(PIP) -e ".[dev,fast]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	OMP_NUM_THREADS=1 $(BIN)/pursuit-marl demo --out demo

# every test, on two cores (pytest-xdist): before a commit, and in CI (.ci/run). loadgroup keeps the tests
# of one xdist_group on one worker (those of tests/test_experiments.py that share its trained fig5 runs)
test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadgroup

# the edit loop: every test but those marked slow (they train for more than a few seconds, start
# processes or run Ray), also on two cores; `make test` runs those too
test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not slow"

# line coverage of the world (src/pursuit_marl/env) by its own tests; fails under 95%. The compiled
# kernels run as plain Python here (NUMBA_DISABLE_JIT), so that their lines are traced and checked too.
ENV_TESTS := tests/test_golden.py tests/test_reference_parity.py tests/test_reference_rules.py \
	tests/test_env_invariants.py tests/test_env_sync.py tests/test_env_state.py tests/test_pettingzoo.py \
	tests/test_vector_env.py tests/test_config.py
coverage: $(STAMP)
	NUMBA_DISABLE_JIT=1 $(BIN)/python -m pytest -q --cov=pursuit_marl.env --cov-report=term-missing \
		--cov-fail-under=95 $(ENV_TESTS)

bench: $(STAMP)
	$(PIP) -e ".[peers]"
	OMP_NUM_THREADS=1 $(BIN)/python benchmarks/env_throughput.py
	OMP_NUM_THREADS=1 $(BIN)/python benchmarks/sb3_throughput.py
	$(BIN)/python benchmarks/train_throughput.py

# Re-pin: a throw-away venv resolves pyproject.toml's open ranges (every extra) afresh, the test
# suite must pass in it, and only then are its versions written to constraints.txt (then checked
# by tests/test_install.py, which compares the old pins with the venv and so runs last).
constraints:
	rm -rf $(LOCK_VENV)
	$(PY) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/pip install -q --upgrade pip
	$(LOCK_VENV)/bin/pip install -q $(TORCH)
	$(LOCK_VENV)/bin/pip install -q -e ".[$(EXTRAS)]"
	$(LOCK_VENV)/bin/python -m pytest -q -p no:cacheprovider --ignore tests/test_install.py
	$(LOCK_VENV)/bin/python tools/write_constraints.py --out $(CONSTRAINTS)
	$(LOCK_VENV)/bin/python -m pytest -q -p no:cacheprovider tests/test_install.py
	rm -rf $(LOCK_VENV)
	$(MAKE) install

clean:
	rm -rf $(VENV) $(LOCK_VENV) demo .pytest_cache
