"""Atomic file writes: a reader never sees a half-written output, and a crash leaves none."""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import tempfile
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from types import TracebackType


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


class StagedOutputDir:
    """An output built in a staging folder beside it and published complete, or not at all: the
    one implementation of "an output folder is built in ``.OUT.partial-*`` and moved into place"
    (docs/guarantees.md). Make it with :func:`staged_output_dir` and use it with ``with``: the
    block gets the staging folder (:attr:`path`, made at once, with the umask's mode, beside
    ``out`` whose parents are made); a clean exit publishes it at ``out``, any exception
    (``KeyboardInterrupt`` and ``SystemExit`` too) removes it and leaves ``out`` exactly as it
    was. Either way nothing is left beside ``out``. :meth:`publish` and :meth:`discard` do the
    same for an owner whose lifetime is not one block (the recording writers).

    Publishing replaces ``out`` by renames: an existing ``out`` (folder, file or link) is
    renamed aside, the new one renamed in, the old one deleted; if the second rename fails the
    old one is renamed back. The options, each for callers that need it:

    prefix: of the staging folder's name (default ``.<name>.partial-``, as docs/guarantees.md
        says): ``anomap sim`` and the recording writers have always named theirs
        ``<name>.partial-``, which people and scripts may look for.
    entry: publish ``<staging>/<entry>`` rather than the staging folder itself: the recording
        writers build ``<staging>/<name>``, because rosbag2 names its storage file after its
        folder (``run/run.db3``, not ``run/run.partial-XXXX.db3``) and a ROS 1 bag is a file.
    merge: publish by moving these entries (names of files) one by one into ``out`` (made if
        missing) instead of replacing it: each replaces its namesake, a name that was not
        staged is removed from ``out`` (an earlier run's output this run did not make),
        everything else in ``out`` is left alone and the staging folder's other entries (work
        files) are dropped. ``anomap inspect``, ``map`` and ``keyframes`` write
        into a folder the user names, which may hold their own files; the price is that the
        publish is a rename per file, not one.
    check: called with ``out`` just before publishing when ``out`` exists (or is a link);
        raising refuses to publish (the staging folder is removed, ``out`` untouched).
        ``anomap sim`` and the writers without ``overwrite`` refuse, with their own message, an
        ``out`` that appeared while they worked (their check before the work saw none).
    """

    def __init__(
        self,
        out: Path | str,
        *,
        prefix: str | None = None,
        entry: str | None = None,
        merge: Collection[str] | None = None,
        check: Callable[[Path], None] | None = None,
    ) -> None:
        self.out = Path(out)
        self._entry = entry
        self._merge = None if merge is None else tuple(merge)
        self._check = check
        self._finished = False
        self.out.parent.mkdir(parents=True, exist_ok=True)
        #: The staging folder: build the output here.
        self.path = staging_dir(self.out, prefix=prefix)

    def publish(self) -> Path:
        """Put the staged output at :attr:`out` (see the class doc) and return it; on any
        failure ``out`` is as it was. The staging folder is removed either way."""
        if self._finished:
            msg = f"the staged output for {self.out} was already published or discarded"
            raise RuntimeError(msg)
        self._finished = True
        try:
            if self._check is not None and _present(self.out):
                self._check(self.out)
            if self._merge is None:
                self._replace(self.path / self._entry if self._entry else self.path)
            else:
                self._move_in(self._merge)
        finally:
            shutil.rmtree(self.path, ignore_errors=True)
        return self.out

    def discard(self) -> None:
        """Remove the staging folder and all in it; ``out`` is left as it was. Idempotent."""
        if not self._finished:
            self._finished = True
            shutil.rmtree(self.path, ignore_errors=True)

    def _replace(self, new: Path) -> None:
        if not _present(self.out):
            new.replace(self.out)
            return
        aside_dir = staging_dir(self.out, prefix=f"{self.path.name}.old-")
        aside = aside_dir / self.out.name
        try:
            self.out.replace(aside)
        except BaseException:
            aside_dir.rmdir()
            raise
        try:
            new.replace(self.out)
        except BaseException:
            aside.replace(self.out)  # the old output back (should this fail, it is kept aside)
            aside_dir.rmdir()
            raise
        shutil.rmtree(aside_dir, ignore_errors=True)

    def _move_in(self, names: tuple[str, ...]) -> None:
        self.out.mkdir(exist_ok=True)
        for name in names:
            staged, target = self.path / name, self.out / name
            if _present(staged):
                staged.replace(target)
            elif target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif _present(target):
                target.unlink()

    def __enter__(self) -> Path:
        return self.path

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.publish()
        else:
            self.discard()


def staged_output_dir(
    out: Path | str,
    *,
    prefix: str | None = None,
    entry: str | None = None,
    merge: Collection[str] | None = None,
    check: Callable[[Path], None] | None = None,
) -> StagedOutputDir:
    """Build the output ``out`` in a staging folder beside it; publish it complete or not at all::

        with staged_output_dir(out) as staging:
            (staging / "map.ply").write_bytes(...)
        # here out is the new folder; after an exception, out is as it was

    The staging folder is made at once (an ``OSError`` here is the output's place failing).
    Options and why each exists: :class:`StagedOutputDir`.
    """
    return StagedOutputDir(out, prefix=prefix, entry=entry, merge=merge, check=check)


def _present(path: Path) -> bool:
    return path.exists() or path.is_symlink()


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: Path | str, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))
