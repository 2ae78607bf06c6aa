"""Row-wise 3-vector products for the simulator's per-ray hot paths, column by column.

Not ``@``: numpy sends ``(N, 3) @ (3, 3)`` to BLAS, whose threads spin on such skinny products
(15x slower than einsum on a busy machine, and slower still with the OPENBLAS_CORETYPE this
machine sets). Not ``np.einsum`` either: for a 3-term reduction it is ~2.5x slower than three
column products and two adds. The terms are summed in einsum's order, ``(x0 y0 + x2 y2) +
x1 y1``, and the zero is made positive as einsum's accumulator does, so every value (zero signs
included) equals that of ``np.einsum("ij,ij->i", a, b)`` in numpy 2 (tests/sim/test_vec.py):
swapping one for the other changes no simulated byte.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def dot_rows(a: FloatArray, b: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """(N,) ``a[i] · b[i]`` of a, b (N, 3) (``out``: an (N,) float64 array to write into)."""
    r: FloatArray = np.multiply(a[:, 0], b[:, 0], out=out)
    t = a[:, 2] * b[:, 2]
    r += t
    np.multiply(a[:, 1], b[:, 1], out=t)
    r += t
    r += 0.0  # -0 -> +0
    return r


def dot_vec(a: FloatArray, v: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """(N,) ``a[i] · v`` of a (N, 3) and v (3,)."""
    v0, v1, v2 = float(v[0]), float(v[1]), float(v[2])
    r: FloatArray = np.multiply(a[:, 0], v0, out=out)
    t = a[:, 2] * v2
    r += t
    np.multiply(a[:, 1], v1, out=t)
    r += t
    r += 0.0
    return r


def norm_rows(a: FloatArray) -> FloatArray:
    """(N,) Euclidean norms of the rows of a (N, 3)."""
    r = dot_rows(a, a)
    np.sqrt(r, out=r)
    return r


def rotate_rows(a: FloatArray, R: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """``a @ R.T`` for a (N, 3), R (3, 3): every row rotated by R."""
    res: FloatArray = np.empty(a.shape) if out is None else out
    col = np.empty(a.shape[0])
    for k in range(3):
        dot_vec(a, R[k], out=col)
        res[:, k] = col
    return res
