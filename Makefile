# nlos: `make demo` and `make test` bootstrap .venv themselves.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# The CPU wheel of torch 2.13.0 (an unpinned `torch` would pull a multi-GB CUDA build).
# GPU users: install the CUDA build of the same release into .venv first (docs/index.md), or
# override, e.g. `make TORCH_SPEC="torch==2.13.0" PIP_EXTRA="--index-url <cuda index>"`.
TORCH_SPEC ?= torch==2.13.0
PIP_EXTRA  ?=
export OMP_NUM_THREADS ?= 2

.PHONY: all demo test test-all bench docs scenes lint format llvm clean

all: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@$(BIN)/python -c "import torch" 2>/dev/null || $(BIN)/pip install -q $(PIP_EXTRA) "$(TORCH_SPEC)"
	$(BIN)/pip install -q -e '.[test]'
	@touch $(STAMP)

llvm:
	@bash scripts/ensure_llvm.sh

demo: $(STAMP) llvm
	$(BIN)/python -m nlos_render.demo

# the suite over both cores, each test file on one worker (its module fixtures built once),
# one BLAS/OpenMP thread a worker; the 15 slowest listed (what to look at when CI is slow)
test: $(STAMP) llvm
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=15

# every test, the `slow` ones too (what `make test` leaves to benchmarks)
test-all: $(STAMP) llvm
	$(BIN)/python -m pytest -q -m ''

bench: $(STAMP) llvm
	$(BIN)/python benchmarks/bench_analytic.py

# scenes/: the default (paper) and close-range scenes as Mitsuba 3 XML (tests/test_scene_xml.py
# checks they are current)
scenes: $(STAMP)
	$(BIN)/python -m nlos_render.mitsuba.scene_xml scenes/paper scene=paper
	$(BIN)/python -m nlos_render.mitsuba.scene_xml scenes/close_range scene=close_range

# The documentation site (mkdocs.yml) into site/. No -q: mkdocs 1.6's --quiet hides the
# warnings from --strict too (mkdocs/mkdocs#4126), so a broken link would pass.
docs: $(STAMP)
	$(BIN)/mkdocs build --strict

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format . && $(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) outputs multirun site .pytest_cache .ruff_cache
