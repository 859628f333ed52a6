# The two commands a fresh machine needs: `make run` and `make test`.
# Each creates and uses a local virtual environment in .venv.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-dev
RUN_STAMP := $(VENV)/.installed-server
NODE_STAMP := tests/node_modules/.installed

.PHONY: run fleet test test-fast system-deps lint format bench clean

# the library and the HTTP service (the `server` extra)
$(RUN_STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[server]'
	touch $@

# everything the tests and benchmarks use (the `dev` extra includes `server`)
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@ $(RUN_STAMP)

# the Khronos glTF-Validator, pinned by tests/package-lock.json
$(NODE_STAMP): tests/package.json tests/package-lock.json
	cd tests && npm ci --no-audit --no-fund --loglevel=error
	touch $@

# system packages the tests drive (Docker, debootstrap, nginx, chromium, curl): installed where missing
system-deps:
	bash scripts/install-test-deps.sh

## run: install and serve http://127.0.0.1:8000 on the embedded disk cache
run: $(RUN_STAMP)
	$(VENV)/bin/worldgen serve

## fleet: Redis, two replicas and (when installed) nginx, as real processes on this machine
fleet: $(STAMP)
	$(PY) scripts/fleet.py

## test: install everything and run lint, types and the whole test suite (what CI runs); a
## skipped test fails the run (tests/conftest.py), so its summary line ends "0 skipped"
test: system-deps $(STAMP) $(NODE_STAMP) lint
	$(PY) -m pytest

## test-fast: the same without the tests marked slow (real servers, a fresh venv) and without
## installing system packages (`make system-deps` does, as `make test` does): the edit loop,
## where a test whose system package is missing may skip (WORLDGEN_TEST_ALLOW_SKIPS=1)
test-fast: $(STAMP) $(NODE_STAMP) lint
	WORLDGEN_TEST_ALLOW_SKIPS=1 $(PY) -m pytest -m "not slow"

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

format: $(STAMP)
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

bench: $(STAMP)
	NUMBA_NUM_THREADS=1 $(PY) bench/noise.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
