"""Data-parallel helpers for the simulator's per-pixel numpy work.

A 1080p frame is ~2 M rays, each through ~100 numpy operations (ray set-up, the float64 hit
refinement, textures, shading). numpy releases the GIL inside each operation on a large
array, so blocks of pixels processed by a few threads run on as many cores, while the results
stay element for element what one thread computes: each block writes only its own rows of
preallocated outputs, and nothing is reduced across blocks. Reductions (the auto-exposure
percentile) and random draws stay in the caller, in their fixed order.

The helpers are no-ops on one core, and nested use (a block function that itself calls
:func:`for_blocks`) runs the inner call serially in its thread, so it cannot deadlock.
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

_T = TypeVar("_T")

_LOCK = threading.Lock()
_POOLS: dict[str, ThreadPoolExecutor] = {}
_STATE = threading.local()

#: Most threads the helpers use (the simulator's blocks are memory-bound past a few cores).
MAX_WORKERS = 8


def _forget_pools() -> None:
    """In a forked child the pools' threads do not exist: start new ones when needed."""
    global _LOCK
    _LOCK = threading.Lock()
    _POOLS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pools)


def workers() -> int:
    """Threads :func:`for_blocks` spreads over: the cores this process may run on, ≤ 8."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_WORKERS))


def _pool(name: str, size: int) -> ThreadPoolExecutor:
    with _LOCK:
        pool = _POOLS.get(name)
        if pool is None:
            pool = ThreadPoolExecutor(max_workers=size, thread_name_prefix=f"anomap-sim-{name}")
            _POOLS[name] = pool
        return pool


def for_blocks(fn: Callable[[slice], object], n: int, block: int) -> None:
    """Call ``fn(slice)`` once for each block ``[k·block, (k+1)·block) ∩ [0, n)``, on up to
    :func:`workers` threads (the caller's included); returns when all are done, re-raising
    the first exception. ``fn`` must only write its own slice of shared outputs."""
    if n <= 0:
        return
    slices = [slice(s, min(s + block, n)) for s in range(0, n, block)]
    helpers = min(workers(), len(slices)) - 1
    if helpers <= 0 or getattr(_STATE, "inside", False):
        for sl in slices:
            fn(sl)
        return
    counter = itertools.count()
    failed = threading.Event()

    def run() -> None:
        # Work sharing: each thread takes the next block until none is left (next() on an
        # itertools.count is atomic under the GIL).
        _STATE.inside = True
        try:
            while not failed.is_set():
                k = next(counter)
                if k >= len(slices):
                    return
                fn(slices[k])
        except BaseException:
            failed.set()
            raise
        finally:
            _STATE.inside = False

    futures = [_pool("blocks", MAX_WORKERS).submit(run) for _ in range(helpers)]
    try:
        run()
    finally:
        errors = [f.exception() for f in futures]  # waits for every helper
    for err in errors:
        if err is not None:
            raise err


def background(fn: Callable[[], _T]) -> Future[_T]:
    """Run ``fn()`` on a background thread (a random draw that releases the GIL, overlapping
    the ray cast and shading that do not depend on it); ``.result()`` waits for it. With one
    core it runs now, in the caller."""
    if workers() <= 1:
        done: Future[_T] = Future()
        try:
            done.set_result(fn())
        except BaseException as err:
            done.set_exception(err)
        return done
    return _pool("background", 1).submit(fn)
