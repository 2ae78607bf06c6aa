"""Output paths checked before any work starts: never an input, never inside one, writable.

Every command that writes calls :func:`check_output` for each output it will write, with every
input it reads, so that ``align A.ply B.ply --out B.ply`` or ``inspect REC --out REC`` is refused
at once (exit 2) instead of replacing the user's data, and an output folder that cannot be
written (read-only, immutable, ``/sys``) is found before an hour of mapping rather than after.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from anomap.errors import InputError


def check_output(
    out: Path | str,
    *,
    inputs: Iterable[Path | str | None] = (),
    folder: bool,
    what: str = "output",
) -> Path:
    """Refuse ``out`` (an :class:`InputError`, one line) if it is an input, lies inside an input
    folder, holds an input (a folder output replaces what is there), is the wrong kind of thing
    (a file where a folder goes, or the reverse), or cannot be written. Returns ``out``.

    Nothing is created: the writability probe is a temporary file in the nearest existing
    folder, removed at once.
    """
    path = Path(out)
    if not str(out).strip():
        msg = f"the {what} path is empty; give a file or folder to write"
        raise InputError(msg)
    target = _resolved(path)
    if folder and _resolved(Path.cwd()).is_relative_to(target):
        # typer reads ``--out ""`` as ".": a folder output replaces the folder it names
        msg = (
            f"the {what} folder {str(path) or '.'!r} is the current folder or holds it, and "
            "would be replaced; give a new folder name"
        )
        raise InputError(msg)
    for given in inputs:
        if given is None or not str(given).strip():
            continue
        source = _resolved(Path(given))
        if target == source:
            msg = f"{path} is an input of this command; write the {what} somewhere else"
            raise InputError(msg)
        if _inside(target, source) and Path(given).is_dir():
            msg = (
                f"{path} is inside the input {given}; write the {what} outside it, inputs "
                "are never modified"
            )
            raise InputError(msg)
        if folder and _inside(source, target):
            msg = (
                f"{path} holds the input {given}, and the {what} folder replaces what is in it; "
                "write it somewhere else"
            )
            raise InputError(msg)
    if path.exists() or path.is_symlink():
        if folder and not path.is_dir():
            msg = f"{path} exists and is not a folder; give a folder for the {what}"
            raise InputError(msg)
        if not folder and path.is_dir():
            msg = f"{path} is a folder; give a file name for the {what}"
            raise InputError(msg)
    _check_writable(path, what=what)
    return path


def _resolved(path: Path) -> Path:
    try:
        return path.expanduser().resolve(strict=False)
    except (OSError, RuntimeError):  # a symlink loop: compare as given
        return path.absolute()


def _inside(child: Path, parent: Path) -> bool:
    return child != parent and child.is_relative_to(parent)


def _check_writable(path: Path, *, what: str) -> None:
    """The folder the output (or its staging folder beside it) will be made in accepts a new
    file. Root passes ``os.access`` everywhere, so the test is a real file."""
    folder = path.parent if str(path.parent) else Path()
    existing = folder
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        msg = f"cannot write the {what} {path}: {existing} is not a folder"
        raise InputError(msg)
    try:
        fd, probe = tempfile.mkstemp(prefix=".anomap-write-test-", dir=existing)
    except OSError as err:
        reason = _reason(err)
        msg = f"cannot write the {what} {path}: {existing} {reason}; choose another place"
        raise InputError(msg) from err
    os.close(fd)
    Path(probe).unlink(missing_ok=True)


def _reason(err: OSError) -> str:
    if err.errno in (errno.EROFS,):
        return "is on a read-only file system"
    if err.errno in (errno.EACCES, errno.EPERM):
        return "does not accept new files (permission denied or immutable)"
    if err.errno == errno.ENOSPC:
        return "is on a full disk"
    return f"cannot be written ({err.strerror or err})"
