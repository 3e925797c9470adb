# All set-up happens here: `make demo` and `make test` work on a fresh machine.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
# The CPU build of torch is on disk for this exact version; install it first so that
# the package's open range (torch>=2.3) is already satisfied and no CUDA build is pulled.
TORCH   := torch==2.13.0

.PHONY: install demo test bench coverage reproduce clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q $(TORCH)
	$(BIN)/pip install -q -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/pursuit-marl demo --out demo

test: $(STAMP)
	$(BIN)/python -m pytest

# line coverage of the world (src/pursuit_marl/env) by its own tests; fails under 95%
ENV_TESTS := tests/test_golden.py tests/test_reference_parity.py tests/test_reference_rules.py \
	tests/test_env_invariants.py tests/test_env_sync.py tests/test_env_state.py tests/test_pettingzoo.py \
	tests/test_vector_env.py tests/test_config.py
coverage: $(STAMP)
	$(BIN)/python -m pytest -q --cov=pursuit_marl.env --cov-report=term-missing \
		--cov-fail-under=95 $(ENV_TESTS)

bench: $(STAMP)
	$(BIN)/pip install -q -e ".[peers]"
	OMP_NUM_THREADS=1 $(BIN)/python benchmarks/env_throughput.py
	OMP_NUM_THREADS=1 $(BIN)/python benchmarks/sb3_throughput.py
	$(BIN)/python benchmarks/train_throughput.py

clean:
	rm -rf $(VENV) demo .pytest_cache
