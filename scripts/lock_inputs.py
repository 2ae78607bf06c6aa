"""The digest of what requirements.lock is resolved from: pyproject.toml's Python range,
dependencies, optional dependencies and build requirements, requirements-build.in and
lock-constraints.txt.

`make lock` writes it into the lock's header; `make setup` and tests/test_lock.py refuse a lock
whose digest differs (a dependency changed and the lock was not refreshed). Settings of tools
(ruff, mypy, import-linter) are not inputs: changing them needs no new lock.

    python scripts/lock_inputs.py            print the digest of the current inputs
    python scripts/lock_inputs.py --check    exit 1 unless requirements.lock carries it
"""

from __future__ import annotations

import hashlib
import json
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
PREFIX = "# inputs sha256: "


def inputs_digest(root: Path = ROOT) -> str:
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    build_in = (root / "requirements-build.in").read_text(encoding="utf-8").splitlines()
    pins = (root / "lock-constraints.txt").read_text(encoding="utf-8").splitlines()
    inputs = {
        "requires-python": project["project"].get("requires-python"),
        "dependencies": project["project"].get("dependencies", []),
        "optional-dependencies": project["project"].get("optional-dependencies", {}),
        "build-system": project.get("build-system", {}).get("requires", []),
        "requirements-build.in": [
            line.split("#")[0].strip() for line in build_in if line.split("#")[0].strip()
        ],
        "lock-constraints.txt": [
            line.split("#")[0].strip() for line in pins if line.split("#")[0].strip()
        ],
    }
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def lock_digest(lock: Path = LOCK) -> str | None:
    for line in lock.read_text(encoding="utf-8").splitlines():
        if line.startswith(PREFIX):
            return line.removeprefix(PREFIX).strip()
        if not line.startswith("#"):
            break
    return None


def main(argv: list[str]) -> int:
    digest = inputs_digest()
    if "--check" not in argv:
        print(digest)
        return 0
    if lock_digest() != digest:
        sys.stderr.write(
            "anomap setup: requirements.lock was resolved from other dependencies than "
            "pyproject.toml / requirements-build.in now list; run 'make lock' and commit it\n"
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
