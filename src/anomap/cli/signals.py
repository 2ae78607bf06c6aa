"""Ctrl-C and SIGTERM: one line, exit 130 / 143, and what the user's output folder holds.

Every output is staged and renamed into place only when complete (io/atomic.py), so an
interrupted run leaves nothing half-written; the message says so, naming the output the command
announced (:func:`announce_output`).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType


class Interrupted(BaseException):
    """SIGTERM (or another handled signal) arrived; a BaseException so no ``except Exception``
    in the library swallows it, as with KeyboardInterrupt."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@dataclass
class _Announced:
    paths: list[Path] = field(default_factory=list)
    resumable: bool = False
    #: the signal that stopped the run, once one came
    signum: int | None = None


_ANNOUNCED = _Announced()


def announce_output(path: Path, *, resumable: bool = False) -> None:
    """Name an output the running command writes, for the interrupt message.

    ``resumable``: the job keeps what it finished (a dataset of samples) and a rerun goes on.
    """
    _ANNOUNCED.paths.append(Path(path))
    _ANNOUNCED.resumable = _ANNOUNCED.resumable or resumable


def received_signal() -> int | None:
    """The signal that arrived during this command, if any.

    An interrupt that lands while a C extension initialises comes out as that import's
    ``ImportError`` (or another exception); the CLI asks here to still call it an interrupt.
    """
    return _ANNOUNCED.signum


def interrupted_message(err: BaseException | None = None) -> str:
    """``interrupted; nothing was written to OUT`` (or what a resumable job kept)."""
    signum = err.signum if isinstance(err, Interrupted) else _ANNOUNCED.signum
    what = "interrupted" if signum in (None, signal.SIGINT) else f"stopped by {_name(signum)}"
    if not _ANNOUNCED.paths:
        return f"{what}; nothing was written"
    out = ", ".join(str(p) for p in _ANNOUNCED.paths)
    if _ANNOUNCED.resumable:
        return f"{what}; what was finished in {out} is kept, rerun the command to go on"
    return f"{what}; nothing was written to {out}"


def interrupted_exit_code(err: BaseException | None = None) -> int:
    """128 + the signal's number, as shells report it: 130 for SIGINT, 143 for SIGTERM."""
    if isinstance(err, Interrupted):
        return 128 + err.signum
    return 128 + int(_ANNOUNCED.signum or signal.SIGINT)


def _name(signum: int | None) -> str:
    return signal.Signals(signum).name if signum is not None else "a signal"


@contextlib.contextmanager
def interrupts_as_exceptions() -> Iterator[None]:
    """While the command runs, SIGTERM raises :class:`Interrupted` in the main thread (SIGINT
    already raises KeyboardInterrupt); the previous handlers come back afterwards."""
    _ANNOUNCED.paths = []
    _ANNOUNCED.resumable = False
    _ANNOUNCED.signum = None
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum: int, frame: FrameType | None) -> None:
        _ANNOUNCED.signum = signum
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Interrupted(signum)

    # SIGINT too: a shell without job control starts background commands with SIGINT ignored,
    # and the user's `kill -INT` still means stop
    previous = {sig: signal.signal(sig, _raise) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
