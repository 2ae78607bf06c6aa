"""Atomic file writes: a reader never sees a half-written output, and a crash leaves none."""

from __future__ import annotations

import contextlib
import os
import secrets
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: Path | str, *, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, else it is removed.

    The temporary file lives in the same folder so ``os.replace`` is an atomic rename.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=suffix or ".partial", dir=target.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp makes the file private (0600); an output should get the usual umask mode
        umask = os.umask(0)
        os.umask(umask)
        if tmp.exists():
            tmp.chmod(0o666 & ~umask)
        tmp.replace(target)
    finally:
        if tmp.exists():
            tmp.unlink()


def staging_dir(target: Path | str, *, prefix: str | None = None) -> Path:
    """A new empty folder beside ``target`` (in its existing parent) to build ``target`` in and
    then rename onto it. Its mode is a plain mkdir's (0o777 less the umask), not mkdtemp's
    private 0700: the folder itself becomes the output. ``prefix``: of its name (default
    ``.<name>.partial-``; a random suffix follows)."""
    target = Path(target)
    start = f".{target.name}.partial-" if prefix is None else prefix
    for _ in range(100):
        path = target.parent / f"{start}{secrets.token_hex(4)}"
        try:
            path.mkdir(mode=0o777)  # the umask applies, as for any folder the user makes
        except FileExistsError:
            continue
        return path
    msg = f"cannot find a free staging folder name beside {target}"
    raise FileExistsError(msg)


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: Path | str, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))
