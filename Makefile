# redress — set-up, demo, tests and benchmarks. Every target creates .venv itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: all build demo test test-rust test-python lint bench bench-quick bench-sequence bench-layers bench-batch bench-heldout bench-floor clean

all: build

$(STAMP): requirements-dev.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements-dev.txt
	touch $@

# Release build of the native module, installed editable into .venv.
build: $(STAMP)
	$(VENV)/bin/maturin develop --release -q

demo: build
	$(PY) -m redress demo --out out/demo

test: build lint test-rust test-python

test-rust:
	cargo test --release -p redress-core

test-python: build
	$(PY) -m pytest -q tests/python

lint: $(STAMP)
	cargo fmt --all -- --check
	cargo clippy --release --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests bench

bench: build
	$(PY) bench/run.py

bench-quick: build
	$(PY) bench/run.py --quick

# Shared assets only (../shared/assets or REDRESS_SHARED_ASSETS): bench/SEQUENCE.md, bench/LAYERS.md.
bench-sequence: build
	$(PY) bench/sequence.py

bench-layers: build
	$(PY) bench/layers.py

# Batch throughput (shared assets when present, else the bundled data): bench/BATCH.md.
bench-batch: build
	$(PY) bench/batch.py

# Poses mixed from the shared mocap poses (shared assets only): bench/HELDOUT.md.
bench-heldout: build
	$(PY) bench/heldout.py

# The 100k-vertex dress through its proxy and dressed itself, budgets cut down (shared assets only): bench/FLOOR.md.
bench-floor: build
	$(PY) bench/floor.py

clean:
	rm -rf target out $(VENV)
