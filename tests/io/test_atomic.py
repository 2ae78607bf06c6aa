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


def test_a_staging_folder_gets_the_mode_a_plain_mkdir_gives(tmp_path: Path) -> None:
    """It becomes the output (``anomap sim``'s folder): not mkdtemp's private 0700."""
    import os

    from anomap.io.atomic import staging_dir

    for mask in (0o022, 0o027, 0o002):
        umask = os.umask(mask)
        try:
            folder = staging_dir(tmp_path / f"out{mask:o}")
        finally:
            os.umask(umask)
        assert folder.parent == tmp_path and folder.name.startswith(f".out{mask:o}.partial-")
        assert folder.stat().st_mode & 0o777 == 0o777 & ~mask
        assert list(folder.iterdir()) == []
    assert staging_dir(tmp_path / "x", prefix="x.partial-").name.startswith("x.partial-")
