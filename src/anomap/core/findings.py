"""Findings: the records every stage after the map makes and reads (docs/findings.md).

A :class:`Finding` is one place on the asset worth reporting. Its ``kind`` says which stage
made it, so no reader has to guess it from other fields:

* ``alarm``: the thermal/acoustic fusion (anomap.fusion.fuse), an alarm or a thermal warning
  (its ``level`` says which); it holds at least one modality;
* ``defect``: a measured defect (anomap.quantify.to_findings): ``defect_class`` (crack, spall,
  ...), ``severity`` and ``measurements``, no modalities;
* ``change``: a change against baseline inspections (anomap.change.against_baselines):
  ``defect_class`` the change class (deformation, leakage, foreign_object), ``object_id`` the
  object that changed, ``measurements``, no modalities.

:class:`Findings` is the findings of one map with the map's per-point ``finding_id``;
:meth:`Findings.extend` is how a stage adds its findings after the others. :func:`pca_box`
is the box every stage gives a finding. Pure records and numpy; no I/O.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.clustering import as_points
from anomap.errors import InputError

FloatArray = NDArray[np.float64]
Int32Array = NDArray[np.int32]

Modality = Literal["thermal", "acoustic"]
Level = Literal["alarm", "warning"]
FindingKind = Literal["alarm", "defect", "change"]
MODALITIES: tuple[Modality, ...] = ("thermal", "acoustic")
FINDING_KINDS: tuple[FindingKind, ...] = ("alarm", "defect", "change")
UNITS: dict[str, str] = {"thermal": "degC", "acoustic": "dB"}
Vec3 = tuple[float, float, float]

#: Compatibility only: the defect classes of change findings in findings.json files written
#: before findings had ``kind`` (see :func:`finding_kind`). Frozen: new change classes come
#: with ``kind``, so this list never grows.
_PRE_KIND_CHANGE_CLASSES = ("deformation", "leakage", "foreign_object")


def _xyz(a: ArrayLike) -> Vec3:
    x, y, z = (float(v) for v in np.asarray(a, dtype=np.float64).reshape(3))
    return x, y, z


# --------------------------------------------------------------------------------------------
# findings.json dicts: the compatibility rules, in one place


def finding_kind(d: Mapping[str, Any]) -> FindingKind:
    """The kind of a findings.json record: its ``kind``, or, in a file written before findings
    had one, the rule readers used then: a change class in ``defect_class`` is a change, any
    other class a defect, no class an alarm (or warning) of the fusion."""
    kind = d.get("kind")
    if kind is not None:
        if kind not in FINDING_KINDS:
            msg = f"finding {d.get('id', '?')}: kind {kind!r} is not one of {FINDING_KINDS}"
            raise InputError(msg)
        return cast(FindingKind, kind)
    cls = d.get("defect_class")  # compatibility rule (findings.json without "kind")
    if cls in _PRE_KIND_CHANGE_CLASSES:
        return "change"
    return "alarm" if cls is None else "defect"


def finding_object_id(d: Mapping[str, Any]) -> int | None:
    """The object id of a findings.json record (change findings): its ``object_id``, or, in a
    file written before findings had one, ``measurements["object_id"]`` (a float there)."""
    oid = d.get("object_id")
    if oid is None:
        oid = (d.get("measurements") or {}).get("object_id")  # compatibility rule
    return None if oid is None else int(oid)


# --------------------------------------------------------------------------------------------
# records


@dataclass(frozen=True)
class AcousticSourceEstimate:
    """A triangulated acoustic source (or mirror image of one; anomap.fusion.reflections).

    position_m: least-squares point of its rays, map frame; kind: ``direct`` or
    ``reflection``; frames: the frames whose peaks it explains; peak_db: the loudest of those
    peaks; residual_rms_deg / residual_max_deg: angular ray residuals at ``position_m``;
    parallax_deg: the widest angle between two of its rays (depth is well determined above a
    few degrees); blocked_fraction: share of its frames whose camera → source segment crosses
    a map surface; position_sigma_m: 1σ of the position along its worst-determined direction
    (:func:`anomap.fusion.reflections.position_sigma_m`, usually the line of sight).
    ray_indices: into the :class:`~anomap.fusion.reflections.PeakRays` it was found in (not
    serialised).
    """

    id: int
    position_m: tuple[float, float, float]
    kind: Literal["direct", "reflection"]
    frames: tuple[int, ...]
    peak_db: float
    residual_rms_deg: float
    residual_max_deg: float
    parallax_deg: float
    blocked_fraction: float
    position_sigma_m: float
    ray_indices: tuple[int, ...] = field(default=(), compare=False, repr=False)

    @property
    def views(self) -> int:
        return len(self.frames)

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "position": list(self.position_m),
            "frames": list(self.frames),
            "views": self.views,
            "peak_db": self.peak_db,
            "residual_rms_deg": self.residual_rms_deg,
            "residual_max_deg": self.residual_max_deg,
            "parallax_deg": self.parallax_deg,
            "blocked_fraction": self.blocked_fraction,
            "position_sigma_m": self.position_sigma_m,
        }

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> AcousticSourceEstimate:
        return AcousticSourceEstimate(
            id=int(d["id"]),
            position_m=_xyz(d["position"]),
            kind=d["kind"],
            frames=tuple(int(f) for f in d["frames"]),
            peak_db=float(d["peak_db"]),
            residual_rms_deg=float(d["residual_rms_deg"]),
            residual_max_deg=float(d["residual_max_deg"]),
            parallax_deg=float(d["parallax_deg"]),
            blocked_fraction=float(d["blocked_fraction"]),
            position_sigma_m=float(d["position_sigma_m"]),
        )


@dataclass(frozen=True)
class OrientedBox:
    """A PCA box: center_m (3,), axes: three unit row vectors (longest side first), size_m:
    full side lengths along them (m)."""

    center_m: Vec3
    axes: tuple[Vec3, Vec3, Vec3]
    size_m: Vec3

    def corners(self) -> FloatArray:
        """(8, 3) the box's corners, map frame (for outlining a finding in an image)."""
        c = np.asarray(self.center_m)
        a = np.asarray(self.axes)
        h = 0.5 * np.asarray(self.size_m)
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
        out: FloatArray = c[None, :] + np.einsum("kj,j,ji->ki", signs, h, a)
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "center": list(self.center_m),
            "axes": [list(a) for a in self.axes],
            "size_m": list(self.size_m),
            "corners": self.corners().tolist(),
        }

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> OrientedBox:
        a0, a1, a2 = (_xyz(a) for a in d["axes"])
        return OrientedBox(_xyz(d["center"]), (a0, a1, a2), _xyz(d["size_m"]))


@dataclass(frozen=True)
class ModalityStats:
    """One modality of a finding (docs/findings.md). location_m: where the modality puts the
    finding (thermal: centroid of its alarmed points; acoustic: its alarmed point nearest to the
    triangulated source, else their centroid); peak_frame: frame index of the peak (None when
    the labeling gave no frames); source: the triangulated acoustic source (acoustic)."""

    modality: Modality
    peak: float
    mean: float
    location_m: Vec3
    peak_position_m: Vec3
    peak_frame: int | None
    points: int
    views: int
    frames: tuple[int, ...]
    source: AcousticSourceEstimate | None = None

    @property
    def unit(self) -> str:
        return UNITS[self.modality]


@dataclass(frozen=True)
class Finding:
    """One place on the asset with an alarm, a warning, a defect or a change (module docstring,
    docs/findings.md). point_indices: its points, indices into the map (in memory only; map.ply's
    ``finding_id`` field holds the same)."""

    id: int
    level: Level
    modalities: tuple[Modality, ...]
    center_m: Vec3
    extent: OrientedBox
    stats: tuple[ModalityStats, ...]
    area_m2: float
    area_method: str
    point_count: int
    low_confidence: bool
    confidence_notes: tuple[str, ...] = ()
    contrast_c: float | None = None
    surroundings_c: float | None = None
    defect_class: str | None = None
    """Class of a defect (crack, spall, ...) or of a change (deformation, leakage,
    foreign_object); None for the alarm and warning findings of the fusion."""
    severity: str | None = None
    """Severity from ``QuantifyConfig.severity_rules`` (defects only)."""
    measurements: Mapping[str, float] = field(default_factory=dict, compare=False)
    """A defect's or change's measures (m, m², m³; docs/findings.md, docs/change-in-inspect.md)."""
    point_indices: tuple[int, ...] = field(default=(), compare=False, repr=False)
    kind: FindingKind = field(default="alarm", kw_only=True)
    """Which stage made it: ``alarm`` (fusion: alarms and warnings), ``defect``, ``change``."""
    object_id: int | None = field(default=None, kw_only=True)
    """The object a change finding is about (the segmentation's instance id); None otherwise."""

    def __post_init__(self) -> None:
        if self.kind not in FINDING_KINDS:
            msg = f"finding {self.id}: kind {self.kind!r} is not one of {FINDING_KINDS}"
            raise InputError(msg)
        if self.kind == "alarm" and not self.modalities:
            msg = (
                f"finding {self.id}: an alarm finding holds at least one modality; give a "
                "defect or change finding its kind"
            )
            raise InputError(msg)
        if self.kind != "alarm" and self.defect_class is None:
            msg = f"finding {self.id}: a {self.kind} finding needs its defect_class"
            raise InputError(msg)

    def stat(self, modality: Modality) -> ModalityStats | None:
        """The statistics of ``modality``, None if the finding does not hold it."""
        return next((s for s in self.stats if s.modality == modality), None)

    def to_json(self) -> dict[str, Any]:
        """The finding's record in findings.json (docs/findings.md)."""
        by = {s.modality: s for s in self.stats}
        source = by["acoustic"].source if "acoustic" in by else None
        return {
            "id": self.id,
            "kind": self.kind,
            "level": self.level,
            "modalities": list(self.modalities),
            "center": list(self.center_m),
            "extent": self.extent.to_json(),
            "peak": {m: s.peak for m, s in by.items()},
            "mean": {m: s.mean for m, s in by.items()},
            "location": {m: list(s.location_m) for m, s in by.items()},
            "unit": {m: s.unit for m, s in by.items()},
            "peak_position": {m: list(s.peak_position_m) for m, s in by.items()},
            "peak_frame": {m: s.peak_frame for m, s in by.items()},
            "points": {m: s.points for m, s in by.items()},
            "views": {m: s.views for m, s in by.items()},
            "frames": {m: list(s.frames) for m, s in by.items()},
            "point_count": self.point_count,
            "area_m2": self.area_m2,
            "area_method": self.area_method,
            "low_confidence": self.low_confidence,
            "confidence_notes": list(self.confidence_notes),
            "contrast_c": self.contrast_c,
            "surroundings_c": self.surroundings_c,
            "acoustic_source": None if source is None else source.to_json(),
            "defect_class": self.defect_class,
            "severity": self.severity,
            "object_id": self.object_id,
            "measurements": {k: float(v) for k, v in self.measurements.items()},
        }

    @staticmethod
    def from_json(d: Mapping[str, Any]) -> Finding:
        """A finding read back from findings.json (``to_json``'s inverse; point_indices are
        not stored there). A record written before findings had ``kind`` and ``object_id``
        reads the same as a new one (:func:`finding_kind`, :func:`finding_object_id`: the
        object id moves out of ``measurements``)."""
        try:
            modalities = tuple(d["modalities"])
            stats = []
            for m in modalities:
                frame = d["peak_frame"].get(m)
                source = None
                if m == "acoustic" and d.get("acoustic_source") is not None:
                    source = AcousticSourceEstimate.from_json(d["acoustic_source"])
                stats.append(
                    ModalityStats(
                        modality=m,
                        peak=float(d["peak"][m]),
                        mean=float(d["mean"][m]),
                        location_m=_xyz(d["location"][m]),
                        peak_position_m=_xyz(d["peak_position"][m]),
                        peak_frame=None if frame is None else int(frame),
                        points=int(d["points"][m]),
                        views=int(d["views"][m]),
                        frames=tuple(int(f) for f in d["frames"][m]),
                        source=source,
                    )
                )
            measurements = {str(k): float(v) for k, v in (d.get("measurements") or {}).items()}
            object_id = finding_object_id(d)
            if d.get("object_id") is None:
                measurements.pop("object_id", None)  # compatibility: it sat there before
            return Finding(
                id=int(d["id"]),
                kind=finding_kind(d),
                level=d["level"],
                modalities=modalities,
                center_m=_xyz(d["center"]),
                extent=OrientedBox.from_json(d["extent"]),
                stats=tuple(stats),
                area_m2=float(d["area_m2"]),
                area_method=str(d["area_method"]),
                point_count=int(d["point_count"]),
                low_confidence=bool(d["low_confidence"]),
                confidence_notes=tuple(d.get("confidence_notes", ())),
                contrast_c=None if d.get("contrast_c") is None else float(d["contrast_c"]),
                surroundings_c=(
                    None if d.get("surroundings_c") is None else float(d["surroundings_c"])
                ),
                defect_class=d.get("defect_class"),
                severity=d.get("severity"),
                object_id=object_id,
                measurements=measurements,
            )
        except (KeyError, TypeError, ValueError, OverflowError) as err:
            msg = (
                f"finding {d.get('id', '?')}: malformed record ({type(err).__name__}: {err}); "
                "see docs/findings.md for the format"
            )
            raise InputError(msg) from err


@dataclass(frozen=True, eq=False)
class Findings:
    """The findings of one map and the map's per-point ``finding_id``.

    findings: ids 1..K in order (what ``finding_id`` refers to).
    finding_id: (N,) int32 per map point, the id of the finding holding it, 0 = none (map.ply's
        field).
    """

    findings: tuple[Finding, ...]
    finding_id: Int32Array

    def __post_init__(self) -> None:
        fid = np.asarray(self.finding_id)
        if fid.ndim != 1 or not np.issubdtype(fid.dtype, np.integer):
            msg = f"finding_id must be an (N,) integer array, got {fid.dtype} {fid.shape}"
            raise InputError(msg)
        object.__setattr__(self, "finding_id", fid.astype(np.int32, copy=False))
        object.__setattr__(self, "findings", tuple(self.findings))
        ids = [f.id for f in self.findings]
        if ids != list(range(1, len(ids) + 1)):
            msg = f"finding ids must be 1..{len(ids)} in order, got {ids}"
            raise InputError(msg)

    @staticmethod
    def empty(n_points: int) -> Findings:
        """No findings on a map of ``n_points`` points."""
        return Findings((), np.zeros(int(n_points), dtype=np.int32))

    def __len__(self) -> int:
        return len(self.findings)

    def __iter__(self) -> Iterator[Finding]:
        return iter(self.findings)

    def extend(
        self,
        new: Sequence[Finding],
        point_indices: Sequence[ArrayLike] | None = None,
    ) -> Findings:
        """These findings and ``new`` after them: the new ones renumbered K+1, K+2, ... in
        their order, and each one's id written into (a copy of) ``finding_id`` at its points,
        ``point_indices[k]`` (indices into the map; default: the finding's own point_indices,
        which a given one replaces). Where points of findings overlap, the later one's id wins.
        """
        if point_indices is not None and len(point_indices) != len(new):
            msg = f"{len(point_indices)} point index arrays for {len(new)} findings"
            raise InputError(msg)
        n = self.finding_id.shape[0]
        finding_id = self.finding_id.copy()
        added: list[Finding] = []
        for k, f in enumerate(new):
            fid = len(self.findings) + k + 1
            if point_indices is None:
                f = replace(f, id=fid)
            else:
                given = np.asarray(point_indices[k], dtype=np.int64).reshape(-1)
                f = replace(f, id=fid, point_indices=tuple(int(i) for i in given))
            idx = np.asarray(f.point_indices, dtype=np.int64)
            if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= n):
                msg = (
                    f"finding {fid} has point indices outside the map of {n} points; pass the "
                    "map it was found on"
                )
                raise InputError(msg)
            finding_id[idx] = fid
            added.append(f)
        return Findings((*self.findings, *added), finding_id)


# --------------------------------------------------------------------------------------------
# kernels


def pca_box(points: ArrayLike) -> OrientedBox:
    """The PCA box of (K, 3) points: axes the covariance's eigenvectors (largest variance
    first, right-handed), sides the points' full range along each axis, centred on that range.
    """
    p = as_points(points)
    if p.shape[0] == 0:
        msg = "a box needs at least one point"
        raise InputError(msg)
    mean = p.mean(axis=0)
    q = p - mean
    cov = np.einsum("ki,kj->ij", q, q) / max(p.shape[0], 1)
    _, vec = np.linalg.eigh(cov)
    axes = vec[:, ::-1].T.copy()  # rows, largest first
    axes[2] = np.cross(axes[0], axes[1])
    for k in range(3):  # a sign convention: the largest component positive
        if axes[k][int(np.argmax(np.abs(axes[k])))] < 0:
            axes[k] = -axes[k]
    axes[2] = np.cross(axes[0], axes[1])
    coords = np.einsum("kj,ij->ki", q, axes)
    lo, hi = coords.min(axis=0), coords.max(axis=0)
    center = mean + np.einsum("i,ij->j", 0.5 * (lo + hi), axes)
    a0, a1, a2 = (_xyz(a) for a in axes)
    return OrientedBox(_xyz(center), (a0, a1, a2), _xyz(hi - lo))


__all__ = [
    "FINDING_KINDS",
    "MODALITIES",
    "UNITS",
    "AcousticSourceEstimate",
    "Finding",
    "FindingKind",
    "Findings",
    "Level",
    "Modality",
    "ModalityStats",
    "OrientedBox",
    "finding_kind",
    "finding_object_id",
    "pca_box",
]
