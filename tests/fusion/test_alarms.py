"""Alarms above fixed levels, DBSCAN clustering, and thermal warnings against the surroundings."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.fusion.alarms import alarm_mask, cluster_points, ring_statistics, thermal_warnings


def test_alarm_is_strictly_above_the_level_and_never_unseen() -> None:
    v = np.array([49.9, 50.0, 50.1, np.nan, np.inf * -1, 80.0])
    assert alarm_mask(v, threshold=50.0).tolist() == [False, False, True, False, False, True]


def _brute_dbscan(p: np.ndarray, eps: float, min_points: int) -> list[set[int]]:
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    nb = d < eps  # query_pairs uses <= r; no ties in random data
    core = nb.sum(axis=1) >= min_points
    clusters: list[set[int]] = []
    seen: set[int] = set()
    for i in np.flatnonzero(core):
        if i in seen:
            continue
        stack, members = [int(i)], set()
        while stack:
            j = stack.pop()
            if j in members:
                continue
            members.add(j)
            if core[j]:
                stack.extend(int(k) for k in np.flatnonzero(nb[j] & core))
        seen |= members
        clusters.append(members)
    return clusters


@pytest.mark.parametrize("min_points", [1, 4])
def test_clusters_are_dbscans(min_points: int) -> None:
    rng = np.random.default_rng(0)
    p = np.concatenate([rng.normal(c, 0.05, (60, 3)) for c in ([0, 0, 0], [1, 0, 0], [0, 2, 1])])
    p = np.concatenate([p, rng.uniform(-1, 3, (40, 3))])
    labels = cluster_points(p, distance_m=0.08, min_points=min_points)
    cores = _brute_dbscan(p, 0.08, min_points)
    got = [set(np.flatnonzero(labels == k).tolist()) for k in range(labels.max() + 1)]
    # every DBSCAN core set lies in exactly one of our clusters, and the counts agree
    assert len(got) == len(cores)
    for c in cores:
        assert sum(1 for g in got if c <= g) == 1
    assert labels[0] == 0  # numbered by first appearance
    if min_points > 1:
        assert (labels == -1).any()


def test_single_linkage_chains_and_bad_input() -> None:
    chain = np.column_stack([np.arange(0, 1, 0.05), np.zeros(20), np.zeros(20)])
    far = chain + np.array([5.0, 0.0, 0.0])
    labels = cluster_points(np.concatenate([chain, far]), distance_m=0.06)
    assert labels.tolist() == [0] * 20 + [1] * 20
    assert cluster_points(np.zeros((0, 3)), distance_m=0.1).size == 0
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        cluster_points(np.zeros((3, 2)), distance_m=0.1)
    with pytest.raises(InputError, match="> 0"):
        cluster_points(chain, distance_m=0.0)


def wall_with(patches: list[tuple[float, float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """A 4 x 2 m wall at 22 °C (2 cm grid) with disks (x, z, radius, °C)."""
    x, z = np.meshgrid(np.arange(0, 4, 0.02), np.arange(0, 2, 0.02))
    p = np.column_stack([x.ravel(), np.zeros(x.size), z.ravel()])
    t = np.full(len(p), 22.0)
    for cx, cz, r, temp in patches:
        t[np.hypot(p[:, 0] - cx, p[:, 2] - cz) < r] = temp
    return p, t


def test_ring_median_is_the_surroundings() -> None:
    p, t = wall_with([(1.0, 1.0, 0.1, 40.0)])
    cluster = np.flatnonzero(t > 30)
    median, count = ring_statistics(p, t, cluster, inner_m=0.1, outer_m=0.4)
    assert median == pytest.approx(22.0) and count > 100
    assert ring_statistics(p, t, np.zeros(0, dtype=int), inner_m=0.1, outer_m=0.4)[1] == 0


def test_warm_parts_clearly_above_their_surroundings_are_warnings() -> None:
    # a 40 °C display, a 33 °C healthy module, a 68 °C relay with its 45 °C rim
    p, t = wall_with(
        [
            (1.0, 1.0, 0.15, 40.0),
            (2.5, 1.0, 0.05, 33.0),
            (3.4, 1.0, 0.08, 45.0),
            (3.4, 1.0, 0.04, 68.0),
        ]
    )
    alarm = alarm_mask(t, threshold=50.0)
    found = thermal_warnings(
        p,
        t,
        alarm=alarm,
        min_temperature_c=35.0,
        min_contrast_c=10.0,
        ring_inner_m=0.15,
        ring_outer_m=0.6,
        min_ring_points=10,
        cluster_distance_m=0.1,
        exclude_distance_m=0.2,
    )
    assert len(found) == 1  # the display; the module is below 35 °C, the rim is the relay's
    (w,) = found
    assert w.peak_c == 40.0 and w.surroundings_c == pytest.approx(22.0)
    assert w.contrast_c == pytest.approx(18.0)
    assert np.all(np.hypot(p[w.indices, 0] - 1.0, p[w.indices, 2] - 1.0) < 0.15)
    # a warm but uniform room makes no warning: no contrast
    uniform = np.full(len(p), 38.0)
    assert not thermal_warnings(
        p,
        uniform,
        alarm=np.zeros(len(p), bool),
        min_temperature_c=35.0,
        min_contrast_c=10.0,
        ring_inner_m=0.15,
        ring_outer_m=0.6,
        min_ring_points=10,
        cluster_distance_m=0.1,
        exclude_distance_m=0.2,
    )


def test_large_clouds_cluster_on_voxels() -> None:
    rng = np.random.default_rng(5)
    a = rng.uniform([0, 0, 0], [1, 1, 0.01], (8000, 3))
    b = a + np.array([1.5, 0.0, 0.0])
    p = np.concatenate([a, b])
    exact = cluster_points(p, distance_m=0.05)
    coarse = cluster_points(p, distance_m=0.05, max_points=1000)
    assert exact.max() == coarse.max() == 1
    np.testing.assert_array_equal(exact, coarse)
