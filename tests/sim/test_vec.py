"""Row-wise products equal numpy's einsum bit for bit (so swapping them changes no output)."""

from __future__ import annotations

import itertools

import numpy as np

from anomap.sim import _vec

SPECIAL = (0.0, -0.0, 1.0, -1.0, 2.5, -3e-310, 1e308, -1e308, np.inf, -np.inf, np.nan)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal values, NaN where NaN, the same sign of every zero (a NaN's sign is free)."""
    nan = np.isnan(a)
    if not np.array_equal(nan, np.isnan(b)):
        return False
    return bool(
        np.array_equal(a[~nan], b[~nan])
        and np.array_equal(np.signbit(a[~nan]), np.signbit(b[~nan]))
    )


def _rows(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    special = np.array(list(itertools.product(SPECIAL, repeat=3)))
    normal = rng.normal(size=(5000, 3)) * rng.choice([1e-3, 1.0, 1e3], size=(5000, 1))
    rows = np.concatenate([special, normal])
    return rows[rng.permutation(len(rows))], rows[rng.permutation(len(rows))]


def test_products_equal_einsum_bit_for_bit() -> None:
    with np.errstate(all="ignore"):
        for seed in range(4):
            a, b = _rows(seed)
            assert _same(_vec.dot_rows(a, b), np.einsum("ij,ij->i", a, b))
            assert _same(_vec.norm_rows(a), np.sqrt(np.einsum("ij,ij->i", a, a)))
            for v in (a[7], a[123], b[5], np.array([0.3, -0.0, 2.0])):
                assert _same(_vec.dot_vec(a, v), np.einsum("ij,j->i", a, v))
            R = np.stack([a[11], b[12], a[13]])
            rot = _vec.rotate_rows(a, R)
            ref = np.einsum("ij,kj->ik", a, R)
            assert all(_same(rot[:, k], ref[:, k]) for k in range(3))


def test_strided_and_small_inputs() -> None:
    rng = np.random.default_rng(9)
    big = rng.normal(size=(1000, 7))
    a, b = big[:, 1:4], big[:, 3:6]  # non-contiguous rows
    assert _same(_vec.dot_rows(a, b), np.einsum("ij,ij->i", a, b))
    for n in (0, 1, 2, 3, 7, 16, 33):
        x, y = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        assert _same(_vec.dot_rows(x, y), np.einsum("ij,ij->i", x, y))
    out = np.empty(1000)
    assert _vec.dot_rows(a, b, out=out) is out
