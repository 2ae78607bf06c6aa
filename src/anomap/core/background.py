"""Work beside the main process: one call in a spawned worker while the caller goes on.

The main job has stages that only read their inputs (the thermal and the acoustic camera label
the same map independently). On two cores, running one of them in a worker process while the
caller runs the other halves their wall time; threads do not, because the labeling's many small
numpy steps hold the GIL between them. The worker is *spawned* (not forked): the caller may
hold threads (Open3D, KISS-ICP's TBB pool) that a fork would copy in an undefined state.

    later = beside(label, "acoustic", parallel=True)   # starts now
    thermal = label("thermal")
    acoustic = later()                                 # waits; re-raises the worker's error

:class:`Worker` is the same worker started early and used for several calls: ``anomap
inspect`` starts it with the run, so that its start (a fresh interpreter importing numpy and
anomap) overlaps the odometry; it then maps the later part of the LiDAR sweeps (the map pass) and
labels the acoustic camera.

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
    its exception, exactly once. A :class:`Worker` for one call."""
    worker = Worker(parallel=parallel)
    later = worker.submit(fn, *args)

    def result() -> _T:
        try:
            return later()
        finally:
            worker.close()

    return result


class Worker:
    """One spawned worker process started now and used later, so that its start (a fresh
    interpreter importing numpy and anomap, ~1 s) overlaps the caller's own work:

        with Worker("anomap.mapping.map_builder", parallel=True) as worker:
            ...                                   # the worker starts and imports meanwhile
            later = worker.submit(fn, *args)      # runs in the worker
            mine = fn(*other_args)                # runs here at the same time
            theirs = later()

    Calls run one after the other in the order submitted. Serial (``parallel`` false, or one
    core), :meth:`submit` defers ``fn(*args)`` to the call of the returned function, as
    :func:`beside` does. :meth:`close` (the ``with`` block's end) waits for the worker to exit.
    """

    def __init__(self, *imports: str, parallel: bool = True) -> None:
        import multiprocessing

        # never from inside a worker: a script without a __main__ guard re-runs in its workers
        self.parallel = parallel and free_cores() >= 2 and multiprocessing.parent_process() is None
        self._pool: Any = None
        if self.parallel:
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context("spawn")
            )
            self._pool.submit(_import, imports)

    def submit(self, fn: Callable[..., _T], /, *args: Any) -> Callable[[], _T]:
        """Start ``fn(*args)`` in the worker (it and ``args`` must pickle); the returned
        function gives its result, or raises its exception (the worker's warnings re-raised
        here first), exactly once."""
        if self._pool is None:
            return lambda: fn(*args)
        from concurrent.futures.process import BrokenProcessPool

        future = self._pool.submit(_with_warnings, fn, *args)

        def result() -> _T:
            try:
                value, caught = future.result()
            except BrokenProcessPool:
                # the worker did not start or died (e.g. a script calling anomap without
                # `if __name__ == "__main__":`, which a spawned process runs again): do it here
                warn_once(
                    "the worker process failed, so this run uses one core; a script that "
                    'calls anomap should do so under `if __name__ == "__main__":`',
                    AnomapWarning,
                    key="worker-broken",
                )
                return fn(*args)
            except BaseException as err:
                _reemit(getattr(err, _WARNINGS_ATTR, []))
                raise
            _reemit(caught)
            out: _T = value
            return out

        return result

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> Worker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _import(modules: tuple[str, ...]) -> None:
    """In a new worker: the modules its calls will need, imported while the caller works."""
    import importlib

    for name in modules:
        importlib.import_module(name)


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
