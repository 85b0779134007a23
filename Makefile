# The two entry points of the README. Each creates .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench lint reproduce golden golden-check clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/articulation demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	for f in bench/bench_*.py; do $(BIN)/python $$f || exit 1; done

lint: $(STAMP)
	$(BIN)/ruff check articulation tests bench tools
	$(BIN)/lint-imports importlinter.toml

# Behaviour pinning for refactorings (tools/golden.py): write once before, check after.
golden: $(STAMP)
	$(BIN)/python tools/golden.py write

golden-check: $(STAMP)
	$(BIN)/python tools/golden.py check

reproduce: $(STAMP)
	$(BIN)/articulation reproduce --out docs/reproduction

clean:
	rm -rf $(VENV) build *.egg-info
