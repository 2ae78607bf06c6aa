from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anomap.core.time import (
    DEFAULT_SYNC_TOLERANCE_NS,
    associate_nearest,
    bracket,
    ns_to_s,
    s_to_ns,
)
from anomap.errors import InputError

EPOCH_NS = 1_700_000_000_123_456_789


def test_default_tolerance_is_seed_001_value() -> None:
    assert s_to_ns(0.05) == DEFAULT_SYNC_TOLERANCE_NS


def test_associate_nearest_basic() -> None:
    ref = np.array([0, 100, 200, 300], dtype=np.int64) + EPOCH_NS
    query = np.array([-60, 49, 51, 150, 310, 400], dtype=np.int64) + EPOCH_NS
    index, ok = associate_nearest(query, ref, tolerance_ns=50)
    assert index.dtype == np.int64
    assert index.tolist() == [0, 0, 1, 1, 3, 3]  # tie at 150 -> the earlier one
    assert ok.tolist() == [False, True, True, True, True, False]


def test_associate_nearest_tolerance_inclusive_and_empty() -> None:
    index, ok = associate_nearest(np.array([50]), np.array([0]), tolerance_ns=50)
    assert ok.tolist() == [True]
    index, ok = associate_nearest(np.array([1, 2]), np.array([], dtype=np.int64))
    assert index.tolist() == [-1, -1] and not ok.any()


def test_associate_nearest_rejects_bad_input() -> None:
    with pytest.raises(InputError):
        associate_nearest(np.array([1]), np.array([3, 1, 2]))
    with pytest.raises(InputError):
        associate_nearest(np.array([1.5]), np.array([1, 2]))
    with pytest.raises(InputError):
        associate_nearest(np.array([1]), np.array([1, 2]), tolerance_ns=-1)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(-(10**12), 10**12), min_size=1, max_size=30),
    st.lists(st.integers(-(10**12), 10**12), min_size=0, max_size=30),
    st.integers(0, 10**11),
)
def test_associate_nearest_matches_brute_force(ref: list[int], query: list[int], tol: int) -> None:
    r = np.sort(np.array(ref, dtype=np.int64)) + EPOCH_NS
    q = np.array(query, dtype=np.int64) + EPOCH_NS
    index, ok = associate_nearest(q, r, tolerance_ns=tol)
    d = np.abs(q[:, None] - r[None, :])
    best = d.min(axis=1) if q.size else np.zeros(0, dtype=np.int64)
    assert np.array_equal(d[np.arange(q.size), index], best)
    assert np.array_equal(ok, best <= tol)


def test_s_to_ns_and_back() -> None:
    assert s_to_ns(3) == 3_000_000_000
    assert isinstance(s_to_ns(3), int)
    assert s_to_ns(0.1) == 100_000_000
    assert s_to_ns(-0.25) == -250_000_000
    assert s_to_ns(1.5e-9) in (1, 2)
    assert ns_to_s(1_500_000_000) == 1.5
    arr = s_to_ns(np.array([0.1, 2.0, -1.5]))
    assert arr.dtype == np.int64 and arr.tolist() == [100_000_000, 2_000_000_000, -1_500_000_000]
    assert s_to_ns(np.array([1, 2])).tolist() == [1_000_000_000, 2_000_000_000]
    assert ns_to_s(np.array([1_500_000_000, -1])).tolist() == [1.5, -1e-9]
    with pytest.raises(InputError):
        s_to_ns(float("nan"))


def test_epoch_magnitude_keeps_float_precision() -> None:
    # float64 resolves ~238 ns at 1.7e9 s; the conversions must not add error beyond that.
    s = ns_to_s(EPOCH_NS)
    assert abs(s_to_ns(s) - EPOCH_NS) <= 120
    arr = ns_to_s(np.array([EPOCH_NS]))
    assert arr[0] == s
    assert s_to_ns(arr)[0] == s_to_ns(s)


@settings(max_examples=60, deadline=None)
@given(st.integers(-(10**15), 10**15))
def test_ns_round_trip_exact_below_float_resolution(ns: int) -> None:
    assert s_to_ns(ns_to_s(ns)) == ns
    assert s_to_ns(ns_to_s(np.array([ns])))[0] == ns


def test_bracket_weights_hits_gaps_and_ends() -> None:
    ref = np.array([0, 10, 20, 100], dtype=np.int64)
    q = np.array([-3, 0, 5, 10, 20, 50, 100, 104, 200], dtype=np.int64)
    i0, i1, alpha, ok = bracket(q, ref, max_gap_ns=50, extrapolate_ns=4)
    assert ok.tolist() == [True, True, True, True, True, False, True, True, False]
    assert i0.tolist()[:5] == [0, 0, 0, 1, 2] and i1.tolist()[:5] == [0, 0, 1, 1, 2]
    assert alpha.tolist()[:5] == [0.0, 0.0, 0.5, 0.0, 0.0]
    # Not ok: nearest end, safe to index.
    assert i0[5] == i1[5] == 2 and alpha[5] == 0.0
    assert i0[8] == i1[8] == 3
    assert (alpha >= 0).all() and (alpha < 1).all()


def test_bracket_rejects_unsorted_and_handles_empty() -> None:
    with pytest.raises(InputError):
        bracket(np.array([1]), np.array([1, 1]))
    i0, _, _, ok = bracket(np.array([1, 2]), np.array([], dtype=np.int64))
    assert not ok.any() and i0.tolist() == [0, 0]
