"""The inputs the hostile cases start from, made once per session and never modified (each
case's command must leave them byte-for-byte as they were; the harness checks)."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.cli.conftest import RIG, make_recording


@pytest.fixture(scope="session")
def hostile_places(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``{sample}``, ``{tiny}``, ``{tiny_rig}`` of the harness's placeholders."""
    from anomap.sim.simulate import SimConfig, simulate

    root = tmp_path_factory.mktemp("hostile_inputs")
    sample = root / "sample"
    simulate(SimConfig(scene="machine_room", duration_s=2.0, scale=0.25, format="folder"), sample)
    tiny = make_recording(root / "tiny")
    tiny_rig = root / "tiny_rig.yaml"
    tiny_rig.write_text(RIG)
    for path in (sample, tiny, tiny_rig):
        _read_only(path)
    return {"sample": sample, "tiny": tiny, "tiny_rig": tiny_rig}


def _read_only(path: Path) -> None:
    """Drop the write bits, so a command that writes into an input fails loudly here too."""
    paths = [path] if path.is_file() else [*path.rglob("*"), path]
    for p in paths:
        if p.is_file():
            p.chmod(p.stat().st_mode & ~0o222)
