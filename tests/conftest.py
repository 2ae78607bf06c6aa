"""Shared fixtures: the real sensor data beside the project, skipped cleanly when absent."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (REPO_ROOT / ".." / "shared" / "data").resolve()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` (real sensor data, see its README), or skip the test."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} not present")
    return SHARED_DATA


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The modules holding ``slow`` tests run first (a stable sort: the order within and among
    the rest stays). With ``pytest -n 2 --dist loadfile`` (make test) each module goes whole to
    one worker; collected last, the minute-long end-to-end modules would leave the other worker
    idle at the end."""
    slow_modules = {item.path for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.path not in slow_modules)
