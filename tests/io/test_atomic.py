"""Atomic writes: complete or absent, with the usual file mode."""

from __future__ import annotations

from pathlib import Path

import pytest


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


# --- staged_output_dir: one output folder, published complete or not at all ---------------------


def _tree(folder: Path) -> dict[str, bytes | None]:
    """Every entry under ``folder``: a file's bytes, None for a folder."""
    return {
        str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(folder.rglob("*"))
    }


def _old_output(tmp_path: Path) -> Path:
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    (out / "a.txt").write_text("old a")
    (out / "sub" / "b.bin").write_bytes(b"\x00old b")
    return out


def test_a_staged_output_is_published_and_replaces_the_old_one(tmp_path: Path) -> None:
    from anomap.io.atomic import staged_output_dir

    fresh = tmp_path / "fresh"
    with staged_output_dir(fresh) as staging:
        assert staging.parent == tmp_path and staging.name.startswith(".fresh.partial-")
        (staging / "x.txt").write_text("x")
    assert _tree(fresh) == {"x.txt": b"x"}

    out = _old_output(tmp_path)
    with staged_output_dir(out) as staging:
        (staging / "new.txt").write_text("new")
        assert _tree(out)["a.txt"] == b"old a"  # the old one stays until the end
    assert _tree(out) == {"new.txt": b"new"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fresh", "out"]


def test_parents_are_made_and_a_custom_prefix_is_used(tmp_path: Path) -> None:
    from anomap.io.atomic import staged_output_dir

    with staged_output_dir(tmp_path / "a" / "b" / "rec", prefix="rec.partial-") as staging:
        assert staging.name.startswith("rec.partial-")
    assert (tmp_path / "a" / "b" / "rec").is_dir()


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt, SystemExit])
def test_a_failure_leaves_the_old_output_byte_identical(
    tmp_path: Path, error: type[BaseException]
) -> None:
    from anomap.io.atomic import staged_output_dir

    out = _old_output(tmp_path)
    before = _tree(out)
    with pytest.raises(error), staged_output_dir(out) as staging:
        (staging / "a.txt").write_text("half")
        raise error
    assert _tree(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    with pytest.raises(error), staged_output_dir(tmp_path / "none"):
        raise error
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_published_folder_gets_the_mode_of_the_umask(tmp_path: Path) -> None:
    import os

    from anomap.io.atomic import staged_output_dir

    for mask in (0o022, 0o027, 0o002):
        for existing in (False, True):
            out = tmp_path / f"out{mask:o}{existing}"
            if existing:
                out.mkdir(mode=0o700)
            umask = os.umask(mask)
            try:
                with staged_output_dir(out) as staging:
                    (staging / "f").write_text("f")
            finally:
                os.umask(umask)
            assert out.stat().st_mode & 0o777 == 0o777 & ~mask, (mask, existing)


def test_check_refuses_to_replace_and_leaves_the_old_output(tmp_path: Path) -> None:
    from anomap.io.atomic import staged_output_dir

    out = _old_output(tmp_path)
    before = _tree(out)
    seen: list[Path] = []

    def refuse(path: Path) -> None:
        seen.append(path)
        raise ValueError("not mine")

    with pytest.raises(ValueError, match="not mine"), staged_output_dir(out, check=refuse) as s:
        (s / "new.txt").write_text("new")
    assert seen == [out] and _tree(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    # no output yet: the check is not called
    with staged_output_dir(tmp_path / "other", check=refuse):
        pass
    assert seen == [out] and (tmp_path / "other").is_dir()


def test_merge_moves_the_named_files_into_the_folder_and_keeps_the_rest(tmp_path: Path) -> None:
    from anomap.io.atomic import staged_output_dir

    out = _old_output(tmp_path)
    (out / "stale.json").write_text("last run's")
    with staged_output_dir(out, merge=("a.txt", "c.txt", "stale.json")) as staging:
        (staging / "a.txt").write_text("new a")
        (staging / "c.txt").write_text("new c")
        (staging / "work").mkdir()  # a work file: not published
        (staging / "work" / "tmp").write_text("tmp")
    assert _tree(out) == {
        "a.txt": b"new a",
        "c.txt": b"new c",
        "sub": None,
        "sub/b.bin": b"\x00old b",
    }
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    with staged_output_dir(tmp_path / "made", merge=("x",)) as staging:
        (staging / "x").write_text("x")
    assert _tree(tmp_path / "made") == {"x": b"x"}


def test_an_entry_is_published_and_a_failed_rename_puts_the_old_output_back(
    tmp_path: Path,
) -> None:
    from anomap.io.atomic import staged_output_dir

    bag = tmp_path / "run.bag"
    bag.write_bytes(b"old bag")
    with staged_output_dir(bag, entry=bag.name) as staging:
        (staging / bag.name).write_bytes(b"new bag")
    assert bag.read_bytes() == b"new bag"
    # the entry was never made: the rename in fails after the old one went aside
    with pytest.raises(FileNotFoundError), staged_output_dir(bag, entry=bag.name):
        pass
    assert bag.read_bytes() == b"new bag"
    assert [p.name for p in tmp_path.iterdir()] == ["run.bag"]


def test_publish_and_discard_outside_a_with_block(tmp_path: Path) -> None:
    from anomap.io.atomic import staged_output_dir

    stage = staged_output_dir(tmp_path / "out")
    (stage.path / "f").write_text("f")
    assert stage.publish() == tmp_path / "out"
    with pytest.raises(RuntimeError, match="already published"):
        stage.publish()
    stage.discard()  # a no-op once published
    assert _tree(tmp_path / "out") == {"f": b"f"}
    dropped = staged_output_dir(tmp_path / "other")
    dropped.discard()
    dropped.discard()
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
