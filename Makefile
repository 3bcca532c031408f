# nlos: `make demo` and `make test` bootstrap .venv themselves.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# The CPU wheel of torch 2.13.0 (an unpinned `torch` would pull a multi-GB CUDA build).
# GPU users: install the CUDA build of the same release into .venv first (see README), or
# override, e.g. `make TORCH_SPEC="torch==2.13.0" PIP_EXTRA="--index-url <cuda index>"`.
TORCH_SPEC ?= torch==2.13.0
PIP_EXTRA  ?=
export OMP_NUM_THREADS ?= 2

.PHONY: all demo test bench lint format llvm clean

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

test: $(STAMP) llvm
	$(BIN)/python -m pytest -q

bench: $(STAMP) llvm
	$(BIN)/python benchmarks/bench_analytic.py

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format . && $(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) outputs multirun .pytest_cache .ruff_cache
