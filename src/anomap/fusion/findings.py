"""Findings: alarmed points of all modalities clustered into places on the asset (TA-Mapping
Sec. 4.3–4.4, 5.3 and 6), with thermal warnings and acoustic reflections beside them.

One finding is one place: the alarmed points of every modality are clustered together, and a
finding's modalities are those whose alarms it holds (a hot, leaking valve is one finding with
two modalities). Per finding:

* ``center``: the mean of the per-modality locations (thermal: the centroid of its alarmed
  points; acoustic: the alarmed point nearest to its triangulated source, the source snapped
  onto the map, else the centroid), so a large acoustic blob does not pull a small hot spot's
  finding away (each modality weighs the same);
* ``extent``: the PCA box of all its alarmed points (axes longest first, full side lengths);
* per modality: peak (the largest fused value of its alarmed points) with the point and frame
  it came from, mean (of the fused values of its alarmed points), points, views (the largest
  per-point count of frames that saw one of its points, or for acoustics the frames of its
  triangulated source if more), frames (the distinct frames of maximum of its points, loudest
  or hottest first, then the source's frames) and, for acoustics, the triangulated source;
* ``area_m2``: convex hull of its points projected onto the box's first two axes (``hull``),
  or occupied voxel squares there (``voxel``);
* ``low_confidence``: fewer than ``min_points`` alarmed points or, in a modality, fewer than
  ``min_views`` views.

A warning is a thermal cluster below the alarm that is clearly warmer than its surroundings
(:func:`anomap.fusion.alarms.thermal_warnings`); it is reported with level ``warning`` and its
contrast, and it is never an alarm.

The records (:class:`Finding`, :class:`ModalityStats`, :class:`OrientedBox`, :func:`pca_box`)
are in :mod:`anomap.core.findings`; this module exports them too, for code written before.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.clustering import as_points, cluster_points

# The records live in anomap.core.findings; they are exported here too so that code importing
# them from anomap.fusion.findings keeps working (new code imports them from anomap.core).
from anomap.core.findings import (
    MODALITIES,
    UNITS,
    AcousticSourceEstimate,
    Finding,
    Findings,
    Level,
    Modality,
    ModalityStats,
    OrientedBox,
    Vec3,
    pca_box,
)
from anomap.errors import InputError
from anomap.fusion.alarms import (
    WarmCluster,
    alarm_mask,
    as_values,
    thermal_warnings,
)
from anomap.fusion.coding import anomaly_rgb, common_alarm_mask
from anomap.fusion.config import FusionConfig
from anomap.fusion.reflections import (
    EXPLAINED_DIRECT,
    EXPLAINED_REFLECTION,
    AcousticAnalysis,
    AcousticView,
    Explanation,
    PeakRays,
    Reflection,
    analyse_acoustics,
    explain_acoustic_alarms,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def _xyz(a: ArrayLike) -> Vec3:
    x, y, z = (float(v) for v in np.asarray(a, dtype=np.float64).reshape(3))
    return x, y, z


# --------------------------------------------------------------------------------------------
# input


@dataclass(frozen=True, eq=False)
class ModalityValues:
    """One modality's fused per-point values, as the labeling stage writes them.

    max: (N,) float64 the fused value (maximum over the frames that saw the point; °C or dB),
        NaN where no frame saw it; this is the value alarms are raised on.
    mean: (N,) float64 mean over those frames (optional, reported only).
    count: (N,) int number of frames that saw the point (optional; views per finding).
    frame_of_max: (N,) int frame index of the maximum, -1 unseen (optional; frames per
        finding, and which acoustic frame to explain a point's alarm with).
    """

    max: FloatArray
    mean: FloatArray | None = None
    count: IntArray | None = None
    frame_of_max: IntArray | None = None

    def __post_init__(self) -> None:
        v = np.asarray(self.max, dtype=np.float64).reshape(-1)
        n = v.shape[0]
        object.__setattr__(self, "max", v)
        if self.mean is not None:
            object.__setattr__(self, "mean", as_values(self.mean, n, "mean"))
        for name in ("count", "frame_of_max"):
            a = getattr(self, name)
            if a is None:
                continue
            arr = np.asarray(a).reshape(-1)
            if arr.shape[0] != n:
                msg = f"per-point field {name!r} has {arr.shape[0]} values for {n} points"
                raise InputError(msg)
            object.__setattr__(self, name, arr.astype(np.int64))

    def __len__(self) -> int:
        return int(self.max.shape[0])

    @staticmethod
    def from_fields(
        fields: Mapping[str, ArrayLike],
        modality: Modality,
        *,
        names: Mapping[str, str] | None = None,
    ) -> ModalityValues:
        """From a point cloud's fields, by the labeling stage's names: thermal
        ``temperature_c_max``, ``temperature_c_mean``, ``thermal_count``,
        ``thermal_frame_of_max``; acoustic ``spl_db_max``, ``spl_db_mean``, ``acoustic_count``,
        ``acoustic_frame_of_max``. ``names`` overrides them (keys max, mean, count,
        frame_of_max); fields other than max may be absent."""
        base = "temperature_c" if modality == "thermal" else "spl_db"
        default = {
            "max": f"{base}_max",
            "mean": f"{base}_mean",
            "count": f"{modality}_count",
            "frame_of_max": f"{modality}_frame_of_max",
        }
        chosen = {**default, **(names or {})}
        if chosen["max"] not in fields:
            msg = (
                f"the map has no {modality} field {chosen['max']!r} (fields: "
                f"{', '.join(sorted(fields)) or 'none'}); label the map first or name the field"
            )
            raise InputError(msg)

        def get(key: str) -> Any:
            name = chosen[key]
            return np.asarray(fields[name]) if name in fields else None

        return ModalityValues(get("max"), get("mean"), get("count"), get("frame_of_max"))


# --------------------------------------------------------------------------------------------
# kernels


def projected_area_m2(
    points: ArrayLike,
    box: OrientedBox,
    *,
    voxel_size_m: float,
    mode: Literal["hull", "voxel"] = "hull",
) -> float:
    """Area of (K, 3) points on their PCA plane (the box's first two axes), m².

    ``hull``: convex hull of the projected points (fewer than 3 points, or collinear ones:
    the ``voxel`` area); ``voxel``: distinct voxel_size_m squares they occupy × voxel_size_m².
    """
    p = as_points(points)
    if p.shape[0] == 0:
        return 0.0
    axes = np.asarray(box.axes)[:2]
    uv = np.einsum("kj,ij->ki", p - np.asarray(box.center_m), axes)
    cells = np.unique(np.floor(uv / voxel_size_m).astype(np.int64), axis=0)
    voxel_area = float(cells.shape[0]) * voxel_size_m**2
    if mode == "voxel" or p.shape[0] < 3:
        return voxel_area
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(uv)
    except QhullError:
        return voxel_area
    return float(hull.volume)  # a 2-D hull's "volume" is its area


def _ordered_frames(values: FloatArray, frames: IntArray | None) -> tuple[int, ...]:
    if frames is None:
        return ()
    order = np.argsort(-values, kind="stable")
    out: list[int] = []
    seen: set[int] = set()
    for f in frames[order].tolist():
        if f >= 0 and f not in seen:
            seen.add(f)
            out.append(int(f))
    return tuple(out)


def modality_stats(
    points: FloatArray,
    values: ModalityValues,
    members: IntArray,
    modality: Modality,
    *,
    source: AcousticSourceEstimate | None = None,
) -> ModalityStats:
    """The statistics of ``modality`` over the finding's points ``members`` (indices, (K,))
    that are in its alarm (or warm, for a warning)."""
    v = values.max[members]
    k = int(np.argmax(v))
    peak_frame = None
    if values.frame_of_max is not None:
        f = int(values.frame_of_max[members[k]])
        peak_frame = f if f >= 0 else None
    views = int(np.max(values.count[members])) if values.count is not None else 0
    frames = _ordered_frames(
        v, None if values.frame_of_max is None else values.frame_of_max[members]
    )
    if values.count is None:
        views = len(frames)
    location = points[members].mean(axis=0)
    if source is not None:
        views = max(views, source.views)
        frames = (*frames, *(f for f in source.frames if f not in set(frames)))
        gap = np.linalg.norm(points[members] - np.asarray(source.position_m)[None, :], axis=1)
        location = points[members[int(np.argmin(gap))]]
    return ModalityStats(
        modality=modality,
        peak=float(v[k]),
        mean=float(np.mean(v)),
        location_m=_xyz(location),
        peak_position_m=_xyz(points[members[k]]),
        peak_frame=peak_frame,
        points=int(members.size),
        views=views,
        frames=frames,
        source=source,
    )


def _displaced(
    p: FloatArray,
    explanation: Explanation,
    sources: Sequence[AcousticSourceEstimate],
    radius_m: float,
) -> BoolArray:
    """(N,) bool: explained by a direct source farther than ``radius_m`` + 2σ of its position
    (a lobe's spill onto the background; the 2σ keeps a poorly triangulated source's own
    surface)."""
    out = np.zeros(p.shape[0], dtype=bool)
    direct = np.flatnonzero(explanation.kind == EXPLAINED_DIRECT)
    if direct.size == 0:
        return out
    where = np.array([s.position_m for s in sources], dtype=np.float64)[explanation.index[direct]]
    sigma = np.array([s.position_sigma_m for s in sources], dtype=np.float64)
    limit = radius_m + 2.0 * np.minimum(sigma[explanation.index[direct]], 10.0)
    out[direct] = np.linalg.norm(p[direct] - where, axis=1) > limit
    return out


def _majority_source(
    members: IntArray,
    explanation: Explanation,
    acoustic_alarm: BoolArray,
    sources: Sequence[AcousticSourceEstimate],
) -> AcousticSourceEstimate | None:
    """The direct source that explains most of the cluster's acoustic alarm points."""
    idx = members[acoustic_alarm[members]]
    idx = idx[explanation.kind[idx] == EXPLAINED_DIRECT]
    if idx.size == 0:
        return None
    values, counts = np.unique(explanation.index[idx], return_counts=True)
    return sources[int(values[int(np.argmax(counts))])]


def _merge_by_source(
    p: FloatArray,
    labels: IntArray,
    explanation: Explanation,
    alarmed: IntArray,
    acoustic_alarm: BoolArray,
    sources: Sequence[AcousticSourceEstimate],
    *,
    association_m: float,
) -> IntArray:
    """One place per sound source.

    Clusters whose acoustic alarm points are mostly explained by the same direct source are one
    place (the suction cup, its arm and the table under it). A cluster with no acoustic alarm
    (a hot spot) within ``association_m`` of where a source meets the map (its alarmed point
    nearest the source) joins that source's cluster: the hot relay above a leaking valve is one
    finding even where the leak's blob does not reach it.
    labels: (K,) cluster of each alarmed point (indices ``alarmed`` into p).
    """
    if labels.size == 0 or int(labels.max()) < 1:
        return labels
    from scipy.spatial import cKDTree

    n_clusters = int(labels.max()) + 1
    target = np.arange(n_clusters)
    owner: dict[int, int] = {}
    silent: list[int] = []
    for k in range(n_clusters):
        idx = alarmed[labels == k]
        heard = idx[acoustic_alarm[idx]]
        idx = heard[explanation.kind[heard] == EXPLAINED_DIRECT]
        if heard.size == 0:
            silent.append(k)
        if idx.size == 0:
            continue
        values, counts = np.unique(explanation.index[idx], return_counts=True)
        src = int(values[int(np.argmax(counts))])
        target[k] = owner.setdefault(src, k)
    if silent and owner:
        anchors, anchor_cluster = [], []
        for src, k in owner.items():
            heard = alarmed[(target[labels] == k)]
            heard = heard[acoustic_alarm[heard]]
            x = np.asarray(sources[src].position_m)
            anchors.append(p[heard[int(np.argmin(np.linalg.norm(p[heard] - x, axis=1)))]])
            anchor_cluster.append(k)
        tree = cKDTree(np.asarray(anchors))
        for k in silent:
            dist, j = tree.query(p[alarmed[labels == k]], distance_upper_bound=association_m)
            if np.isfinite(dist).any():
                target[k] = anchor_cluster[int(j[int(np.argmin(dist))])]
    out = labels.copy()
    keep = labels >= 0
    out[keep] = target[labels[keep]]
    _, dense = np.unique(out[keep], return_inverse=True)
    out[keep] = dense.reshape(-1)
    return out


def _confidence(
    stats: Sequence[ModalityStats], count: int, *, min_points: int, min_views: int
) -> tuple[bool, tuple[str, ...]]:
    notes = []
    if count < min_points:
        notes.append(f"{count} points (< {min_points})")
    for s in stats:
        if s.views < min_views:
            notes.append(f"{s.modality} seen in {s.views} views (< {min_views})")
    return bool(notes), tuple(notes)


# --------------------------------------------------------------------------------------------
# orchestration


@dataclass(frozen=True, eq=False)
class FusionResult:
    """What the fusion stage returns.

    findings: alarms first (two modalities before one, then by peak over alarm level), then
        warnings by contrast; ids 1, 2, ... in that order.
    reflections: acoustic reflections (never findings); sources: direct acoustic sources.
    fields: per-point fields for map.ply: ``temperature_c`` and ``spl_db`` (fused maxima),
        ``thermal_alarm``, ``acoustic_alarm`` (after reflections are removed),
        ``acoustic_reflection`` (alarm removed: a reflection's), ``common_alarm`` (both alarms
        in one voxel), ``thermal_warning`` (uint8 0/1 flags), ``finding_id`` (int32, 0 none),
        ``rgb`` ((N, 3) uint8 colour code).
    rays: the acoustic peak rays that were used (for plots and debugging).
    """

    findings: tuple[Finding, ...]
    reflections: tuple[Reflection, ...]
    sources: tuple[AcousticSourceEstimate, ...]
    fields: Mapping[str, NDArray[Any]]
    config: FusionConfig
    rays: PeakRays = field(default_factory=PeakRays.empty, repr=False)

    def extended(self, new: Sequence[Finding]) -> FusionResult:
        """This result with ``new`` findings (defects, changes) after its own: renumbered after
        them and their ids in the map's ``finding_id`` (:meth:`Findings.extend`)."""
        merged = Findings(self.findings, self.fields["finding_id"]).extend(new)
        fields = {**self.fields, "finding_id": merged.finding_id}
        return replace(self, findings=merged.findings, fields=fields)

    def to_json(self) -> dict[str, Any]:
        """The findings.json document (docs/findings.md), without ``schema_version`` (the
        writer, :func:`anomap.io.findings.write_findings`, adds it)."""
        a = self.config.alarms
        return {
            "alarm_levels": {"thermal_c": a.thermal_alarm_c, "acoustic_db": a.acoustic_alarm_db},
            "findings": [f.to_json() for f in self.findings],
            "reflections": [r.to_json() for r in self.reflections],
            "acoustic_sources": [s.to_json() for s in self.sources],
            "config": self.config.model_dump(mode="json"),
        }


def _finding(
    fid: int,
    level: Level,
    p: FloatArray,
    members: IntArray,
    per_modality: dict[Modality, IntArray],
    values: dict[Modality, ModalityValues],
    source: AcousticSourceEstimate | None,
    config: FusionConfig,
    warm: WarmCluster | None = None,
) -> Finding:
    fc = config.findings
    stats: list[ModalityStats] = []
    for m in MODALITIES:
        idx = per_modality.get(m)
        if idx is None or idx.size == 0:
            continue
        src = source if m == "acoustic" else None
        stats.append(modality_stats(p, values[m], idx, m, source=src))
    box = pca_box(p[members])
    area = projected_area_m2(
        p[members], box, voxel_size_m=config.coding.voxel_size_m, mode=fc.area_mode
    )
    low, notes = _confidence(
        stats, int(members.size), min_points=fc.min_points, min_views=fc.min_views
    )
    return Finding(
        id=fid,
        kind="alarm",
        level=level,
        modalities=tuple(s.modality for s in stats),
        center_m=_xyz(np.mean([s.location_m for s in stats], axis=0)),
        extent=box,
        stats=tuple(stats),
        area_m2=area,
        area_method=fc.area_mode,
        point_count=int(members.size),
        low_confidence=low,
        confidence_notes=notes,
        contrast_c=None if warm is None else warm.contrast_c,
        surroundings_c=None if warm is None else warm.surroundings_c,
        point_indices=tuple(int(i) for i in members),
    )


def _severity(f: Finding, config: FusionConfig) -> tuple[int, int, float]:
    a = config.alarms
    level = {"thermal": a.thermal_alarm_c, "acoustic": a.acoustic_alarm_db}
    ratio = max((s.peak / max(level[s.modality], 1e-9) for s in f.stats), default=0.0)
    if f.level == "warning":
        return (1, 0, -(f.contrast_c or 0.0))
    return (0, -len(f.modalities), -ratio)


def fuse(
    points: ArrayLike,
    *,
    thermal: ModalityValues | None = None,
    acoustic: ModalityValues | None = None,
    acoustic_views: Sequence[AcousticView] = (),
    config: FusionConfig | None = None,
) -> FusionResult:
    """Alarms, colour code, reflections and findings of a labelled map (module docstring).

    points: (N, 3) float64 map frame, m; thermal, acoustic: their fused per-point values
    (either may be None); acoustic_views: the acoustic frames (pose, camera, SPL image or
    peaks; ``frame_id`` as in ``acoustic.frame_of_max``) for source triangulation and
    reflections (none: no reflection analysis).
    """
    cfg = config or FusionConfig()
    p = as_points(points)
    n = p.shape[0]
    values: dict[Modality, ModalityValues] = {}
    given: tuple[tuple[Modality, ModalityValues | None], ...] = (
        ("thermal", thermal),
        ("acoustic", acoustic),
    )
    for m, v in given:
        if v is not None:
            if len(v) != n:
                msg = f"{m} values have {len(v)} points, the map {n}; label this map"
                raise InputError(msg)
            values[m] = v
    nan = np.full(n, np.nan)
    temperature = values["thermal"].max if "thermal" in values else nan
    spl = values["acoustic"].max if "acoustic" in values else nan

    # 1. alarms per modality: fixed levels (TA-Mapping Sec. 4.3)
    thermal_alarm = alarm_mask(temperature, threshold=cfg.alarms.thermal_alarm_c)
    acoustic_alarm = alarm_mask(spl, threshold=cfg.alarms.acoustic_alarm_db)

    # 2. acoustic sources by triangulation; alarms put where the sound came from (Sec. 6):
    #    a reflection's alarms and a lobe's spill onto the background are dropped
    analysis = AcousticAnalysis(PeakRays.empty(), (), (), ())
    explanation = Explanation(np.zeros(n, np.int8), np.full(n, -1, np.int64), np.full(n, np.nan))
    if cfg.reflections.enabled and acoustic_views and acoustic_alarm.any():
        analysis = analyse_acoustics(
            p,
            acoustic_views,
            config=cfg.reflections,
            acoustic_alarm_db=cfg.alarms.acoustic_alarm_db,
        )
        explanation = explain_acoustic_alarms(
            p,
            acoustic_alarm,
            analysis,
            acoustic_views,
            frame_of_max=values["acoustic"].frame_of_max,
            explain_max_deg=cfg.reflections.explain_max_deg,
            gate_deg=2.0 * max(cfg.reflections.max_ray_gap_deg, cfg.reflections.max_residual_deg),
        )
    reflected = explanation.kind == EXPLAINED_REFLECTION
    displaced = _displaced(p, explanation, analysis.sources, cfg.reflections.source_radius_m)
    acoustic_alarm = acoustic_alarm & ~reflected & ~displaced

    # 3. colour code: red thermal, blue acoustic, green where both meet in a voxel (Sec. 4.3-4.4)
    common = common_alarm_mask(
        p, thermal_alarm, acoustic_alarm, voxel_size_m=cfg.coding.voxel_size_m
    )
    rgb = anomaly_rgb(
        temperature,
        spl,
        thermal_alarm_c=cfg.alarms.thermal_alarm_c,
        acoustic_alarm_db=cfg.alarms.acoustic_alarm_db,
        thermal_alarm=thermal_alarm,
        acoustic_alarm=acoustic_alarm,
        common=common,
        mode=cfg.coding.mode,
    )

    # 4. alarm findings: the alarmed points of all modalities clustered together (Sec. 6: DBSCAN)
    alarmed = np.flatnonzero(thermal_alarm | acoustic_alarm)
    labels = cluster_points(
        p[alarmed],
        distance_m=cfg.findings.cluster_distance_m,
        min_points=cfg.findings.min_cluster_points,
    )
    labels = _merge_by_source(
        p,
        labels,
        explanation,
        alarmed,
        acoustic_alarm,
        analysis.sources,
        association_m=cfg.reflections.association_m,
    )
    found: list[Finding] = []
    for k in range(int(labels.max()) + 1 if labels.size else 0):
        members = alarmed[labels == k]
        per: dict[Modality, IntArray] = {
            "thermal": members[thermal_alarm[members]],
            "acoustic": members[acoustic_alarm[members]],
        }
        src = _majority_source(members, explanation, acoustic_alarm, analysis.sources)
        found.append(_finding(0, "alarm", p, members, per, values, src, cfg))

    # 5. thermal warnings: warm parts below the alarm, clearly warmer than their surroundings
    warning = np.zeros(n, dtype=bool)
    if cfg.warnings.enabled and "thermal" in values:
        w = cfg.warnings
        for warm in thermal_warnings(
            p,
            temperature,
            alarm=thermal_alarm,
            min_temperature_c=w.min_temperature_c,
            min_contrast_c=w.min_contrast_c,
            ring_inner_m=w.ring_inner_m,
            ring_outer_m=w.ring_outer_m,
            min_ring_points=w.min_ring_points,
            cluster_distance_m=cfg.findings.cluster_distance_m,
            exclude_distance_m=2.0 * cfg.findings.cluster_distance_m,
        ):
            warning[warm.indices] = True
            found.append(
                _finding(
                    0,
                    "warning",
                    p,
                    warm.indices,
                    {"thermal": warm.indices},
                    values,
                    None,
                    cfg,
                    warm,
                )
            )

    # 6. ids by severity; the map's finding_id; reflections linked to the finding of their source
    found.sort(key=lambda f: _severity(f, cfg))
    numbered = Findings.empty(n).extend(found)
    findings, finding_id = numbered.findings, numbered.finding_id
    reflections = []
    for j, r in enumerate(analysis.reflections):
        holder = None
        if r.source_id is not None:
            holder = next(
                (
                    f.id
                    for f in findings
                    if (s := f.stat("acoustic")) is not None
                    and s.source is not None
                    and s.source.id == r.source_id
                ),
                None,
            )
        if holder is None and r.mirrored_position_m is not None and findings:
            holder = _nearest_finding(p, findings, r.mirrored_position_m, cfg)
        removed = int(np.sum(reflected & (explanation.index == j)))
        reflections.append(replace(r, finding_id=holder, points_removed=removed))

    fields: dict[str, NDArray[Any]] = {
        "temperature_c": temperature.astype(np.float32),
        "spl_db": spl.astype(np.float32),
        "thermal_alarm": thermal_alarm.astype(np.uint8),
        "acoustic_alarm": acoustic_alarm.astype(np.uint8),
        "acoustic_reflection": reflected.astype(np.uint8),
        "acoustic_displaced": displaced.astype(np.uint8),
        "common_alarm": common.astype(np.uint8),
        "thermal_warning": warning.astype(np.uint8),
        "finding_id": finding_id,
        "rgb": rgb,
    }
    return FusionResult(
        findings=findings,
        reflections=tuple(reflections),
        sources=analysis.sources,
        fields=fields,
        config=cfg,
        rays=analysis.rays,
    )


def _nearest_finding(
    p: FloatArray, findings: Sequence[Finding], position: Vec3, cfg: FusionConfig
) -> int | None:
    """The alarm finding with an acoustic point within ``association_m`` of ``position``."""
    x = np.asarray(position)
    best, best_d = None, cfg.reflections.association_m
    for f in findings:
        if f.level != "alarm" or "acoustic" not in f.modalities:
            continue
        d = float(np.min(np.linalg.norm(p[list(f.point_indices)] - x[None, :], axis=1)))
        if d <= best_d:
            best, best_d = f.id, d
    return best


__all__ = [
    "MODALITIES",
    "UNITS",
    "AcousticSourceEstimate",
    "Finding",
    "Findings",
    "FusionResult",
    "Level",
    "Modality",
    "ModalityStats",
    "ModalityValues",
    "OrientedBox",
    "fuse",
    "modality_stats",
    "pca_box",
    "projected_area_m2",
]
