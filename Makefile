# The two commands a fresh machine needs: `make run` and `make test`.
# Each creates and uses a local virtual environment in .venv.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-dev
NODE_STAMP := tests/node_modules/.installed

.PHONY: run test lint format bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

# the Khronos glTF-Validator, pinned by tests/package-lock.json
$(NODE_STAMP): tests/package.json tests/package-lock.json
	cd tests && npm ci --no-audit --no-fund --loglevel=error
	touch $@

## run: install and run the demo of the library
run: $(STAMP)
	$(PY) -m worldgen.demo

## test: install everything and run lint, types and the whole test suite
test: $(STAMP) $(NODE_STAMP) lint
	$(PY) -m pytest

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
