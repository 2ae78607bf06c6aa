"""Time: integer nanoseconds in data, seconds only at the edges; matching stamps across sensors.

Stamps are int64 nanoseconds since the epoch (about 1.7e18 today). A float64 second count of that
size resolves only ~240 ns, so arithmetic on stamps stays in integers and converts to seconds
last, on differences where possible.
"""

from __future__ import annotations

from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError

NS_PER_S = 1_000_000_000

DEFAULT_SYNC_TOLERANCE_NS = 50_000_000
"""Two sensor frames count as simultaneous when their stamps differ by at most 0.05 s
(TA-Mapping, Sec. 4: "Given the time acquisition difference lower than 0.05 s, the data is
considered to be gathered at the same time")."""


@overload
def ns_to_s(stamp_ns: int) -> float: ...
@overload
def ns_to_s(stamp_ns: NDArray[np.integer]) -> NDArray[np.float64]: ...
def ns_to_s(stamp_ns: int | NDArray[np.integer]) -> float | NDArray[np.float64]:
    """Seconds from integer nanoseconds: ``stamp_ns: int`` or ``(N,) int64`` array.

    A Python int is divided exactly and rounded once (Python's int true division is correctly
    rounded); arrays are split into whole seconds and the remainder so the only rounding is the
    final float64 sum, instead of the ~256 ns error of ``stamp_ns * 1e-9`` at epoch magnitude.
    """
    if isinstance(stamp_ns, int | np.integer):
        return int(stamp_ns) / NS_PER_S
    arr = np.asarray(stamp_ns)
    if not np.issubdtype(arr.dtype, np.integer):
        msg = f"ns_to_s needs integer nanoseconds, got dtype {arr.dtype}; use s_to_ns for seconds"
        raise InputError(msg)
    whole, rest = np.divmod(arr.astype(np.int64), NS_PER_S)
    # Give the remainder the sign of the stamp: -1 ns is 0 s + (-1e-9), not -1 s + 0.999999999.
    neg = (whole < 0) & (rest > 0)
    whole = np.where(neg, whole + 1, whole)
    rest = np.where(neg, rest - NS_PER_S, rest)
    out: NDArray[np.float64] = whole.astype(np.float64) + rest.astype(np.float64) / NS_PER_S
    return out


@overload
def s_to_ns(stamp_s: int | float) -> int: ...
@overload
def s_to_ns(stamp_s: NDArray[np.floating] | NDArray[np.integer]) -> NDArray[np.int64]: ...
def s_to_ns(
    stamp_s: int | float | NDArray[np.floating] | NDArray[np.integer],
) -> int | NDArray[np.int64]:
    """Integer nanoseconds from seconds: exact for ints, rounded to the nearest ns for floats.

    stamp_s: int, float, or (N,) array. Floats are split into whole seconds and fraction first
    (the subtraction is exact), so the rounding error is that of the fraction, well under 1 ns,
    and not that of ``stamp_s * 1e9`` (~256 ns at epoch magnitude). Non-finite -> InputError.
    """
    if isinstance(stamp_s, int | np.integer):
        return int(stamp_s) * NS_PER_S
    if isinstance(stamp_s, float | np.floating):
        if not np.isfinite(stamp_s):
            msg = f"time {stamp_s!r} s is not finite; check the stamp source"
            raise InputError(msg)
        whole_s = int(np.floor(stamp_s))
        return whole_s * NS_PER_S + round((float(stamp_s) - whole_s) * NS_PER_S)
    arr = np.asarray(stamp_s)
    if np.issubdtype(arr.dtype, np.integer):
        out_i: NDArray[np.int64] = arr.astype(np.int64) * NS_PER_S
        return out_i
    arr = arr.astype(np.float64)
    if not bool(np.all(np.isfinite(arr))):
        msg = "times in seconds contain NaN or inf; check the stamp source"
        raise InputError(msg)
    whole = np.floor(arr)
    frac_ns = np.rint((arr - whole) * NS_PER_S).astype(np.int64)
    out: NDArray[np.int64] = whole.astype(np.int64) * NS_PER_S + frac_ns
    return out


def _as_stamps(a: ArrayLike, name: str) -> NDArray[np.int64]:
    arr = np.asarray(a)
    if arr.ndim != 1:
        msg = f"{name} must be a (N,) array of int64 nanoseconds, got shape {arr.shape}"
        raise InputError(msg)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        msg = f"{name} must be integer nanoseconds, got dtype {arr.dtype}; convert with s_to_ns"
        raise InputError(msg)
    return arr.astype(np.int64, copy=False)


def _check_sorted(ref: NDArray[np.int64], name: str) -> None:
    if ref.size > 1 and not bool(np.all(ref[1:] >= ref[:-1])):
        msg = f"{name} must be sorted ascending; sort the reference stamps (np.sort) first"
        raise InputError(msg)


def associate_nearest(
    query_ns: ArrayLike,
    ref_ns: ArrayLike,
    *,
    tolerance_ns: int = DEFAULT_SYNC_TOLERANCE_NS,
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """For every query stamp, the reference stamp nearest in time.

    query_ns: (M,) int64, any order. ref_ns: (N,) int64, sorted ascending (repeats allowed).
    tolerance_ns: largest accepted ``|query - ref|``, inclusive; the default is TA-Mapping's
        0.05 s (at ns resolution "lower than" and "at most" differ by one nanosecond).
    Returns ``index: (M,) int64`` of the nearest reference (the earlier one on a tie; still set
    when too far, so callers can report the gap; -1 only when ``ref_ns`` is empty) and
    ``ok: (M,) bool``, True where the nearest lies within the tolerance.
    """
    q = _as_stamps(query_ns, "query_ns")
    ref = _as_stamps(ref_ns, "ref_ns")
    _check_sorted(ref, "ref_ns")
    if tolerance_ns < 0:
        msg = f"tolerance_ns must be >= 0, got {tolerance_ns}"
        raise InputError(msg)
    if ref.size == 0:
        return np.full(q.shape, -1, dtype=np.int64), np.zeros(q.shape, dtype=bool)
    right = np.clip(np.searchsorted(ref, q, side="left"), 0, ref.size - 1)
    left = np.clip(right - 1, 0, ref.size - 1)
    d_left = np.abs(q - ref[left])
    d_right = np.abs(q - ref[right])
    index = np.where(d_left <= d_right, left, right).astype(np.int64)
    ok = np.minimum(d_left, d_right) <= tolerance_ns
    return index, ok


def bracket(
    query_ns: ArrayLike,
    ref_ns: ArrayLike,
    *,
    max_gap_ns: int | None = None,
    extrapolate_ns: int = 0,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_]]:
    """The two reference stamps around each query and the interpolation weight between them.

    query_ns: (M,) int64; ref_ns: (N,) int64, strictly increasing (N >= 1 for any ok).
    max_gap_ns: a query between two references further apart than this is not ok (a dropout
        in the data; interpolating across it would invent motion). A query exactly on a
        reference is ok whatever the gaps around it.
    extrapolate_ns: a query before the first / after the last reference by at most this much
        is ok and clamped to that end (``i0 == i1``, ``alpha == 0``); nothing is extrapolated.
    Returns ``i0, i1: (M,) int64``, ``alpha: (M,) float64`` in [0, 1) with the value at the query
    ``(1 - alpha) * v[i0] + alpha * v[i1]``, and ``ok: (M,) bool``. Not-ok queries get the
    nearest end (``i0 == i1``, ``alpha == 0``) so that indexing with them stays safe.
    """
    q = _as_stamps(query_ns, "query_ns")
    ref = _as_stamps(ref_ns, "ref_ns")
    if ref.size > 1 and not bool(np.all(ref[1:] > ref[:-1])):
        msg = "reference stamps must be strictly increasing; sort them and drop duplicates"
        raise InputError(msg)
    if extrapolate_ns < 0 or (max_gap_ns is not None and max_gap_ns < 0):
        msg = f"extrapolate_ns and max_gap_ns must be >= 0, got {extrapolate_ns}, {max_gap_ns}"
        raise InputError(msg)
    m = q.shape[0]
    if ref.size == 0:
        zeros_i = np.zeros(m, dtype=np.int64)
        return zeros_i, zeros_i.copy(), np.zeros(m), np.zeros(m, dtype=bool)
    last = ref.size - 1
    # side="right" puts an exact hit at i0, so alpha is exactly 0 there.
    i0 = np.searchsorted(ref, q, side="right").astype(np.int64) - 1
    before = i0 < 0
    after = q >= ref[last]
    inside = ~before & ~after
    i0 = np.clip(i0, 0, last)
    i1 = np.where(inside, i0 + 1, i0)
    alpha = np.zeros(m, dtype=np.float64)
    span = ref[i1[inside]] - ref[i0[inside]]
    # Differences of int64 stamps are exact; only the ratio is rounded.
    alpha[inside] = (q[inside] - ref[i0[inside]]) / span
    exact = q == ref[i0]
    ok = inside.copy()
    if max_gap_ns is not None:
        ok[inside] = span <= max_gap_ns
    ok |= exact
    ok |= before & (ref[0] - q <= extrapolate_ns)
    ok |= after & (q - ref[last] <= extrapolate_ns)
    i1 = np.where(exact, i0, i1)
    bad = ~ok
    # A query inside a gap that is too wide goes to the nearer of its two references.
    nearer = np.where(alpha < 0.5, i0, i1)
    i0 = np.where(bad, nearer, i0)
    i1 = np.where(bad, nearer, i1)
    alpha[bad] = 0.0
    return i0, i1, alpha, ok
