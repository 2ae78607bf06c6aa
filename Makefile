# The two commands that do everything on a fresh machine: `make demo` and `make test`.
VENV    ?= .venv
PYTHON  ?= $(shell for p in python3.13 python3.12 python3.11 python3; do \
             command -v $$p >/dev/null 2>&1 && $$p -c 'import sys; sys.exit(sys.version_info < (3, 11))' && { echo $$p; break; }; done)
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.anomap-installed
DEMO    ?= build/demo

.PHONY: setup demo test lint typecheck unit bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/install-system-deps.sh
	@test -n "$(PYTHON)" || { echo "anomap needs Python >= 3.11 (python3.11 or newer on PATH)" >&2; exit 1; }
	bash scripts/install-system-deps.sh
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev]"
	@touch $(STAMP)

demo: setup
	$(BIN)/anomap demo --out $(DEMO)

lint: setup
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench

typecheck: setup
	$(BIN)/mypy

unit: setup
	$(BIN)/pytest -q

test: lint typecheck unit

# each prints one JSON object with ours beside the reference or naive method (numbers: closing notes)
bench: setup
	$(BIN)/python bench/bench_info.py --size-gb 1
	$(BIN)/python bench/bench_pointcloud_io.py
	$(BIN)/python bench/bench_raycast.py
	$(BIN)/python bench/bench_sim.py --duration 5
	$(BIN)/python bench/bench_align.py
	$(BIN)/python bench/bench_mapping.py --loop-m 25
	$(BIN)/python bench/bench_labeling.py
	$(BIN)/python bench/bench_inspect.py --duration 60

clean:
	rm -rf build .pytest_cache .mypy_cache .ruff_cache
