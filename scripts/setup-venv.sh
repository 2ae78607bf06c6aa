#!/usr/bin/env bash
# Make the virtual environment VENV and install anomap into it (editable, with its dev and train
# extras).
#   setup-venv.sh VENV LOCK    exact versions and hashes from LOCK (what `make setup` does)
#   setup-venv.sh VENV none    the newest versions pyproject.toml admits (`make test-latest`)
# A half-made environment is removed first, so an interrupted setup is simply rerun.
set -euo pipefail
venv=$1
lock=$2
python=${PYTHON:-python3}
lock_py=${LOCK_PY:-3.11}

if [ -z "$python" ] || ! command -v "$python" >/dev/null 2>&1; then
  echo "anomap setup: needs Python >= 3.11 (python$lock_py or newer on PATH)" >&2
  exit 1
fi
have_py=$("$python" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
if [ "$lock" != none ] && [ "$have_py" != "$lock_py" ]; then
  echo "anomap setup: warning: $lock is resolved for Python $lock_py, this is $have_py;" \
       "if pip cannot satisfy it, install python$lock_py or run 'make lock'" >&2
fi

rm -rf "$venv"
"$python" -m venv "$venv"
pip=("$venv/bin/python" -m pip --disable-pip-version-check)
# this workplace's pip.conf names local indexes that may be absent; pip warns once per package
quiet() { "$@" 2> >(grep -v "^WARNING: Location 'file:" >&2); }
if [ "$lock" = none ]; then
  quiet "${pip[@]}" install -q --upgrade pip
  quiet "${pip[@]}" install -q --upgrade --upgrade-strategy eager -e ".[dev,train]"
else
  # torch's CPU build (lock-constraints.txt) is not on PyPI: this disk's copy, else PyTorch's index
  if compgen -G "/opt/wheels/torch-*+cpu-*.whl" >/dev/null; then
    torch_src=(--find-links /opt/wheels)
  else
    torch_src=(--extra-index-url https://download.pytorch.org/whl/cpu)
  fi
  # --require-hashes: every file pip fetches must be the one the lock names
  quiet "${pip[@]}" install -q --require-hashes --no-deps "${torch_src[@]}" -r "$lock"
  quiet "${pip[@]}" install -q --no-deps --no-build-isolation -e .
  "${pip[@]}" check
fi
