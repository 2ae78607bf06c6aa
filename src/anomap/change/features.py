"""Feature kernels of the STF-Inspector (Eq. 4-8, Fig. 8-9) and the feature record.

Pure functions of numpy arrays; nearest neighbours by scipy's ``cKDTree``:

- :func:`nn_distances`, :func:`percentile_distance` (Eq. 8), :func:`hausdorff_distance` (Eq. 7):
  the object point-cloud difference after the global transform (Fig. 8);
- :func:`ring_contrast`: an object's mean temperature minus its peripheral ring's (Fig. 9);
  the relative thermal difference ΔT_ij is this contrast in the test minus the baseline's;
- :func:`spot_contrast` (ours): the low percentile of an object's per-point temperature change
  relative to its own median change; a leak cools a patch of a tile or beam, which the object
  mean of Fig. 9 dilutes;
- :func:`aggregate` (Eq. 5), :func:`mask_missing_ratio` (Eq. 4), :func:`ambient_deltas` (Eq. 6),
  :func:`anomap.core.air.wet_bulb_c` (Stull 2011) gives the 'undecidable' leak outcome.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, asdict, dataclass, fields
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


# --- geometry ------------------------------------------------------------------------------------


def subsample(points: FloatArray, *, max_points: int, seed: int = 0) -> FloatArray:
    """At most ``max_points`` rows of ``points`` (N, k), a fixed random subset when N is larger."""
    if points.shape[0] <= max_points:
        return points
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(points.shape[0], size=max_points, replace=False))
    return points[idx]


@overload
def nn_distances(
    query: FloatArray,
    reference: FloatArray | Any,
    *,
    max_distance_m: float = ...,
    return_index: Literal[False] = ...,
) -> FloatArray: ...
@overload
def nn_distances(
    query: FloatArray,
    reference: FloatArray | Any,
    *,
    max_distance_m: float = ...,
    return_index: Literal[True],
) -> tuple[FloatArray, NDArray[np.intp]]: ...
def nn_distances(
    query: FloatArray,
    reference: FloatArray | Any,
    *,
    max_distance_m: float = math.inf,
    return_index: bool = False,
) -> FloatArray | tuple[FloatArray, NDArray[np.intp]]:
    """Distance (M,) from each query point (M, 3) to its nearest reference point.

    reference: (N, 3) points or a prebuilt ``scipy.spatial.cKDTree`` of them. Distances are
    capped at ``max_distance_m`` (a point without a neighbour that close reads that value).
    return_index: also the neighbour's index (M,), N where there is none that close.
    """
    from scipy.spatial import cKDTree

    tree = reference if isinstance(reference, cKDTree) else cKDTree(np.asarray(reference))
    if query.shape[0] == 0:
        empty = np.zeros(0)
        return (empty, np.zeros(0, dtype=np.intp)) if return_index else empty
    bound = max_distance_m if math.isfinite(max_distance_m) else np.inf
    d, idx = tree.query(query, k=1, distance_upper_bound=bound)
    out: FloatArray = np.minimum(np.asarray(d, dtype=np.float64), max_distance_m)
    return (out, np.asarray(idx, dtype=np.intp)) if return_index else out


def plane_distances(
    query: FloatArray,
    points: FloatArray,
    normals: FloatArray,
    nn: NDArray[np.intp],
    *,
    max_distance_m: float = math.inf,
) -> FloatArray:
    """(M,) distance of each query point (M, 3) to the tangent plane of its nearest reference
    point (``nn`` (M,) into ``points`` (N, 3) and their unit ``normals``; N: none), capped.

    Ours, beside Eq. 8's point-to-point distance: two samplings of one surface are apart by
    about their spacing point to point (~8 mm for the plenum's duct at 2 m, as much as the
    seed's smallest displacement) but only by the depth noise along the normal. A shift
    within the surface's own plane does not show here; the point-to-point distance and the
    per-view maps see those."""
    out = np.full(query.shape[0], max_distance_m, dtype=np.float64)
    ok = nn < points.shape[0]
    if ok.any():
        d = np.abs(np.einsum("ij,ij->i", query[ok] - points[nn[ok]], normals[nn[ok]]))
        out[ok] = np.minimum(d, max_distance_m)
    return out


def density_corrected(distance_m: float, spacing_m: float, *, percentile: float = 90.0) -> float:
    """Ours: a percentile distance (Eq. 8) less what sampling alone gives, in quadrature (m).

    Two independent samplings of one surface at median nearest-neighbour spacing ``s`` (planar
    Poisson sampling) are apart by at most ``c s`` at the ``percentile`` p, with
    c = sqrt(ln(1 / (1 - p)) / ln 2) (1.82 at 90 %): sparse, distant or grazing members read
    that much 'deformation' unchanged (the seed's false positive, Sec. 3.1, Fig. 18).
    Returns sqrt(max(0, D^2 - (c s)^2)).
    """
    if not (math.isfinite(distance_m) and math.isfinite(spacing_m)):
        return distance_m
    c = (
        math.sqrt(math.log(1.0 / (1.0 - percentile / 100.0)) / math.log(2.0))
        if percentile < 100
        else 3.0
    )
    return math.sqrt(max(0.0, distance_m**2 - (c * spacing_m) ** 2))


def directed_percentile(distances: FloatArray, *, percentile: float = 90.0) -> float:
    """``max_{Q_p}`` of Eq. 8: the value at ``percentile`` % of the sorted distances (m)."""
    if distances.size == 0:
        return math.nan
    return float(np.percentile(distances, percentile))


def percentile_distance(
    a: FloatArray,
    b: FloatArray,
    *,
    percentile: float = 90.0,
    max_query_points: int | None = None,
    max_distance_m: float = math.inf,
    seed: int = 0,
) -> float:
    """Eq. 8: D(A, B) = min{ Q_p(min_b |a - b|, a in A), Q_p(min_a |a - b|, b in B) } (m).

    a: (N, 3), b: (M, 3) in one frame (after the global transform). The minimum of the two
    directed percentiles looks at the region both clouds cover: the part of a beam one view
    sees and the other does not raises only one direction (seed Sec. 2.3.2).
    max_query_points: query a fixed random subset of each cloud (against the whole other).
    """
    qa = a if max_query_points is None else subsample(a, max_points=max_query_points, seed=seed)
    qb = b if max_query_points is None else subsample(b, max_points=max_query_points, seed=seed)
    dab = nn_distances(qa, b, max_distance_m=max_distance_m)
    dba = nn_distances(qb, a, max_distance_m=max_distance_m)
    return min(
        directed_percentile(dab, percentile=percentile),
        directed_percentile(dba, percentile=percentile),
    )


def hausdorff_distance(a: FloatArray, b: FloatArray, *, max_distance_m: float = math.inf) -> float:
    """Eq. 7: H(A, B) = max{ max_a min_b |a - b|, max_b min_a |a - b| } (m); a (N, 3), b (M, 3).

    The comparison of Table 6: one stray point or one part seen only in one view decides it.
    """
    dab = nn_distances(a, b, max_distance_m=max_distance_m)
    dba = nn_distances(b, a, max_distance_m=max_distance_m)
    if dab.size == 0 or dba.size == 0:
        return math.nan
    return float(max(dab.max(), dba.max()))


# --- thermal -------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RingContrast:
    """An object's thermal contrast to its surroundings in one image (Fig. 9), °C."""

    object_mean_c: float
    ring_mean_c: float
    object_pixels: int
    ring_pixels: int

    @property
    def contrast_c(self) -> float:
        return self.object_mean_c - self.ring_mean_c


def ring_contrast(
    thermal_c: NDArray[np.floating[Any]],
    object_mask: BoolArray,
    *,
    ring_width_px: int,
    valid_object: BoolArray | None = None,
    ring_statistic: Literal["mean", "median"] = "median",
) -> RingContrast:
    """Mean temperature inside ``object_mask`` and in the ring of ``ring_width_px`` around it.

    thermal_c: (H, W) °C, NaN where unknown; object_mask: (H, W) bool; valid_object: (H, W)
    bool, the object pixels whose temperature is used (e.g. the mask without its rim; default
    the whole mask). The ring is the mask dilated by a (2w+1)^2 square minus the mask (Fig. 9's
    "peripheral area"); NaN pixels are skipped. Works on the mask's bounding box only.
    ring_statistic: the seed takes the ring's mean; ``median`` (ours) is not moved by the few
    pixels of a hot pipe that one view's ring catches and the next does not.
    """
    import cv2

    ys, xs = np.nonzero(object_mask)
    if ys.size == 0:
        return RingContrast(math.nan, math.nan, 0, 0)
    h, w = object_mask.shape
    r = int(ring_width_px)
    y0, y1 = max(int(ys.min()) - r, 0), min(int(ys.max()) + r + 1, h)
    x0, x1 = max(int(xs.min()) - r, 0), min(int(xs.max()) + r + 1, w)
    obj = object_mask[y0:y1, x0:x1]
    t = np.asarray(thermal_c[y0:y1, x0:x1], dtype=np.float64)
    kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
    ring = cv2.dilate(obj.astype(np.uint8), kernel).astype(bool) & ~obj
    inner = obj if valid_object is None else obj & valid_object[y0:y1, x0:x1]
    ti, tr = t[inner], t[ring]
    ti, tr = ti[np.isfinite(ti)], tr[np.isfinite(tr)]
    return RingContrast(
        float(ti.mean()) if ti.size else math.nan,
        (float(tr.mean()) if ring_statistic == "mean" else float(np.median(tr)))
        if tr.size
        else math.nan,
        int(ti.size),
        int(tr.size),
    )


def spot_contrast(
    test_c: FloatArray,
    baseline_c: FloatArray,
    *,
    test_ring_c: float = 0.0,
    baseline_ring_c: float = 0.0,
    percentile: float = 2.0,
    mode: Literal["relative", "absolute"] = "relative",
) -> float:
    """Ours: how much the coldest patch of an object changed, °C (negative: it cooled).

    test_c: (K,) and baseline_c: (L,) temperatures of the object's pixels (all its views, rims
    left out) in the test and the baseline; test_ring_c, baseline_ring_c: the mean of their
    peripheral rings (Fig. 9). ``relative``: (Q_p(test) - ring_test) - (Q_p(base) - ring_base):
    the seed's relative thermal difference (Fig. 9) with the object's ``percentile`` instead
    of its mean, because a leak wets part of a tile or beam (Sec. 2.2) and the mean dilutes
    it; ambient swings move object and ring together and cancel. ``absolute``: Q_p(test) -
    Q_p(base) (the counterpart of Table 7's absolute difference). NaN when a set is empty.
    """
    t = np.asarray(test_c, dtype=np.float64)
    b = np.asarray(baseline_c, dtype=np.float64)
    t, b = t[np.isfinite(t)], b[np.isfinite(b)]
    if t.size == 0 or b.size == 0:
        return math.nan
    qt, qb = float(np.percentile(t, percentile)), float(np.percentile(b, percentile))
    if mode == "absolute":
        return qt - qb
    return (qt - test_ring_c) - (qb - baseline_ring_c)


def local_departure(
    thermal_c: NDArray[np.floating[Any]],
    valid: BoolArray,
    *,
    inner_px: int,
    outer_px: int,
    min_fill: float = 0.5,
) -> FloatArray:
    """Ours: how much colder (negative) each pixel's neighbourhood is than its surroundings on
    the same object, °C.

    thermal_c: (H, W) °C; valid: (H, W) bool, the object's pixels to use (its mask without the
    rim). Mean over the valid pixels of a (2 inner + 1)^2 window minus the mean over a
    (2 outer + 1)^2 window (normalised box filters, OpenCV), where at least ``min_fill`` of the
    inner window is valid; NaN elsewhere. A wet patch of a tile or a beam (seed Sec. 2.2) is a
    cold blob the object mean (Fig. 9) dilutes; large-scale gradients and neighbours cancel.
    Returns (H, W) float64.
    """
    import cv2

    v = valid & np.isfinite(thermal_c)
    t = np.where(v, thermal_c, 0.0).astype(np.float32)
    m = v.astype(np.float32)

    def box(img: NDArray[np.float32], r: int) -> NDArray[np.float32]:
        k = 2 * r + 1
        out: NDArray[np.float32] = np.asarray(
            cv2.boxFilter(img, -1, (k, k), normalize=False, borderType=cv2.BORDER_CONSTANT),
            dtype=np.float32,
        )
        return out

    ni, no = box(m, inner_px), box(m, outer_px)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = box(t, inner_px) / ni - box(t, outer_px) / no
    ok = v & (ni >= min_fill * (2 * inner_px + 1) ** 2)
    out: FloatArray = np.where(ok, d, np.nan).astype(np.float64)
    return out


def point_spacing_m(points: FloatArray, *, tree: Any | None = None, max_points: int = 500) -> float:
    """Median distance (m) from a point of ``points`` (N, 3) to its nearest other point (on a
    fixed subset): the sampling density the distance features are read against."""
    from scipy.spatial import cKDTree

    if points.shape[0] < 2:
        return math.inf
    tr = tree if tree is not None else cKDTree(points)
    q = subsample(points, max_points=max_points)
    d, _ = tr.query(q, k=2)
    return float(np.median(d[:, 1]))


# --- aggregation ---------------------------------------------------------------------------------


def mask_missing_ratio(missing: NDArray[np.integer[Any]], n_objects: int) -> float:
    """Eq. 4: η = (1/N) Σ_i m_i / M. missing: (N,) missing-mask counts m_i per baseline;
    n_objects: M, the test's objects. 0 when there is nothing to compare."""
    m = np.asarray(missing, dtype=np.float64)
    if m.size == 0 or n_objects <= 0:
        return 0.0
    return float(np.mean(m / n_objects))


def aggregate(per_pair: FloatArray, *, over_objects: Literal["max", "min"] = "max") -> float:
    """Eq. 5: (1/N) Σ_i max_j X_ij over a (N baselines, M objects) array; NaN entries (pairs
    that cannot be judged) are skipped, baselines with none are left out. ``min`` takes the
    most negative instead (thermal cooling: a leak is a negative change, seed Sec. 3)."""
    x = np.asarray(per_pair, dtype=np.float64)
    if x.ndim != 2 or x.size == 0:
        return 0.0
    per_baseline = []
    for row in x:
        row = row[np.isfinite(row)]
        if row.size:
            per_baseline.append(row.max() if over_objects == "max" else row.min())
    return float(np.mean(per_baseline)) if per_baseline else 0.0


def history_score(per_pair: FloatArray, *, floor: float) -> float:
    """Ours: the most anomalous object's change in units of its own spread over the baselines.

    per_pair: (N baselines, M objects) changes test - baseline_i of one quantity (°C). For
    each object: mean over the baselines / max(std over the baselines, ``floor``): a hot pipe
    whose ring contrast differs from view to view (std of degrees) scores low, a tile that
    cooled by 1 °C against baselines that agree within a tenth scores high. Returns the
    minimum over the objects (cooling is negative); 0 when nothing could be compared. Asset-
    specific normalisation is the seed's future work (4); with one baseline it is the change
    over ``floor``.
    """
    x = np.asarray(per_pair, dtype=np.float64)
    if x.ndim != 2 or x.size == 0:
        return 0.0
    scores = []
    for col in x.T:
        col = col[np.isfinite(col)]
        if col.size:
            spread = float(col.std(ddof=1)) if col.size > 1 else 0.0
            scores.append(float(col.mean()) / max(spread, floor))
    return float(min(scores)) if scores else 0.0


def ambient_deltas(
    test_temperature_c: float,
    test_humidity: float,
    baseline_temperatures_c: FloatArray,
    baseline_humidities: FloatArray,
) -> tuple[float, float]:
    """Eq. 6: ΔT_e = T_e - mean(T_0), ΔH_e = H_e - mean(H_0); 0 where a reading is missing."""
    bt = np.asarray(baseline_temperatures_c, dtype=np.float64)
    bh = np.asarray(baseline_humidities, dtype=np.float64)
    dte = test_temperature_c - float(np.nanmean(bt)) if np.isfinite(bt).any() else math.nan
    dhe = test_humidity - float(np.nanmean(bh)) if np.isfinite(bh).any() else math.nan
    return (
        float(dte) if math.isfinite(dte) else 0.0,
        float(dhe) if math.isfinite(dhe) else 0.0,
    )


# --- the record ----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FeatureVector:
    """The features of one test sample against its baselines (STF-Inspector Fig. 10 + ours).

    eta: mask missing ratio (Eq. 4). delta_d_raw_m: percentile distance aggregated (Eq. 5, 8);
    delta_d_m: the same, each object's distance density-corrected (ours); delta_d_excess_m:
    ours, an object's distance to the baselines less the baselines' distances to each other,
    the largest; delta_h_m: the same with the Hausdorff distance (Eq. 7, Table 6);
    delta_d_plane_excess_m: ours, the excess of the point-to-plane distance from the test onto
    each baseline over the baselines' own (plane_distances).
    delta_t_rel_c: relative thermal difference (Fig. 9), the coldest object (Eq. 5 with
    min); delta_t_abs_c: the absolute object-mean difference (Table 7). delta_t_spot_c: ours,
    the coldest local spot's change (same 3D spot, features.local_departure); delta_t_spot_abs_c:
    the change of the object's low temperature percentile; delta_t_spot_z, delta_t_spot_abs_z:
    ours, the same in units of each object's spread over the baselines (history_score).
    delta_te_c, delta_he: Eq. 6.
    geometry_judged_fraction / thermal_judged_fraction: share of the test's objects dense
    enough to judge (ours: the seed's sparse members, Sec. 3.1). wet_bulb_depression_c: how
    far evaporation could cool a wet surface (ours, for the undecidable leak outcome).
    n_objects, n_baselines, alignment_ok_fraction, alignment_rmse_m: diagnostics.
    view_*: ours, per-view change maps (anomap.change.reproject.ViewChange): each test capture
    against the nearest-pose capture of every baseline, reprojected through the baseline's
    depth; view_near_area_m2 / view_far_area_m2 the largest region nearer / farther than every
    baseline, view_obj_dz_m the largest agreed object depth change along its normal,
    view_cold_patch_c the coldest ~3 cm surface patch relative to its object, view_cold_object_c the
    coldest object relative to the view's passive surfaces, view_cold_patch_excess_c the
    coldest patch below what its object shows among the baselines themselves (0 when not
    computed).
    """

    eta: float
    delta_d_m: float
    delta_d_raw_m: float
    delta_d_excess_m: float
    delta_h_m: float
    delta_t_rel_c: float
    delta_t_abs_c: float
    delta_t_spot_c: float
    delta_t_spot_abs_c: float
    delta_t_spot_z: float
    delta_t_spot_abs_z: float
    delta_te_c: float
    delta_he: float
    geometry_judged_fraction: float
    thermal_judged_fraction: float
    wet_bulb_depression_c: float
    n_objects: int
    n_baselines: int
    alignment_ok_fraction: float
    alignment_rmse_m: float
    view_near_area_m2: float = 0.0
    view_far_area_m2: float = 0.0
    view_obj_dz_m: float = 0.0
    view_cold_patch_c: float = 0.0
    view_cold_object_c: float = 0.0
    view_cold_patch_excess_c: float = 0.0
    delta_d_plane_excess_m: float = 0.0

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FeatureVector:
        missing = [f.name for f in fields(cls) if f.name not in data and f.default is MISSING]
        if missing:
            msg = f"a feature record lacks {', '.join(missing)}"
            raise KeyError(msg)
        kinds = {f.name: f.type for f in fields(cls)}
        values: dict[str, Any] = {
            n: (int(data[n]) if kinds[n] in ("int", int) else float(data[n]))
            for n in kinds
            if n in data
        }
        return cls(**values)

    def select(self, names: tuple[str, ...]) -> FloatArray:
        """The named features as a (len(names),) float64 vector."""
        d = self.as_dict()
        return np.array([d[n] for n in names], dtype=np.float64)
