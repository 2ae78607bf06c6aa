"""Atomic writes: complete or absent, with the usual file mode."""

from __future__ import annotations

from pathlib import Path


def test_atomic_outputs_get_the_usual_file_mode(tmp_path: Path) -> None:
    import os

    from anomap.io.atomic import atomic_write_text

    umask = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "out.txt", "hello")
    finally:
        os.umask(umask)
    assert path.read_text() == "hello"
    assert path.stat().st_mode & 0o777 == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]
