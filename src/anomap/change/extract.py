"""One sample's features against its baselines: the STF-Inspector pipeline (Fig. 7).

    base = [prepare_inspection(load_captures(p, masks="truth"), cfg) for p in baselines]
    test = prepare_inspection(load_captures(sample, masks="truth"), cfg)
    fv = sample_features(test, base, cfg)        # FeatureVector: η, ΔD, ΔT, ΔT_e, ΔH_e, ...

:func:`prepare_inspection` does what depends on one inspection only (so a dataset prepares each
baseline once): masks, object clouds fused over every capture of the inspection (multi-view:
the seed's single view leaves a beam a flat patch whose in-plane shift it cannot see, Sec. 3.1),
per-point temperatures away from the masks' rims, each object's ring contrast (Fig. 9), the
global cloud for the alignment. :func:`sample_features` aligns, associates and measures.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.change.associate import (
    GlobalAlignment,
    GlobalCloud,
    global_cloud,
    global_transform,
    match_by_id,
    vote_evidence,
)
from anomap.change.capture import Capture, load_captures
from anomap.change.config import ChangeConfig
from anomap.change.features import (
    FeatureVector,
    aggregate,
    ambient_deltas,
    density_corrected,
    directed_percentile,
    history_score,
    local_departure,
    mask_missing_ratio,
    nn_distances,
    plane_distances,
    point_spacing_m,
    ring_contrast,
    subsample,
)
from anomap.change.reproject import (
    ViewChange,
    ViewGrid,
    cold_patch_excess,
    history_floor,
    object_planes,
    view_changes,
    view_grid,
)
from anomap.change.segment import segment_capture
from anomap.core.air import wet_bulb_c
from anomap.core.transforms import transform_points
from anomap.errors import InputError
from anomap.io.jsonfile import write_json
from anomap.mapping.align import estimate_normals, voxel_downsample

FloatArray = NDArray[np.float64]

#: Instance ids of the geometric and ONNX segmenters are per capture: capture k's id i becomes
#: ``(k + 1) * GEOMETRIC_ID_STRIDE + i`` so that the inspection's objects stay distinct.
GEOMETRIC_ID_STRIDE = 100_000


@dataclass
class ObjectData:
    """One object of one inspection, fused over its captures (map frame of the inspection).

    points: (N, 3) float64 thinned positions; temperature_c: (N,) float64 °C (NaN on the mask
    rims and where the thermal camera does not see); rel_contrast_c: mean over the captures of
    object mean - ring mean (Fig. 9); abs_mean_c: mean of the object's temperatures;
    ring_mean_c: of its ring; coldest_spot_c: the most negative local departure over its views
    (features.local_departure); views: captures that saw it; label: class name when known.
    """

    instance_id: int
    points: FloatArray
    temperature_c: FloatArray
    departure_c: FloatArray
    pixel_temperatures_c: FloatArray
    rel_contrast_c: float
    abs_mean_c: float
    ring_mean_c: float
    coldest_spot_c: float
    views: int
    label: str = ""
    _tree: Any = field(default=None, repr=False)
    _normals: FloatArray | None = field(default=None, repr=False)
    _spacing_m: float | None = field(default=None, repr=False)
    _queries: dict[int, FloatArray] = field(default_factory=dict, repr=False)
    _spots: FloatArray | None = field(default=None, repr=False)

    def query_points(self, max_points: int) -> FloatArray:
        """The fixed subset of the points whose distances are looked up (features.subsample;
        kept: a baseline's object is queried by every sample, a test's by every baseline)."""
        if max_points not in self._queries:
            self._queries[max_points] = subsample(self.points, max_points=max_points)
        return self._queries[max_points]

    def spot_points(self, max_points: int) -> FloatArray:
        """(K, 4) points with a local departure and that departure (a fixed subset), kept."""
        if self._spots is None:
            ok = np.isfinite(self.departure_c)
            self._spots = subsample(
                np.column_stack([self.points[ok], self.departure_c[ok]]), max_points=max_points
            )
        return self._spots

    def pixel_percentile_c(self, percentile: float) -> float:
        """The ``percentile`` of the object's finite pixel temperatures, °C (NaN: none), kept."""
        key = -1 - round(percentile * 1000)
        if key not in self._queries:
            t = self.pixel_temperatures_c[np.isfinite(self.pixel_temperatures_c)]
            self._queries[key] = np.array(np.percentile(t, percentile) if t.size else np.nan)
        return float(self._queries[key])

    def spacing_m(self) -> float:
        if self._spacing_m is None:
            self._spacing_m = point_spacing_m(self.points, tree=self.tree())
        return self._spacing_m

    def normals(self, radius_m: float) -> FloatArray:
        """(N, 3) unit normals of the points (mapping.align.estimate_normals: PCA of at most 8
        neighbours within ``radius_m``; kept). Needed only for baseline objects: the plane
        distance is measured from the test onto a baseline."""
        if self._normals is None:
            self._normals = estimate_normals(self.points, radius_m=radius_m, max_nn=8)
        return self._normals

    def tree(self) -> Any:
        from scipy.spatial import cKDTree

        if self._tree is None:
            self._tree = cKDTree(self.points)
        return self._tree


@dataclass
class PreparedInspection:
    """What one inspection contributes to a comparison (see :func:`prepare_inspection`)."""

    name: str
    captures: list[Capture]
    cloud: GlobalCloud
    objects: dict[int, ObjectData]
    temperature_c: float
    humidity: float
    present_ids: frozenset[int] = frozenset()
    """Imported instance ids with ``SegmenterConfig.presence_pixels`` in any capture, before
    the small instances were dropped (empty for the geometric segmenter's per-capture ids)."""
    views: list[ViewGrid] = field(default_factory=list, repr=False)
    """The captures on the per-view grid (anomap.change.reproject), when computed."""
    pair_cache: dict[tuple[int, int, int, bool], float] = field(default_factory=dict, repr=False)
    """Percentile distances of this baseline's objects to other baselines' (by the other
    baseline's index, the two ids and whether point-to-plane), kept across samples: they do
    not depend on the test."""
    view_floor_cache: dict[tuple[str, ...], ViewChange] = field(default_factory=dict, repr=False)
    """This baseline's view changes against the other baselines (by their names): per object
    its coldest patch, kept across samples
    (anomap.change.reproject.history_floor)."""


# --- preparation ---------------------------------------------------------------------------------


def _rim(mask: NDArray[np.int32], edge_px: int) -> NDArray[np.bool_]:
    """Pixels within ``edge_px`` of another instance (or of background)."""
    import cv2

    if edge_px <= 0:
        return np.zeros(mask.shape, dtype=bool)
    m = mask
    boundary = np.zeros(mask.shape, dtype=bool)
    boundary[:, 1:] |= m[:, 1:] != m[:, :-1]
    boundary[:, :-1] |= m[:, 1:] != m[:, :-1]
    boundary[1:, :] |= m[1:, :] != m[:-1, :]
    boundary[:-1, :] |= m[1:, :] != m[:-1, :]
    dist = cv2.distanceTransform((~boundary).astype(np.uint8), cv2.DIST_L2, 3)
    out: NDArray[np.bool_] = dist < edge_px
    return out


def _thin(
    ids: NDArray[np.int64], pts: FloatArray, temps: FloatArray, voxel_m: float
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """One point per (instance, voxel): mean position, mean of the finite values (temps: (N,)
    or (N, k))."""
    if ids.size == 0:
        return ids, pts, temps
    present = np.flatnonzero(np.bincount(ids))
    lut = np.zeros(int(ids.max()) + 1, dtype=np.int64)
    lut[present] = np.arange(present.size)
    uids, compact = present.astype(np.int64), lut[ids]
    q = np.floor(pts / voxel_m).astype(np.int64)
    q -= q.min(axis=0)
    bits = 16
    if int(q.max()) >= (1 << bits) or uids.size >= (1 << 15):
        msg = (
            f"the scene spans more than {(1 << bits) * voxel_m:.0f} m or has more than 32768 "
            "objects; raise object_voxel_m or split the inspection"
        )
        raise InputError(msg)
    key = (compact.astype(np.int64) << (3 * bits)) | (q[:, 0] << (2 * bits))
    key |= (q[:, 1] << bits) | q[:, 2]
    uniq, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    out_p: FloatArray = np.stack(
        [np.bincount(inv, weights=pts[:, k]) for k in range(3)], axis=1
    ) / counts[:, None].astype(np.float64)
    cols = temps.reshape(temps.shape[0], -1)
    out_cols = []
    for k in range(cols.shape[1]):
        finite = np.isfinite(cols[:, k])
        w = np.where(finite, cols[:, k], 0.0)
        tsum = np.bincount(inv, weights=w, minlength=uniq.size)
        tcnt = np.bincount(inv, weights=finite.astype(np.float64), minlength=uniq.size)
        with np.errstate(invalid="ignore", divide="ignore"):
            out_cols.append(np.where(tcnt > 0, tsum / np.maximum(tcnt, 1), np.nan))
    out_t = np.stack(out_cols, axis=1).reshape((uniq.size, *temps.shape[1:]))
    out_ids: NDArray[np.int64] = uids[uniq >> (3 * bits)].astype(np.int64)
    return out_ids, out_p, np.asarray(out_t, dtype=np.float64)


def prepare_inspection(
    captures: list[Capture], config: ChangeConfig | None = None, *, name: str = ""
) -> PreparedInspection:
    """Segment the captures and fuse each object over them (see the module docstring)."""
    from scipy import ndimage

    cfg = config or ChangeConfig()
    fc = cfg.features
    # the geometric and ONNX segmenters number their instances per capture
    per_capture = cfg.segmenter.source != "imported"
    seg: list[Capture] = []
    all_ids: list[NDArray[np.int64]] = []
    all_pts: list[FloatArray] = []
    all_t: list[FloatArray] = []
    glob: list[FloatArray] = []
    contrasts: dict[int, list[tuple[float, float, float]]] = {}
    pixel_t: dict[int, list[FloatArray]] = {}
    coldest: dict[int, list[float]] = {}
    labels: dict[int, str] = {}
    present: set[int] = set()
    for k, cap in enumerate(captures):
        if not per_capture and cap.instance_mask is not None:
            n_k = np.bincount(np.maximum(cap.instance_mask.reshape(-1), 0))
            n_k[0] = 0
            present.update(np.flatnonzero(n_k >= cfg.segmenter.presence_pixels).tolist())
        c = segment_capture(cap, cfg.segmenter)
        mask = c.instance_mask
        assert mask is not None
        offset = (k + 1) * GEOMETRIC_ID_STRIDE if per_capture else 0
        # thermal values on the stride grid of the object points: a Lepton pixel spans ~3.4
        # depth pixels, so nothing thermal is lost; pixel sizes scale with the stride
        st = fc.pixel_stride
        mask_s = mask[::st, ::st]
        therm_s = c.thermal_c[::st, ::st]
        rim_s = _rim(mask_s, max(round(fc.edge_px / st), 1) if fc.edge_px else 0)
        dep_s = np.full(mask_s.shape, np.nan)
        r = max(round(fc.ring_width_px / st), 1)
        r_in = max(round(fc.spot_inner_px / st), 1)
        r_out = max(round(fc.spot_outer_px / st), r_in + 1)
        # ring contrast per instance, on the mask's bounding box (Fig. 9)
        for local_id, sl in enumerate(ndimage.find_objects(mask_s), start=1):
            if sl is None:
                continue
            ys = slice(max(sl[0].start - r, 0), sl[0].stop + r)
            xs = slice(max(sl[1].start - r, 0), sl[1].stop + r)
            own = mask_s[ys, xs] == local_id
            rc = ring_contrast(
                therm_s[ys, xs],
                own,
                ring_width_px=r,
                valid_object=~rim_s[ys, xs],
                ring_statistic=fc.ring_statistic,
            )
            inner = own & ~rim_s[ys, xs]
            tv = therm_s[ys, xs][inner]
            tv = tv[np.isfinite(tv)]
            if tv.size:
                pixel_t.setdefault(local_id + offset, []).append(tv)
                dep = local_departure(therm_s[ys, xs], inner, inner_px=r_in, outer_px=r_out)
                dep_s[ys, xs][own] = dep[own]
                if np.isfinite(dep).any():
                    coldest.setdefault(local_id + offset, []).append(float(np.nanmin(dep)))
            if rc.object_pixels >= fc.min_thermal_points and rc.ring_pixels > 0:
                contrasts.setdefault(local_id + offset, []).append(
                    (rc.contrast_c, rc.object_mean_c, rc.ring_mean_c)
                )
        pts_cam, idx = c.points_cam(st)
        w = mask.shape[1]
        sub = (idx // w // st) * mask_s.shape[1] + (idx % w) // st
        pts = transform_points(c.T_map_cam, pts_cam)
        glob.append(voxel_downsample(pts, voxel_m=cfg.association.global_voxel_m))
        ids = mask.reshape(-1)[idx].astype(np.int64)
        t = np.stack([therm_s.reshape(-1)[sub].astype(np.float64), dep_s.reshape(-1)[sub]], axis=1)
        t[rim_s.reshape(-1)[sub]] = np.nan
        on = ids > 0
        all_ids.append(ids[on] + offset * (ids[on] > 0))
        all_pts.append(pts[on])
        all_t.append(t[on])
        for i, lab in c.instance_labels.items():
            labels[i + offset] = lab
        if per_capture:
            c = c.with_mask(
                np.where(mask > 0, mask + offset, 0),
                {i + offset: lab for i, lab in c.instance_labels.items()},
            )
        seg.append(c)
    ids_t, pts_t, t_t = _thin(
        np.concatenate(all_ids), np.concatenate(all_pts), np.concatenate(all_t), fc.object_voxel_m
    )
    objects: dict[int, ObjectData] = {}
    # _thin returns the points grouped by instance, in increasing id order
    starts = np.flatnonzero(np.r_[True, ids_t[1:] != ids_t[:-1]])
    ends = np.r_[starts[1:], ids_t.size]
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        sel = slice(s, e)
        oid = int(ids_t[s])
        cs = contrasts.get(oid, [])
        pt = pixel_t.get(oid, [])
        pix = np.concatenate(pt).astype(np.float64) if pt else np.zeros(0)
        objects[oid] = ObjectData(
            instance_id=oid,
            points=pts_t[sel],
            temperature_c=t_t[sel, 0],
            departure_c=t_t[sel, 1],
            pixel_temperatures_c=subsample(pix, max_points=fc.max_query_points),
            rel_contrast_c=float(np.mean([c[0] for c in cs])) if cs else math.nan,
            abs_mean_c=float(np.mean([c[1] for c in cs])) if cs else math.nan,
            ring_mean_c=float(np.mean([c[2] for c in cs])) if cs else math.nan,
            coldest_spot_c=min(coldest[oid]) if oid in coldest else math.nan,
            views=len(cs),
            label=labels.get(oid, ""),
        )
    temps_e = np.array([c.temperature_c for c in captures], dtype=np.float64)
    hums_e = np.array([c.humidity for c in captures], dtype=np.float64)
    cloud = global_cloud(np.concatenate(glob), cfg.association)
    planes = (
        object_planes({k: o.points for k, o in objects.items()}, labels) if fc.view_change else {}
    )
    views = (
        [
            view_grid(
                c.depth_m,
                c.thermal_c,
                c.instance_mask if c.instance_mask is not None else np.zeros(c.shape, np.int32),
                c.rays_z1,
                c.depth_camera.K,
                c.T_map_cam,
                stride=fc.view_stride,
                planes_map=planes,
                max_depth_m=cfg.capture.max_depth_m,
            )
            for c in seg
        ]
        if fc.view_change
        else []
    )
    return PreparedInspection(
        name=name,
        captures=seg,
        cloud=cloud,
        objects=objects,
        temperature_c=float(np.nanmean(temps_e)) if np.isfinite(temps_e).any() else math.nan,
        humidity=float(np.nanmean(hums_e)) if np.isfinite(hums_e).any() else math.nan,
        present_ids=frozenset(present),
        views=views,
    )


def load_prepared(
    inspection: Path | str, config: ChangeConfig | None = None, *, masks: str = "auto"
) -> PreparedInspection:
    """:func:`load_captures` + :func:`prepare_inspection` of an inspection folder. masks:
    ``auto`` imports the simulator's truth masks when the segmenter's source is imported."""
    cfg = config or ChangeConfig()
    source = "truth" if (masks == "auto" and cfg.segmenter.source == "imported") else "none"
    if masks == "truth":
        source = "truth"
    folder = Path(inspection)
    if source == "truth" and folder.is_dir() and not (folder / "truth").is_dir():
        msg = (
            f"{inspection} has no truth/ masks for segmenter source 'imported'; for a real "
            "recording set segmenter.source to 'geometric' (or 'onnx' with a model) in --config"
        )
        raise InputError(msg)
    captures = load_captures(
        inspection,
        config=cfg.capture_settings,
        masks=source,  # type: ignore[arg-type]
        global_alignment=cfg.association.global_alignment,
    )
    return prepare_inspection(captures, cfg, name=str(inspection))


# --- comparison ----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ObjectComparison:
    """One test object against one baseline (for the failure analysis, Sec. 3.1)."""

    baseline: int
    test_id: int
    baseline_id: int | None
    label: str
    distance_m: float
    hausdorff_m: float
    delta_t_rel_c: float
    delta_t_abs_c: float
    delta_t_spot_c: float
    delta_t_spot_abs_c: float
    test_points: int
    baseline_points: int
    judged: bool


@dataclass(frozen=True, slots=True)
class SampleFeatures:
    """The feature vector of a sample, the alignments and every object comparison."""

    features: FeatureVector
    alignments: tuple[GlobalAlignment, ...]
    objects: tuple[ObjectComparison, ...] = ()


def _compare_object(
    obj: ObjectData,
    base: ObjectData,
    T: FloatArray,
    T_inv: FloatArray,
    cfg: ChangeConfig,
) -> tuple[float, float, float, float, bool, float]:
    """(D, H, spot relative, spot absolute, judged, point-to-plane D) of one test object
    against its match (the last: the 90th percentile of features.plane_distances from the
    test onto the baseline)."""
    fc = cfg.features
    n_a, n_b = obj.points.shape[0], base.points.shape[0]
    judged = (
        min(n_a, n_b) >= fc.min_points
        and min(n_a, n_b) / max(n_a, n_b, 1) >= fc.min_density_ratio
        and max(obj.spacing_m(), base.spacing_m()) <= fc.max_spacing_m
    )
    qa_moved = transform_points(T, obj.query_points(fc.max_query_points))
    qb_back = transform_points(T_inv, base.query_points(fc.max_query_points))
    dab, nn_ab = nn_distances(
        qa_moved, base.tree(), max_distance_m=fc.max_distance_m, return_index=True
    )
    dp = directed_percentile(
        plane_distances(
            qa_moved,
            base.points,
            base.normals(fc.normal_radius_m),
            nn_ab,
            max_distance_m=fc.max_distance_m,
        ),
        percentile=fc.percentile,
    )
    dba = nn_distances(qb_back, obj.tree(), max_distance_m=fc.max_distance_m)
    d = min(
        directed_percentile(dab, percentile=fc.percentile),
        directed_percentile(dba, percentile=fc.percentile),
    )
    h = float(max(dab.max(initial=0.0), dba.max(initial=0.0)))
    # spot contrast: the coldest patch of the object's pixels, against the baseline's (ours)
    spot = spot_abs = math.nan
    ta, tb = obj.pixel_temperatures_c, base.pixel_temperatures_c
    # the same 3D spot on both sides: points where both have a local departure
    okd = np.isfinite(obj.departure_c)
    pairs = 0
    if okd.sum() >= fc.min_thermal_points:
        qd = obj.spot_points(fc.max_query_points)
        moved = transform_points(T, qd[:, :3])
        dist, nn = base.tree().query(moved, k=1, distance_upper_bound=fc.spot_radius_m)
        hit = np.isfinite(dist)
        db = np.full(qd.shape[0], np.nan)
        db[hit] = base.departure_c[nn[hit]]
        both = np.isfinite(db)
        pairs = int(both.sum())
        if pairs >= fc.min_thermal_points:
            spot = float(np.percentile(qd[both, 3] - db[both], fc.spot_percentile))
    # objects with little depth (tiles at grazing angles): their coldest spot over the views
    if (
        pairs < fc.min_thermal_points
        and math.isfinite(obj.coldest_spot_c)
        and math.isfinite(base.coldest_spot_c)
    ):
        spot = obj.coldest_spot_c - base.coldest_spot_c
    if min(ta.size, tb.size) >= fc.min_thermal_points:
        # features.spot_contrast(ta, tb, mode="absolute"), each side's percentile kept
        spot_abs = obj.pixel_percentile_c(fc.spot_percentile) - base.pixel_percentile_c(
            fc.spot_percentile
        )
    return d, h, spot, spot_abs, judged, dp


def _history_excess(
    DR: FloatArray,
    matched: NDArray[np.int64],
    baselines: list[PreparedInspection],
    alignments: list[GlobalAlignment],
    cfg: ChangeConfig,
    *,
    plane: bool = False,
) -> float:
    """Ours: the largest (mean test-to-baseline distance - mean baseline-to-baseline distance)
    of an object, m: how much more the object differs from its history than its history
    differs within itself (sampling, view and noise alike cancel). Needs two baselines; with
    one it is the largest test-to-baseline distance. DR: (n baselines, m objects) distances;
    plane: they are point-to-plane distances (:func:`features.plane_distances`), and so are
    the baselines' among themselves (the mean of both directions)."""
    n, m = DR.shape
    if n < 2:
        return aggregate(DR, over_objects="max")
    fc = cfg.features
    best = 0.0
    for j in range(m):
        d_test = DR[:, j][np.isfinite(DR[:, j])]
        if d_test.size == 0:
            continue
        within = []
        for a in range(n):
            for b in range(a + 1, n):
                ia, ib = int(matched[a, j]), int(matched[b, j])
                if ia < 0 or ib < 0 or not (np.isfinite(DR[a, j]) and np.isfinite(DR[b, j])):
                    continue
                key = (b, ia, ib, plane)
                cache = baselines[a].pair_cache
                if key not in cache and plane:
                    T = alignments[a].T_base_test @ np.linalg.inv(alignments[b].T_base_test)
                    oa, ob = baselines[a].objects[ia], baselines[b].objects[ib]
                    both = []
                    for src, dst, M in ((ob, oa, T), (oa, ob, np.linalg.inv(T))):
                        q = transform_points(M, src.query_points(fc.max_query_points))
                        _, nn = nn_distances(
                            q, dst.tree(), max_distance_m=fc.max_distance_m, return_index=True
                        )
                        dpl = plane_distances(
                            q,
                            dst.points,
                            dst.normals(fc.normal_radius_m),
                            nn,
                            max_distance_m=fc.max_distance_m,
                        )
                        both.append(directed_percentile(dpl, percentile=fc.percentile))
                    cache[key] = float(np.mean(both))
                if key not in cache:
                    # T_a_b = T_a_test @ T_test_b
                    T = alignments[a].T_base_test @ np.linalg.inv(alignments[b].T_base_test)
                    oa, ob = baselines[a].objects[ia], baselines[b].objects[ib]
                    qb = subsample(ob.points, max_points=fc.max_query_points)
                    qa = subsample(oa.points, max_points=fc.max_query_points)
                    T_inv = np.linalg.inv(T)
                    dba = nn_distances(
                        transform_points(T, qb), oa.tree(), max_distance_m=fc.max_distance_m
                    )
                    dab = nn_distances(
                        transform_points(T_inv, qa),
                        ob.tree(),
                        max_distance_m=fc.max_distance_m,
                    )
                    cache[key] = min(
                        directed_percentile(dab, percentile=fc.percentile),
                        directed_percentile(dba, percentile=fc.percentile),
                    )
                within.append(cache[key])
        if within:
            best = max(best, float(d_test.mean()) - float(np.mean(within)))
    return best


def _view_features(
    test: PreparedInspection,
    baselines: list[PreparedInspection],
    alignments: list[GlobalAlignment],
    cfg: ChangeConfig,
    *,
    same_ids: bool,
) -> tuple[ViewChange | None, float]:
    """The per-view change maps of ``test`` against ``baselines`` (anomap.change.reproject)
    and the coldest patch below its object's history floor (°C); (None, 0.0) when there are
    no views. The floors (each baseline against the others) are computed once and kept."""
    fc = cfg.features
    if not (fc.view_change and test.views and any(b.views for b in baselines)):
        return None, 0.0
    n = len(baselines)
    A = [np.asarray(a.T_base_test, dtype=np.float64) for a in alignments]
    vc = view_changes(
        test.views, [b.views for b in baselines], [_inv(a) for a in A], fc, same_ids=same_ids
    )
    floors = []
    if n >= 3:
        # each baseline against the others: the history's own cold patches (cached)
        for k, bk in enumerate(baselines):
            others = [j for j in range(n) if j != k]
            key = tuple(baselines[j].name for j in others)
            if key not in bk.view_floor_cache:
                bk.view_floor_cache[key] = view_changes(
                    bk.views,
                    [baselines[j].views for j in others],
                    [A[k] @ _inv(A[j]) for j in others],
                    fc,
                    same_ids=same_ids,
                )
            floors.append(bk.view_floor_cache[key])
    object_floor = history_floor([f.object_cold_patch_c for f in floors])
    return vc, cold_patch_excess(vc.object_cold_patch_c, object_floor)


def _inv(T: FloatArray) -> FloatArray:
    out: FloatArray = np.asarray(np.linalg.inv(T), dtype=np.float64)
    return out


def sample_features(
    test: PreparedInspection,
    baselines: list[PreparedInspection],
    config: ChangeConfig | None = None,
    *,
    keep_objects: bool = False,
) -> SampleFeatures:
    """The seed's features (Eq. 4-8) and ours for one test inspection against its baselines.

    For each baseline i: the global transform; each test object j's baseline match (or none:
    m_i); for matched pairs ΔD_ij (Eq. 8), H_ij (Eq. 7), ΔT_ij (Fig. 9), the absolute and spot
    differences. Objects too sparse to judge geometrically are left out of ΔD/H (NaN) and
    counted in ``geometry_judged_fraction``. Then Eq. 4, 5 and 6.
    """
    cfg = config or ChangeConfig()
    if not baselines:
        msg = "change detection needs at least one baseline inspection"
        raise InputError(msg)
    ac = cfg.association
    test_ids = sorted(
        j
        for j, o in test.objects.items()
        if o.points.shape[0] >= ac.min_object_points
        or o.pixel_temperatures_c.size >= ac.min_object_pixels
    )
    m = len(test_ids)
    n = len(baselines)
    D = np.full((n, m), np.nan)
    H = np.full((n, m), np.nan)
    TR = np.full((n, m), np.nan)
    TA = np.full((n, m), np.nan)
    TS = np.full((n, m), np.nan)
    TSA = np.full((n, m), np.nan)
    missing = np.zeros(n, dtype=np.int64)
    judged_geo = np.zeros(n)
    judged_th = np.zeros(n)
    DR = np.full((n, m), np.nan)
    DP = np.full((n, m), np.nan)
    matched = np.full((n, m), -1, dtype=np.int64)
    alignments: list[GlobalAlignment] = []
    comparisons: list[ObjectComparison] = []
    countable = [test.objects[j].points.shape[0] >= ac.min_object_points for j in test_ids]
    vote_pts = [
        subsample(test.objects[j].points, max_points=ac.max_vote_points, seed=j) for j in test_ids
    ]
    by_id = cfg.shared_ids
    # the global alignment to every baseline (seed Sec. 2.3.2), then the per-view change maps
    # on a second thread: NumPy, OpenCV and the k-d trees release the GIL, so on a 2-core
    # machine they overlap the object comparisons below (about 0.5 s of a sample's ~2 s)
    alignments.extend(global_transform(test.cloud, base.cloud, ac) for base in baselines)
    pool = ThreadPoolExecutor(max_workers=1)
    view_job = pool.submit(_view_features, test, baselines, alignments, cfg, same_ids=by_id)
    pool.shutdown(wait=False)
    for i, base in enumerate(baselines):
        align = alignments[i]
        T = np.asarray(align.T_base_test, dtype=np.float64)
        T_inv = np.asarray(np.linalg.inv(T), dtype=np.float64)
        votes, evidence = vote_evidence(
            vote_pts,
            T,
            base.captures,
            depth_tolerance_m=ac.depth_tolerance_m,
            min_vote_fraction=ac.min_vote_fraction,
            masks_without_depth=by_id,
        )
        matches = match_by_id(test_ids, set(base.objects)) if by_id else votes
        for j, (tid, bid) in enumerate(zip(test_ids, matches, strict=True)):
            if bid is None or bid not in base.objects:
                # missing (Eq. 4) only where the baseline gives geometric evidence: an object
                # with points of its own whose place the baseline saw as something else or
                # saw through; an object merely out of the baseline's views is not counted.
                # With shared ids, "something else" is any other id: a bar lying on a tile
                # is within the depth tolerance of the tile, so its points vote for the tile
                new = tid not in base.present_ids if by_id else votes[j] is None
                if new and evidence[j] > 0 and countable[j]:
                    missing[i] += 1
                continue
            obj, bobj = test.objects[tid], base.objects[bid]
            d, h, spot, spot_abs, judged, dp = _compare_object(obj, bobj, T, T_inv, cfg)
            matched[i, j] = bid
            if judged:
                spacing = max(obj.spacing_m(), bobj.spacing_m())
                D[i, j] = density_corrected(d, spacing, percentile=cfg.features.percentile)
                DR[i, j], H[i, j], DP[i, j] = d, h, dp
                judged_geo[i] += 1
            if math.isfinite(obj.rel_contrast_c) and math.isfinite(bobj.rel_contrast_c):
                TR[i, j] = obj.rel_contrast_c - bobj.rel_contrast_c
                TA[i, j] = obj.abs_mean_c - bobj.abs_mean_c
                judged_th[i] += 1
            TS[i, j], TSA[i, j] = spot, spot_abs
            if keep_objects:
                comparisons.append(
                    ObjectComparison(
                        i,
                        tid,
                        bid,
                        obj.label,
                        d,
                        h,
                        TR[i, j],
                        TA[i, j],
                        spot,
                        spot_abs,
                        obj.points.shape[0],
                        bobj.points.shape[0],
                        judged,
                    )
                )
    excess = _history_excess(DR, matched, baselines, alignments, cfg)
    plane_excess = _history_excess(DP, matched, baselines, alignments, cfg, plane=True)
    vc, cold_excess = view_job.result()
    dte, dhe = ambient_deltas(
        test.temperature_c,
        test.humidity,
        np.array([b.temperature_c for b in baselines]),
        np.array([b.humidity for b in baselines]),
    )
    depression = (
        test.temperature_c - wet_bulb_c(test.temperature_c, test.humidity)
        if math.isfinite(test.temperature_c) and math.isfinite(test.humidity)
        else math.nan
    )
    floor = cfg.features.netd_factor * cfg.features.netd_c
    rmse = [a.rmse_m for a in alignments if a.ok and math.isfinite(a.rmse_m)]
    fv = FeatureVector(
        eta=mask_missing_ratio(missing, max(sum(countable), 1)),
        delta_d_m=aggregate(D, over_objects="max"),
        delta_d_raw_m=aggregate(DR, over_objects="max"),
        delta_d_excess_m=excess,
        delta_h_m=aggregate(H, over_objects="max"),
        delta_t_rel_c=aggregate(TR, over_objects="min"),
        delta_t_abs_c=aggregate(TA, over_objects="min"),
        delta_t_spot_c=aggregate(TS, over_objects="min"),
        delta_t_spot_abs_c=aggregate(TSA, over_objects="min"),
        delta_t_spot_z=history_score(TS, floor=floor),
        delta_t_spot_abs_z=history_score(TSA, floor=floor),
        delta_te_c=dte,
        delta_he=dhe,
        geometry_judged_fraction=float(np.mean(judged_geo / max(m, 1))),
        thermal_judged_fraction=float(np.mean(judged_th / max(m, 1))),
        wet_bulb_depression_c=float(depression) if math.isfinite(depression) else 0.0,
        n_objects=m,
        n_baselines=n,
        alignment_ok_fraction=float(np.mean([a.ok for a in alignments])),
        alignment_rmse_m=float(np.mean(rmse)) if rmse else 0.0,
        view_near_area_m2=vc.near_area_m2 if vc else 0.0,
        view_far_area_m2=vc.far_area_m2 if vc else 0.0,
        view_obj_dz_m=vc.obj_dz_m if vc else 0.0,
        view_cold_patch_c=vc.cold_patch_c if vc else 0.0,
        view_cold_object_c=vc.cold_object_c if vc else 0.0,
        view_cold_patch_excess_c=cold_excess,
        delta_d_plane_excess_m=plane_excess,
    )
    return SampleFeatures(fv, tuple(alignments), tuple(comparisons))


# --- a dataset -----------------------------------------------------------------------------------

FEATURE_FILE_FORMAT = 15

#: ``(stage, done, total)`` after each sample.
DatasetProgress = Callable[[str, int, int], None]


def config_digest(config: ChangeConfig) -> str:
    """A short hash of the settings the features depend on (not the classifier's)."""
    import hashlib
    import json

    data = config.model_dump(mode="json", exclude={"classifier"})
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def feature_file(out_dir: Path, key: str) -> Path:
    """Where the features of sample ``key`` (its path in the dataset yaml) are cached."""
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in key.strip("/"))
    return out_dir / "features" / f"{safe}.json"


def read_feature_file(path: Path, *, digest: str, baselines: list[str]) -> FeatureVector | None:
    """The cached features of a sample, or None when absent, damaged or stale (other settings,
    other baselines, another format)."""
    import json

    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        if (
            data.get("format") != FEATURE_FILE_FORMAT
            or data.get("config_digest") != digest
            or data.get("baselines") != baselines
        ):
            return None
        return FeatureVector.from_dict(data["features"])
    except (ValueError, KeyError, TypeError):
        return None


def dataset_features(
    dataset: Any,
    out_dir: Path | str,
    config: ChangeConfig | None = None,
    *,
    progress: DatasetProgress | None = None,
) -> dict[str, FeatureVector]:
    """Features of every sample of a :class:`anomap.change.study.dataset.Dataset`, cached per
    sample in ``out_dir/features/<sample>.json`` (resumable: valid files are reused; a file
    is written atomically when its sample is done). Baselines are prepared once, and only
    when a sample needs computing. Returns {sample key: FeatureVector}."""
    import time

    cfg = config or ChangeConfig()
    out = Path(out_dir)
    digest = config_digest(cfg)
    base_names = [str(b) for b in dataset.baselines]
    result: dict[str, FeatureVector] = {}
    todo = []
    for s in dataset.samples:
        cached = read_feature_file(feature_file(out, s.key), digest=digest, baselines=base_names)
        if cached is not None:
            result[s.key] = cached
        else:
            todo.append(s)
    total = len(dataset.samples)
    if progress is not None:
        progress("cached", len(result), total)
    if not todo:
        return result
    baselines = []
    for k, b in enumerate(dataset.baselines):
        baselines.append(load_prepared(b, cfg))
        if progress is not None:
            progress("baselines", k + 1, len(dataset.baselines))
    for s in todo:
        t0 = time.perf_counter()
        test = load_prepared(s.path, cfg)
        t1 = time.perf_counter()
        sf = sample_features(test, baselines, cfg)
        t2 = time.perf_counter()
        record = {
            "format": FEATURE_FILE_FORMAT,
            "sample": s.key,
            "baselines": base_names,
            "config_digest": digest,
            "labels": {"deformation": s.deformation, "leakage": s.leakage},
            "features": sf.features.as_dict(),
            "alignments": [
                {"ok": a.ok, "method": a.method, "rmse_m": a.rmse_m, "message": a.message}
                for a in sf.alignments
            ],
            "seconds": {"load_and_prepare": t1 - t0, "features": t2 - t1},
        }
        write_json(feature_file(out, s.key), record, indent=1)
        result[s.key] = sf.features
        if progress is not None:
            progress("samples", len(result), total)
    return result
