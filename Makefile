# The two commands that do everything on a fresh machine: `make demo` and `make test`.
#
# `make setup` installs the exact versions in requirements.lock (every runtime and dev dependency,
# with hashes), so a new machine today and in a year gets what the project was checked with.
# `make lock` refreshes the lock from pyproject.toml's ranges; `make test-latest` resolves the
# newest versions those ranges admit into a second environment and runs the same checks there,
# so drift is found on purpose and not by a new user.
VENV    ?= .venv
# the lock is resolved for this interpreter (see LOCK_PY below); another >= 3.11 is a fallback
PYTHON  ?= $(shell for p in python3.11 python3 python3.12 python3.13; do \
             command -v $$p >/dev/null 2>&1 && $$p -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null && { echo $$p; break; }; done)
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.anomap-installed
DEMO    ?= build/demo
LOCK    := requirements.lock
# the platform the lock is resolved for: CPython 3.11 on x86_64 Linux with glibc >= 2.36 (Debian 12)
LOCK_PY       := 3.11
LOCK_PLATFORM := x86_64-manylinux_2_36
TOOLS   := build/lock-tools
# where the CPU build of torch is found (lock-constraints.txt): this disk, else PyTorch's CPU index
TORCH_LINKS ?= $(if $(wildcard /opt/wheels/torch-*),--find-links /opt/wheels,--extra-index-url https://download.pytorch.org/whl/cpu --index-strategy unsafe-best-match)
PYTEST_WORKERS ?= auto

.PHONY: setup demo test lint typecheck unit bench clean lock test-latest versions

setup: $(STAMP)

$(STAMP): pyproject.toml requirements-build.in lock-constraints.txt $(filter-out none,$(LOCK)) scripts/install-system-deps.sh scripts/setup-venv.sh scripts/lock_inputs.py
	@test "$(LOCK)" = none || $(PYTHON) scripts/lock_inputs.py --check
	bash scripts/install-system-deps.sh
	PYTHON="$(PYTHON)" LOCK_PY="$(LOCK_PY)" bash scripts/setup-venv.sh "$(VENV)" "$(LOCK)"
	@touch $(STAMP)

demo: setup
	$(BIN)/anomap demo --out $(DEMO)

lint: setup
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench
	$(BIN)/lint-imports

typecheck: setup
	$(BIN)/mypy

unit: setup
	PYTHONDONTWRITEBYTECODE= $(BIN)/pytest -q -n $(PYTEST_WORKERS) --dist loadfile --durations=20

test: lint typecheck unit

# the versions installed in $(VENV), one per line (CI prints them)
versions: setup
	$(BIN)/python -m pip list --format=freeze --disable-pip-version-check

# refresh requirements.lock from pyproject.toml (needs the network; commit the result)
lock:
	@test -n "$(PYTHON)" || { echo "anomap needs Python >= 3.11 on PATH" >&2; exit 1; }
	test -x $(TOOLS)/bin/uv || { $(PYTHON) -m venv $(TOOLS) && $(TOOLS)/bin/python -m pip install -q uv; }
	$(TOOLS)/bin/uv pip compile pyproject.toml requirements-build.in --extra dev --extra train \
	  --generate-hashes --python-version $(LOCK_PY) --python-platform $(LOCK_PLATFORM) \
	  --index-url https://pypi.org/simple $(TORCH_LINKS) -c lock-constraints.txt \
	  --no-header --quiet -o $(LOCK).partial
	{ echo "# Every runtime and dev dependency of anomap, with hashes. Made by 'make lock'; do not edit."; \
	  echo "# Resolved for CPython $(LOCK_PY) on $(LOCK_PLATFORM) from pyproject.toml and requirements-build.in."; \
	  echo "# inputs sha256: $$($(PYTHON) scripts/lock_inputs.py)"; \
	  cat $(LOCK).partial; } > $(LOCK).tmp && rm $(LOCK).partial && mv $(LOCK).tmp $(LOCK)

# the same checks against the newest versions pyproject.toml admits (a second CI job: .ci/run-latest)
test-latest:
	$(MAKE) test VENV=.venv-latest LOCK=none

bench: setup
	$(BIN)/python bench/bench_info.py --size-gb 1
	$(BIN)/python bench/bench_pointcloud_io.py
	$(BIN)/python bench/bench_lzf.py
	$(BIN)/python bench/bench_raycast.py
	$(BIN)/python bench/bench_sim.py --duration 5
	$(BIN)/python bench/bench_align.py
	$(BIN)/python bench/bench_mapping.py --loop-m 25
	$(BIN)/python bench/bench_labeling.py
	$(BIN)/python bench/bench_inspect.py --duration 60

clean:
	rm -rf build .pytest_cache .mypy_cache .ruff_cache
