"""What every reader of a file checks about its path before it opens it.

A reader that calls ``read_bytes()`` on ``/dev/zero`` or a FIFO never returns: a character
device has no end, and a FIFO blocks until a writer comes (``anomap thermal /dev/zero`` reached
6 GB in ten seconds). :func:`check_input_file` refuses anything but a regular file (a symlink to
one is fine) and, given a limit, a file larger than it, with a message that names the path and
what to do; :func:`read_input_bytes` reads such a file whole. :func:`first_repeat` finds
a path given twice under two spellings (a baseline or dataset sample listed twice).

Imports only :mod:`anomap.errors`, so every room (``config/`` included) may use it.
"""

from __future__ import annotations

import stat
from collections.abc import Sequence
from pathlib import Path

from anomap.errors import InputError

__all__ = [
    "MAX_YAML_BYTES",
    "check_input_file",
    "describe_size",
    "first_repeat",
    "read_input_bytes",
]

MAX_YAML_BYTES = 4 * 1024 * 1024
"""The largest YAML file (rig, ``--config``, dataset, model spec) anomap reads: 4 MiB.

Real rig and config files are a few kilobytes (a rig of 1000 sensors is about 50 KiB); PyYAML
builds about 0.6 MiB a second, so the limit keeps a generated or corrupt file from spending
minutes and gigabytes in the parser. ``read_yaml(..., max_bytes=)`` changes it."""

_KINDS = (
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def describe_size(n_bytes: int) -> str:
    """``12.3 MiB``: a byte count for messages (binary units, as numpy's MemoryError gives)."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.1f} {unit}"
    return f"{n_bytes} bytes"


def check_input_file(path: Path | str, *, what: str = "file", max_bytes: int | None = None) -> int:
    """The size in bytes of ``path``, a regular file ``what`` names (``"rig file"``).

    Raises InputError when it does not exist, cannot be looked at, is a folder, a device, a
    FIFO or a socket, or holds more than ``max_bytes`` (None: no limit).
    """
    p = Path(path)
    try:
        st = p.stat()  # follows symlinks: a link to a regular file is a regular file
    except FileNotFoundError as err:
        msg = f"cannot read {what} {p}: it does not exist; check the path"
        raise InputError(msg) from err
    except (OSError, ValueError) as err:
        reason = getattr(err, "strerror", None) or str(err)
        msg = f"cannot read {what} {p}: {reason}; check the path and its permissions"
        raise InputError(msg) from err
    if stat.S_ISDIR(st.st_mode):
        msg = f"{what} {p} is a folder, not a file; give the file inside it"
        raise InputError(msg)
    if not stat.S_ISREG(st.st_mode):
        kind = next((k for test, k in _KINDS if test(st.st_mode)), "not a regular file")
        msg = (
            f"{what} {p} is {kind}; anomap reads regular files only, so save the data to a "
            "file and give that"
        )
        raise InputError(msg)
    if max_bytes is not None and st.st_size > max_bytes:
        msg = (
            f"{what} {p} is {describe_size(st.st_size)}, more than the "
            f"{describe_size(max_bytes)} anomap reads as a {what}; is it the right file?"
        )
        raise InputError(msg)
    return int(st.st_size)


def read_input_bytes(
    path: Path | str, *, what: str = "file", max_bytes: int | None = None
) -> bytes:
    """The bytes of a regular file, after :func:`check_input_file`; InputError when unreadable."""
    p = Path(path)
    check_input_file(p, what=what, max_bytes=max_bytes)
    try:
        return p.read_bytes()
    except OSError as err:
        msg = f"cannot read {what} {p}: {err.strerror or err}; check its permissions"
        raise InputError(msg) from err


def first_repeat(paths: Sequence[Path | str]) -> tuple[int, int] | None:
    """``(i, j)``, ``i < j``, where ``paths[j]`` is the first to name the same place as an
    earlier ``paths[i]`` (compared resolved: ``a/../b``, ``./b`` and a link to ``b`` are
    ``b``), or None when all differ. The paths need not exist."""
    seen: dict[Path, int] = {}
    for j, path in enumerate(paths):
        try:
            key = Path(path).resolve()
        except (OSError, RuntimeError):  # a symlink loop: compare as written
            key = Path(path).absolute()
        if key in seen:
            return seen[key], j
        seen[key] = j
    return None
