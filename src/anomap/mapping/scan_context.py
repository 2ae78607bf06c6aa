"""Scan Context (Kim & Kim, IROS 2018): a place descriptor of a LiDAR scan, as Charron et al. use it
(Sec. 3.1) to find loop-closure candidates that odometry drift hides from a distance search.

A scan, levelled and centred on the sensor, is cut into ``rings`` x ``sectors`` polar bins out
to ``max_radius_m``; each bin holds the highest point in it (here: above the scan's lowest
point, so empty bins are 0). Two descriptors are compared column-wise by cosine distance at the
column shift (yaw) that fits best, eq. (5)-(6) of the paper; the ring key (the fraction of
occupied bins per ring, rotation invariant) pre-selects candidates, Sec. IV-B.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def scan_context(
    points: FloatArray, *, rings: int = 20, sectors: int = 60, max_radius_m: float = 80.0
) -> NDArray[np.float32]:
    """The descriptor (rings, sectors) float32 of ``points: (N, 3)``, levelled, sensor at origin.

    Sector 0 starts at +x and sectors go counter-clockwise (yaw), rings outwards.
    """
    desc = np.zeros((rings, sectors), dtype=np.float32)
    if points.shape[0] == 0:
        return desc
    r = np.hypot(points[:, 0], points[:, 1])
    keep = (r < max_radius_m) & (r > 1e-6)
    if not bool(keep.any()):
        return desc
    p = points[keep]
    r = r[keep]
    height = p[:, 2] - float(p[:, 2].min())
    ring = np.minimum((r / max_radius_m * rings).astype(np.intp), rings - 1)
    theta = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2.0 * np.pi)
    sector = np.minimum((theta / (2.0 * np.pi) * sectors).astype(np.intp), sectors - 1)
    flat = np.zeros(rings * sectors, dtype=np.float64)
    np.maximum.at(flat, ring * sectors + sector, height)
    return flat.reshape(rings, sectors).astype(np.float32)


def ring_key(descriptor: NDArray[np.float32]) -> FloatArray:
    """Rotation-invariant ring key (rings,): the fraction of occupied bins of each ring."""
    out: FloatArray = (descriptor > 0).mean(axis=1).astype(np.float64)
    return out


def scan_context_distance(
    query: NDArray[np.float32], candidate: NDArray[np.float32]
) -> tuple[float, int]:
    """Distance in [0, 1] between two descriptors and the column shift that gives it.

    Shift ``k`` means ``candidate`` rolled by ``k`` sectors matches ``query`` best: the query's
    sensor is turned by ``-k * 360 / sectors`` degrees (yaw, mod 360) from the candidate's.
    """
    a = query.astype(np.float64)
    b = candidate.astype(np.float64)
    sectors = a.shape[1]
    na = np.linalg.norm(a, axis=0)
    nb = np.linalg.norm(b, axis=0)
    an = np.divide(a, na, out=np.zeros_like(a), where=na > 0)
    bn = np.divide(b, nb, out=np.zeros_like(b), where=nb > 0)
    shifts = np.arange(sectors)
    # rolled[k][:, j] = b[:, j - k]: the candidate turned by k sectors
    index = (np.arange(sectors)[None, :] - shifts[:, None]) % sectors
    b_rolled = bn[:, index]  # (rings, shifts, sectors)
    nb_rolled = nb[index]  # (shifts, sectors)
    cos = np.einsum("rj,rkj->kj", an, b_rolled)
    valid = (na[None, :] > 0) & (nb_rolled > 0)
    counts = valid.sum(axis=1)
    dist = np.where(
        counts > 0, np.sum(np.where(valid, 1.0 - cos, 0.0), axis=1) / np.maximum(counts, 1), 1.0
    )
    best = int(np.argmin(dist))
    return float(dist[best]), best
