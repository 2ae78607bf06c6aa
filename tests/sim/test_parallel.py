"""Block-parallel helpers: every block done once, errors re-raised, nesting safe."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from anomap.sim import _parallel


def test_every_block_once_and_results_equal_serial() -> None:
    x = np.random.default_rng(0).normal(size=100_003)
    out = np.full(x.size, np.nan)
    seen: list[tuple[int, int]] = []
    lock = threading.Lock()

    def block(sl: slice) -> None:
        out[sl] = np.sqrt(np.abs(x[sl])) * 3.0
        with lock:
            seen.append((sl.start, sl.stop))

    _parallel.for_blocks(block, x.size, 4096)
    np.testing.assert_array_equal(out, np.sqrt(np.abs(x)) * 3.0)
    assert sorted(seen) == [(s, min(s + 4096, x.size)) for s in range(0, x.size, 4096)]
    _parallel.for_blocks(block, 0, 4096)  # nothing to do


def test_errors_are_raised_and_nesting_runs_serially() -> None:
    def bad(sl: slice) -> None:
        if sl.start == 8:
            raise ValueError("block 8")

    with pytest.raises(ValueError, match="block 8"):
        _parallel.for_blocks(bad, 64, 4)
    total = np.zeros(64)

    def outer(sl: slice) -> None:
        def inner(sub: slice) -> None:
            total[sl.start + sub.start : sl.start + sub.stop] += 1.0

        _parallel.for_blocks(inner, sl.stop - sl.start, 2)

    _parallel.for_blocks(outer, 64, 8)
    np.testing.assert_array_equal(total, 1.0)


def test_background_returns_the_value_and_the_error() -> None:
    assert _parallel.background(lambda: 41 + 1).result() == 42

    def fail() -> int:
        raise RuntimeError("draw failed")

    with pytest.raises(RuntimeError, match="draw failed"):
        _parallel.background(fail).result()
    assert 1 <= _parallel.workers() <= _parallel.MAX_WORKERS
