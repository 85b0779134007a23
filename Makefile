# The two entry points of the README. Each creates .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast bench lint reproduce golden golden-check clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/articulation demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

# The inner loop, about 2 minutes on 2 cores: the suite without the tests marked slow (servers
# in subprocesses, browsers, campaigns, long simulated drives). `make test` runs them all.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

bench: $(STAMP)
	for f in bench/bench_*.py; do $(BIN)/python $$f || exit 1; done

# ruff (lint and format); the arrows of docs/architecture.md; the library's types (mypy)
lint: $(STAMP)
	$(BIN)/ruff check articulation tests bench tools
	$(BIN)/ruff format --check articulation tests bench tools
	$(BIN)/lint-imports importlinter.toml
	$(BIN)/mypy

# Behaviour pinning for refactorings (tools/golden.py): write once before, check after.
golden: $(STAMP)
	$(BIN)/python tools/golden.py write

golden-check: $(STAMP)
	$(BIN)/python tools/golden.py check

reproduce: $(STAMP)
	$(BIN)/articulation reproduce --out docs/reproduction

clean:
	rm -rf $(VENV) build *.egg-info
