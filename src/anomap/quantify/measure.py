"""Defect quantification on a labelled map (Charron et al. Sec. 3.3.2, Tables 5 and 6): per class,
Euclidean clusters of its points; per cluster a robust plane, areas, oriented box, and the
class's own measures (crack length and width, spall depth and volume); a severity from rules;
findings for ``anomap inspect``. docs/quantify.md has the method and its measured accuracy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.clustering import as_points
from anomap.core.findings import Finding, pca_box
from anomap.errors import InputError
from anomap.quantify.area import (
    convex_area_m2,
    density_per_m2,
    grow,
    region_raster,
)
from anomap.quantify.box import max_extent_m, min_area_box
from anomap.quantify.clustering import euclidean_clusters, link_collinear
from anomap.quantify.config import QuantifyConfig
from anomap.quantify.crack import crack_centerline
from anomap.quantify.plane import Plane, fit_plane
from anomap.quantify.severity import severity
from anomap.quantify.spall import ring_indices, spall_depth
from anomap.quantify.support import REASONS, CrackSupport, Reason, crack_rejection, crack_support

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Vec3 = tuple[float, float, float]

MAX_PROBES = 4000
"""Density probes per defect (a subsample of its region's cells beyond it)."""
MAX_TEXTURE_PROBES = 200
"""A crack's texture context is gathered around at most about this many of its points."""


def _xyz(a: ArrayLike) -> Vec3:
    x, y, z = (float(v) for v in np.asarray(a, dtype=np.float64).reshape(3))
    return x, y, z


@dataclass(frozen=True)
class DefectMeasurement:
    """One defect (a cluster of one class's points) measured on its plane.

    center: mean of its points (m, map frame); normal: unit normal of its plane (the intact
    surface's for spalls; oriented along the map normals when given); area_m2: the concave
    area (or the convex one, ``QuantifyConfig.area_hull``); convex_area_m2: convex hull (rim
    corrected); box_*: minimum-area rectangle in the plane (width ≤ length); length_m: along the
    skeleton (cracks, else None); max_extent_m: largest distance between two of its points
    (Charron et al.'s crack length); mean_width_m: concave area / length (cracks); depth_m,
    volume_m3: below the intact surface (spalls with enough intact points around, else
    None); spacing_m: the point spacing the rasters and corrections used; plane_rms_m: RMS
    distance of the plane's inliers; severity: from the rules (None without a rule);
    point_indices: its points, indices into the map.
    """

    id: int
    class_name: str
    n_points: int
    center: Vec3
    normal: Vec3
    area_m2: float
    convex_area_m2: float
    box_width_m: float
    box_length_m: float
    box_area_m2: float
    max_extent_m: float
    spacing_m: float
    plane_rms_m: float
    length_m: float | None = None
    mean_width_m: float | None = None
    depth_m: float | None = None
    volume_m3: float | None = None
    severity: str | None = None
    point_indices: tuple[int, ...] = field(default=(), compare=False, repr=False)

    @property
    def max_dimension_m(self) -> float:
        """The largest dimension severity rules compare: box length or crack length."""
        return max(self.box_length_m, self.length_m or 0.0)

    def measurements(self) -> dict[str, float]:
        """The numeric measures that apply (m, m², m³), for a finding's record."""
        keys = (
            "area_m2",
            "convex_area_m2",
            "box_width_m",
            "box_length_m",
            "box_area_m2",
            "max_extent_m",
            "length_m",
            "mean_width_m",
            "depth_m",
            "volume_m3",
            "spacing_m",
        )
        out = {k: float(getattr(self, k)) for k in keys if getattr(self, k) is not None}
        out["max_dimension_m"] = self.max_dimension_m
        return out


def _density(
    uv: FloatArray,
    ctx_uv: FloatArray,
    n_members: int,
    mask_cells: FloatArray,
    inner_cells: FloatArray,
    radius_m: float,
) -> float:
    """Points per m² of the plane around a defect; probes on its region's cells when the map
    around it was given (the disks see intact points beyond the rim), else on its interior."""
    rng = np.random.default_rng(0)
    surrounded = ctx_uv.shape[0] - n_members >= max(10, n_members // 10)
    probes = mask_cells if surrounded else inner_cells
    source = ctx_uv if surrounded else uv
    if probes.shape[0] == 0:
        return float("nan")
    if probes.shape[0] > MAX_PROBES:
        probes = probes[rng.choice(probes.shape[0], MAX_PROBES, replace=False)]
    return density_per_m2(source, probes, radius_m=radius_m)


def _nn_spacing_3d(p: FloatArray) -> float:
    from scipy.spatial import cKDTree

    d, _ = cKDTree(p).query(p, k=2)
    pos = d[:, 1][d[:, 1] > 0]
    return float(np.median(pos)) if pos.size else float("nan")


def _measure_one(
    p: FloatArray,
    members: IntArray,
    name: str,
    intact: IntArray,
    normals: FloatArray | None,
    cfg: QuantifyConfig,
) -> DefectMeasurement:
    from scipy import ndimage

    pts = p[members]
    s_nn = cfg.spacing_m or _nn_spacing_3d(pts)
    if not np.isfinite(s_nn) or s_nn <= 0:
        s_nn = cfg.cluster_tolerance_m / 5
    fit_on = pts
    if name in cfg.crack_classes and cfg.crack_plane_ring_m > 0:
        # a crack's points lie near a line: their own plane turns about it with the range noise;
        # the intact surface around it holds the plane
        around = ring_indices(p, members, intact, inner_m=0.0, outer_m=cfg.crack_plane_ring_m)
        if around.size >= cfg.min_ring_points:
            fit_on = np.concatenate([pts, p[around]])
    plane = fit_plane(fit_on, threshold_m=cfg.plane_threshold_m, iterations=cfg.plane_iterations)
    if fit_on is not pts:
        plane = dataclasses.replace(plane, inliers=plane.inliers[: pts.shape[0]])
    if normals is not None:
        plane = plane.oriented(normals[members].mean(axis=0))

    # spalls: the intact surface's plane from a ring of unlabelled points around
    ring_plane: Plane | None = None
    if name in cfg.spall_classes:
        ring = ring_indices(
            p,
            members,
            intact,
            inner_m=cfg.ring_inner_m,
            outer_m=cfg.ring_inner_m + cfg.ring_width_m,
        )
        if ring.size >= cfg.min_ring_points:
            rp = fit_plane(
                p[ring], threshold_m=cfg.plane_threshold_m, iterations=cfg.plane_iterations
            )
            if normals is not None:
                rp = rp.oriented(normals[ring].mean(axis=0))
            elif float(np.median(rp.distance(pts))) > 0:
                rp = rp.oriented(-rp.normal)  # the spall lies behind the intact surface
            ring_plane = rp
    ref = ring_plane or plane

    # the map around it on the same surface: the density's probes see intact points too
    radius = cfg.density_radius_spacings * s_nn
    margin = radius + cfg.alpha_spacings * s_nn
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    near = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
    d_near = ref.distance(p[near])
    d_pts = ref.distance(pts)
    slab = max(3.0 * (ref.rms_m if np.isfinite(ref.rms_m) else 0.0), 2.0 * s_nn)
    keep = (d_near >= d_pts.min() - slab) & (d_near <= d_pts.max() + slab)
    ctx = near[keep]
    is_member = np.zeros(p.shape[0], dtype=bool)
    is_member[members] = True
    others = ctx[~is_member[ctx]]
    uv = ref.project(pts)
    ctx_uv = np.concatenate([uv, ref.project(p[others])])

    region = region_raster(
        uv,
        cell_m=0.25 * s_nn,
        close_m=cfg.alpha_spacings * s_nn,
        pad_m=max(cfg.rim_spacings, 0.5) * 2 * s_nn,
    )
    inner = ndimage.distance_transform_edt(region.mask) * region.cell_m
    rho = _density(
        uv,
        ctx_uv,
        members.size,
        region.centers(),
        region.origin_m + (np.argwhere(inner > radius) + 0.5) * region.cell_m,
        radius,
    )
    if cfg.spacing_m is not None:
        rho = 1.0 / cfg.spacing_m**2
    elif not np.isfinite(rho) or rho <= 0:
        rho = 1.0 / s_nn**2
    s = float(rho**-0.5)
    g = cfg.rim_spacings * s

    # concave: the members and the unlabelled points in holes of their region, 1/ρ each
    if cfg.concave_method == "count":
        holes = 0
        if others.size:
            cells = region.cell_of(ref.project(p[others]))
            h, w = region.mask.shape
            ok = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
            c = cells[ok]
            holes = int(np.sum(inner[c[:, 0], c[:, 1]] > 0.5 * s))
        concave = (members.size + holes) / rho
    else:
        concave = grow(region, g).area_m2
    convex = convex_area_m2(uv, rim_m=cfg.convex_rim_spacings * s)
    box = min_area_box(uv, rim_m=cfg.box_rim_spacings * s)

    length = width = depth = volume = None
    if name in cfg.crack_classes:
        cl = crack_centerline(
            uv,
            cell_m=cfg.crack_cell_spacings * s,
            close_m=cfg.crack_join_spacings * s,
            bin_m=cfg.crack_bin_spacings * s,
        )
        length = cl.length_m
        width = concave / length if length > 0 else None
    if ring_plane is not None:
        sd = spall_depth(
            pts,
            ring_plane,
            area_per_point_m2=1.0 / rho,
            smooth_m=cfg.depth_smooth_spacings * s,
            quantile=cfg.depth_quantile,
        )
        depth, volume = sd.depth_m, sd.volume_m3

    m = DefectMeasurement(
        id=0,
        class_name=name,
        n_points=int(members.size),
        center=_xyz(pts.mean(axis=0)),
        normal=_xyz(ref.normal),
        area_m2=float(concave if cfg.area_hull == "concave" else convex),
        convex_area_m2=float(convex),
        box_width_m=box.width_m,
        box_length_m=box.length_m,
        box_area_m2=box.area_m2,
        max_extent_m=max_extent_m(uv),
        spacing_m=s,
        plane_rms_m=float(ref.rms_m),
        length_m=length,
        mean_width_m=width,
        depth_m=depth,
        volume_m3=volume,
        point_indices=tuple(int(i) for i in members),
    )
    values: dict[str, float | None] = {**m.measurements()}
    return dataclasses.replace(m, severity=severity(name, values, cfg.severity_rules))


def quantify_defects(
    points: ArrayLike,
    class_id: ArrayLike,
    *,
    class_names: Mapping[int, str],
    normals: ArrayLike | None = None,
    config: QuantifyConfig | None = None,
) -> list[DefectMeasurement]:
    """Every defect of a labelled map, measured (module docstring, docs/quantify.md).

    points: (N, 3) float64 map frame, m; class_id: (N,) int class per point; class_names: the
    defect classes to measure, id -> name (``{1: "crack", 2: "spall"}``); points of ids not in
    it are intact surface (the spall's reference ring is drawn from them); normals: (N, 3)
    optional map normals (orient each defect's normal, and a spall's side, along them).
    Returns the defects by class id, then size (largest first), ids 1..K.
    """
    cfg = config or QuantifyConfig()
    p = as_points(points)
    n = p.shape[0]
    cid = np.asarray(class_id).reshape(-1)
    if cid.shape[0] != n:
        msg = f"class_id has {cid.shape[0]} values for {n} map points; label this map"
        raise InputError(msg)
    nrm = None
    if normals is not None:
        nrm = np.asarray(normals, dtype=np.float64)
        if nrm.shape != (n, 3):
            msg = f"normals must be (N, 3) like the points ({n}, 3), got {nrm.shape}"
            raise InputError(msg)
    ids = np.asarray(list(class_names), dtype=cid.dtype if cid.size else np.int64)
    intact = np.flatnonzero(~np.isin(cid, ids))
    out: list[DefectMeasurement] = []
    for k in sorted(class_names):
        idx = np.flatnonzero(cid == k)
        if idx.size < cfg.min_points:
            continue
        tol = cfg.cluster_tolerance_m
        if class_names[k] in cfg.crack_classes and cfg.crack_cluster_tolerance_m is not None:
            tol = cfg.crack_cluster_tolerance_m
        groups = euclidean_clusters(p[idx], tolerance_m=tol, min_points=cfg.min_points)
        if class_names[k] in cfg.crack_classes and cfg.crack_link_gap_m > 0:
            groups = link_collinear(
                p[idx],
                groups,
                gap_m=cfg.crack_link_gap_m,
                max_angle_deg=cfg.crack_link_angle_deg,
                end_m=cfg.crack_link_end_m,
                lateral_m=cfg.crack_link_lateral_m,
            )
        for g in groups:
            m = _measure_one(p, idx[g], class_names[k], intact, nrm, cfg)
            out.append(dataclasses.replace(m, id=len(out) + 1))
    return out


@dataclass(frozen=True)
class CrackScreen:
    """What :func:`screen_cracks` kept (renumbered 1..K, in their order) and what it dropped:
    ``rejected`` holds each dropped crack with its reason and its support (empty support for a
    crack dropped by its size alone, before any plane was fitted)."""

    kept: tuple[DefectMeasurement, ...]
    rejected: tuple[tuple[DefectMeasurement, Reason, CrackSupport], ...] = ()

    @property
    def counts(self) -> dict[str, int]:
        """Dropped cracks per reason (every reason, zeros included) and ``kept``."""
        out: dict[str, int] = dict.fromkeys(REASONS, 0)
        for _, r, _ in self.rejected:
            out[r] += 1
        out["kept"] = sum(1 for m in self.kept if m.length_m is not None)
        return out


def screen_cracks(
    measurements: Sequence[DefectMeasurement],
    points: ArrayLike,
    *,
    crack_labelled: ArrayLike | None = None,
    config: QuantifyConfig | None = None,
) -> CrackScreen:
    """Drop the cracks that cannot be cracks (:mod:`anomap.quantify.support`): of the measured
    defects of ``config.crack_classes``, those shorter, wider or less elongated than a crack,
    not on a large plane of the map, or amid crack labels that are no crack (texture: specks
    and blobs; needs ``crack_labelled``) (``config.crack_support``); other classes pass.
    points: (N, 3) the map the measurements' point indices refer to; crack_labelled: (N,)
    bool, the map points labelled with a crack class (None: the measured cracks' points)."""
    from scipy.spatial import cKDTree

    cfg = config or QuantifyConfig()
    gate = cfg.crack_support
    p = as_points(points)
    for m in measurements:
        idx = np.asarray(m.point_indices, dtype=np.int64)
        if m.class_name in cfg.crack_classes and (idx.size == 0 or int(idx.max()) >= p.shape[0]):
            msg = (
                f"defect {m.id} ({m.class_name}) has point indices outside the map of "
                f"{p.shape[0]} points; pass the map it was measured on"
            )
            raise InputError(msg)
    if crack_labelled is None:
        labelled = np.zeros(p.shape[0], dtype=bool)
        for m in measurements:
            if m.class_name in cfg.crack_classes:
                labelled[np.asarray(m.point_indices, dtype=np.int64)] = True
    else:
        labelled = np.asarray(crack_labelled, dtype=bool).reshape(-1)
        if labelled.shape[0] != p.shape[0]:
            msg = f"crack_labelled has {labelled.shape[0]} values for {p.shape[0]} map points"
            raise InputError(msg)

    def reject(m: DefectMeasurement, support: CrackSupport) -> Reason | None:
        return crack_rejection(
            support,
            length_m=m.length_m or 0.0,
            width_m=m.mean_width_m if m.mean_width_m is not None else float("inf"),
            spacing_m=m.spacing_m,
            min_length_m=gate.min_length_m,
            max_width_m=gate.max_width_m,
            width_spacings=gate.width_spacings,
            min_elongation=gate.min_elongation,
            min_support_points=gate.min_support_points,
            min_planar_fraction=gate.min_planar_fraction,
            min_on_plane_fraction=gate.min_on_plane_fraction,
            min_fill_fraction=gate.min_fill_fraction,
            max_texture_fraction=gate.max_texture_fraction,
        )

    # 1. the size alone (no plane fit): a crack on an ideal support that is still none
    size: list[Reason | None] = []
    crack_like = np.zeros(p.shape[0], dtype=bool)
    for m in measurements:
        if not gate.enabled or m.class_name not in cfg.crack_classes or m.length_m is None:
            size.append(None)
            continue
        size.append(reject(m, CrackSupport.ideal()))
        if size[-1] is None:
            crack_like[np.asarray(m.point_indices, dtype=np.int64)] = True
    # texture: the crack labels that are no crack (specks, blobs); another crack-sized piece
    # nearby (a crack split by a gap, a second crack) is not texture
    texture = labelled & ~crack_like

    # 2. the support of each crack of a crack's size
    kept: list[DefectMeasurement] = []
    rejected: list[tuple[DefectMeasurement, Reason, CrackSupport]] = []
    tree: cKDTree | None = None
    for m, reason in zip(measurements, size, strict=True):
        if not gate.enabled or m.class_name not in cfg.crack_classes or m.length_m is None:
            kept.append(m)
            continue
        support = CrackSupport.empty()
        if reason is None:
            idx = np.asarray(m.point_indices, dtype=np.int64)
            if tree is None:
                tree = cKDTree(p)
            near = tree.query_ball_point(p[idx], r=gate.band_m)
            around = np.unique(np.concatenate([np.asarray(n, dtype=np.int64) for n in near]))
            others = np.setdiff1d(around, idx, assume_unique=True)
            # the texture's context: around every few members (a crack's neighbours overlap)
            step = max(1, idx.size // MAX_TEXTURE_PROBES)
            ctx = tree.query_ball_point(p[idx[::step]], r=gate.texture_radius_m)
            wide = np.unique(np.concatenate([np.asarray(n, dtype=np.int64) for n in ctx]))
            context = np.setdiff1d(wide, idx, assume_unique=True)
            support = crack_support(
                p[idx],
                p[others],
                band_m=gate.band_m,
                threshold_m=gate.threshold_m,
                cell_m=gate.cell_spacings * m.spacing_m,
                iterations=cfg.plane_iterations,
                context_labelled=texture[context],
            )
            reason = reject(m, support)
        if reason is None:
            kept.append(m)
        else:
            rejected.append((m, reason, support))
    renumbered = tuple(dataclasses.replace(m, id=k + 1) for k, m in enumerate(kept))
    return CrackScreen(renumbered, tuple(rejected))


def to_findings(
    measurements: Sequence[DefectMeasurement],
    points: ArrayLike,
    *,
    first_id: int = 1,
    config: QuantifyConfig | None = None,
) -> tuple[Finding, ...]:
    """Findings of ``anomap inspect`` for measured defects: kind ``defect``, level ``alarm``, no
    modalities, the PCA box of the defect's points as extent, its concave area (``area_method``
    ``defect:<class>``), its ``defect_class``, ``severity`` and ``measurements``.
    points: (N, 3) the map the measurements' point indices refer to."""
    cfg = config or QuantifyConfig()
    p = as_points(points)
    out: list[Finding] = []
    for k, m in enumerate(measurements):
        idx = np.asarray(m.point_indices, dtype=np.int64)
        if idx.size == 0 or int(idx.max()) >= p.shape[0]:
            msg = (
                f"defect {m.id} ({m.class_name}) has point indices outside the map of "
                f"{p.shape[0]} points; pass the map it was measured on"
            )
            raise InputError(msg)
        low = m.n_points < cfg.min_confident_points
        notes: list[str] = []
        if low:
            notes.append(f"{m.n_points} points < {cfg.min_confident_points}")
        out.append(
            Finding(
                id=first_id + k,
                kind="defect",
                level="alarm",
                modalities=(),
                center_m=m.center,
                extent=pca_box(p[idx]),
                stats=(),
                area_m2=m.area_m2,
                area_method=f"defect:{m.class_name}",
                point_count=m.n_points,
                low_confidence=low,
                confidence_notes=tuple(notes),
                point_indices=m.point_indices,
                defect_class=m.class_name,
                severity=m.severity,
                measurements=m.measurements(),
            )
        )
    return tuple(out)


__all__ = [
    "CrackScreen",
    "DefectMeasurement",
    "quantify_defects",
    "screen_cracks",
    "to_findings",
]
