"""Work beside the main process: one call in a spawned worker while the caller goes on.

The main job has stages that only read their inputs (the thermal and the acoustic camera label
the same map independently). On two cores, running one of them in a worker process while the
caller runs the other halves their wall time; threads do not, because the labeling's many small
numpy steps hold the GIL between them. The worker is *spawned* (not forked): the caller may
hold threads (Open3D, KISS-ICP's TBB pool) that a fork would copy in an undefined state.

    later = beside(label, "acoustic", parallel=True)   # starts now
    thermal = label("thermal")
    acoustic = later()                                 # waits; re-raises the worker's error

The worker's warnings come back with its result and are raised again in the caller, so the
caller's filters and printer (the CLI's one line per warning) apply to them as to its own.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from typing import Any, TypeVar

from anomap.errors import AnomapWarning, warn_once

_T = TypeVar("_T")


def free_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        return os.cpu_count() or 1


def beside(fn: Callable[..., _T], /, *args: Any, parallel: bool = True) -> Callable[[], _T]:
    """Start ``fn(*args)`` in a worker process (``parallel`` and more than one core), or defer
    it to the call of the returned function (serial). ``fn`` and ``args`` must pickle: a
    module-level function of plain data. The returned function gives ``fn``'s result, or raises
    its exception, exactly once."""
    if not parallel or free_cores() < 2:
        return lambda: fn(*args)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    future = pool.submit(_with_warnings, fn, *args)

    def result() -> _T:
        try:
            value, caught = future.result()
        except BaseException as err:
            _reemit(getattr(err, _WARNINGS_ATTR, []))
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        _reemit(caught)
        return value

    return result


#: A worker's warnings, as (message, category, filename, lineno).
_Caught = list[tuple[Warning | str, type[Warning], str, int]]
_WARNINGS_ATTR = "_anomap_worker_warnings"


def _with_warnings(fn: Callable[..., _T], /, *args: Any) -> tuple[_T, _Caught]:
    """In the worker: ``fn(*args)`` and the warnings it raised. A spawned process has Python's
    own warning printer (a raw ``file:line: Category: text`` block) and none of the caller's
    filters, so its warnings go back to the caller to be said there, the caller's way."""
    import warnings

    with warnings.catch_warnings(record=True) as records:
        # the worker's own filters still apply ("default": once per place, as in the caller)
        try:
            value = fn(*args)
        except BaseException as err:
            with contextlib.suppress(AttributeError):  # an exception without a __dict__
                setattr(err, _WARNINGS_ATTR, _plain(records))
            raise
    return value, _plain(records)


def _plain(records: list[Any]) -> _Caught:
    """The recorded warnings as what pickles: a message that does not is sent as its text."""
    import pickle

    out: _Caught = []
    for w in records:
        message: Warning | str = w.message
        try:
            pickle.dumps(message)
        except Exception:
            message = str(message)
        out.append((message, w.category, str(w.filename), int(w.lineno)))
    return out


def _reemit(caught: _Caught) -> None:
    """In the caller: each worker warning as if raised here from its own place; an anomap
    :func:`~anomap.errors.warn_once` warning through warn_once again (said once, with the
    caller's own)."""
    import warnings

    for message, category, filename, lineno in caught:
        key = getattr(message, "once_key", "")
        if key and issubclass(category, AnomapWarning):
            warn_once(str(message), category, key=key)
        else:
            warnings.warn_explicit(
                message, category, filename, lineno, registry=_REGISTRY.setdefault(filename, {})
            )


#: Per source file, what was re-emitted ("default" filter: a place's warning once).
_REGISTRY: dict[str, dict[Any, Any]] = {}
