"""Feature kernels (STF-Inspector Eq. 4-8, Fig. 9) on synthetic data of known change."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anomap.change.features import (
    FeatureVector,
    aggregate,
    ambient_deltas,
    density_corrected,
    hausdorff_distance,
    history_score,
    mask_missing_ratio,
    nn_distances,
    percentile_distance,
    plane_distances,
    ring_contrast,
    spot_contrast,
)
from anomap.mapping.align import estimate_normals


def _box_surface(n_per_face: int = 40, size: float = 0.4, seed: int = 0) -> np.ndarray:
    """Points on the surface of an axis-aligned cube (grid on each face)."""
    g = np.linspace(-size / 2, size / 2, n_per_face)
    u, v = np.meshgrid(g, g)
    u, v = u.ravel(), v.ravel()
    faces = []
    for axis in range(3):
        for sign in (-1, 1):
            p = np.zeros((u.size, 3))
            others = [a for a in range(3) if a != axis]
            p[:, axis] = sign * size / 2
            p[:, others[0]], p[:, others[1]] = u, v
            faces.append(p)
    return np.concatenate(faces)


def test_box_moved_15_mm_reads_15_mm() -> None:
    box = _box_surface()
    moved = box + np.array([0.0, 0.0, 0.015])
    d = percentile_distance(box, moved, percentile=90)
    # the faces normal to the shift are 15 mm apart; in-plane faces slide along themselves
    assert d == pytest.approx(0.015, abs=0.0015)
    assert percentile_distance(box, box, percentile=90) == pytest.approx(0.0, abs=1e-12)


def _plane_samples(spacing_m: float, *, offset_m: tuple[float, float], z_m: float) -> np.ndarray:
    g = np.arange(0.0, 0.6, spacing_m)
    u, v = np.meshgrid(g + offset_m[0], g + offset_m[1])
    return np.column_stack([u.ravel(), v.ravel(), np.full(u.size, z_m)])


def test_plane_distance_sees_a_normal_shift_through_the_sampling() -> None:
    # two 8 mm samplings of a tile half a spacing apart in-plane, the second 5 mm lower: point
    # to point the sampling alone is ~6 mm, point to plane it is the 5 mm shift
    base = _plane_samples(0.008, offset_m=(0.0, 0.0), z_m=0.0)
    same = _plane_samples(0.008, offset_m=(0.004, 0.004), z_m=0.0)
    moved = _plane_samples(0.008, offset_m=(0.004, 0.004), z_m=-0.005)
    normals = estimate_normals(base, radius_m=0.05, max_nn=8)
    assert np.allclose(np.abs(normals[:, 2]), 1.0)
    inner = (np.abs(moved[:, :2] - 0.3) < 0.25).all(axis=1)  # away from the tile's edge
    for q, want in ((same, 0.0), (moved, 0.005)):
        d_pp, nn = nn_distances(q[inner], base, return_index=True)
        d_pl = plane_distances(q[inner], base, normals, nn)
        assert np.percentile(d_pl, 90) == pytest.approx(want, abs=2e-4)
        assert np.percentile(d_pp, 90) > want + 0.002  # the sampling's share
    # nothing within reach reads the cap
    far = np.array([[5.0, 5.0, 5.0]])
    _, nn = nn_distances(far, base, max_distance_m=0.1, return_index=True)
    assert plane_distances(far, base, normals, nn, max_distance_m=0.1)[0] == 0.1


def test_percentile_distance_is_robust_to_outliers_and_partial_views() -> None:
    box = _box_surface()
    rng = np.random.default_rng(1)
    noisy = np.concatenate([box, rng.uniform(-1.0, 1.0, (30, 3))])  # 30 stray returns
    partial = box[box[:, 0] < 0.1]  # the other view sees only part of it
    assert hausdorff_distance(box, noisy) > 0.2
    assert percentile_distance(box, noisy, percentile=90) < 0.003
    assert hausdorff_distance(box, partial) > 0.05
    # the minimum of the two directions looks at the overlap (Eq. 8)
    assert percentile_distance(box, partial, percentile=90) < 0.003


def test_max_query_points_subset_keeps_the_percentile() -> None:
    box = _box_surface(60)
    moved = box + np.array([0.0, 0.02, 0.0])
    full = percentile_distance(box, moved)
    sub = percentile_distance(box, moved, max_query_points=1000)
    assert sub == pytest.approx(full, abs=0.001)


def test_density_correction_removes_sampling_only() -> None:
    assert density_corrected(0.0182, 0.01) == pytest.approx(0.0, abs=1e-3)
    assert density_corrected(0.05, 0.001) == pytest.approx(0.05, abs=1e-3)


def test_ring_contrast_measures_object_against_its_periphery() -> None:
    t = np.full((60, 80), 20.0)
    mask = np.zeros((60, 80), dtype=bool)
    mask[20:40, 30:50] = True
    t[mask] = 25.0
    t[0:5, :] = 90.0  # a hot pipe far from the ring does not count
    rc = ring_contrast(t, mask, ring_width_px=4)
    assert rc.contrast_c == pytest.approx(5.0)
    assert rc.ring_pixels == (28 * 28 - 20 * 20)
    # relative thermal difference: the ambient rises by 2 K, object and ring alike -> 0
    rc2 = ring_contrast(t + 2.0, mask, ring_width_px=4)
    assert rc2.contrast_c - rc.contrast_c == pytest.approx(0.0)
    # a leak cools the object by 3 K -> -3
    t3 = t.copy()
    t3[mask] -= 3.0
    assert ring_contrast(t3, mask, ring_width_px=4).contrast_c - rc.contrast_c == pytest.approx(-3)


def test_spot_contrast_sees_a_patch_the_mean_dilutes() -> None:
    rng = np.random.default_rng(0)
    base = 24.0 + rng.normal(0, 0.03, 5000)
    test = base + 1.0  # ambient +1 K
    test[:250] -= 2.0  # a wet patch on 5 % of the object, 2 K colder
    spot = spot_contrast(test, base, test_ring_c=25.0, baseline_ring_c=24.0, percentile=2)
    assert spot == pytest.approx(-2.0, abs=0.1)
    assert abs(float(test.mean() - base.mean()) - 1.0) < 0.15  # the mean barely moves
    assert spot_contrast(test, base, percentile=2, mode="absolute") == pytest.approx(-1.0, abs=0.1)
    assert math.isnan(spot_contrast(np.array([]), base))


def test_history_score_downweights_objects_that_vary_anyway() -> None:
    # object 0: -3 K against baselines that disagree by 2 K; object 1: -1 K, they agree
    x = np.array([[-5.0, -1.0], [-3.0, -1.02], [-1.0, -0.98]])
    assert history_score(x, floor=0.15) == pytest.approx(-1.0 / 0.15, rel=1e-6)
    assert history_score(np.zeros((0, 0)), floor=0.1) == 0.0


def test_eta_aggregate_and_ambient() -> None:
    # Eq. 4: 2 of 10 objects missing in baseline 1, none in baseline 2
    assert mask_missing_ratio(np.array([2, 0]), 10) == pytest.approx(0.1)
    assert mask_missing_ratio(np.array([], dtype=int), 0) == 0.0
    # Eq. 5: mean over baselines of the max over objects, NaN skipped
    x = np.array([[0.01, 0.03, np.nan], [0.02, np.nan, 0.05]])
    assert aggregate(x) == pytest.approx(0.04)
    assert aggregate(x, over_objects="min") == pytest.approx(0.015)
    assert aggregate(np.full((2, 2), np.nan)) == 0.0
    # Eq. 6
    dte, dhe = ambient_deltas(25.0, 0.6, np.array([24.0, 23.0]), np.array([0.5, 0.5]))
    assert (dte, dhe) == (pytest.approx(1.5), pytest.approx(0.1))
    assert ambient_deltas(25.0, 0.6, np.array([np.nan]), np.array([np.nan])) == (0.0, 0.0)


def test_feature_vector_round_trip() -> None:
    names = FeatureVector.names()
    fv = FeatureVector.from_dict({n: (3 if n.startswith("n_") else 0.5) for n in names})
    assert FeatureVector.from_dict(fv.as_dict()) == fv
    assert fv.select(("eta", "delta_he")).tolist() == [0.5, 0.5]
    with pytest.raises(KeyError):
        FeatureVector.from_dict({"eta": 0.0})
