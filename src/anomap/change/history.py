"""A site's history over many inspections (``anomap history``; docs/change-in-inspect.md).

Each ``anomap inspect`` output folder says when its recording was made (``inspection.json``)
and, when it was compared with baselines, how much each object differs from them
(``changes.json``: the percentile distance D of STF-Inspector Eq. 8, the relative ΔT of Fig. 9, the
model's probability). :func:`build_history` orders the inspections by recording start and
follows every object through them, which is the history-aware view the seed argues for
(Sec. 4: faults develop; one comparison is a snapshot):

- objects of capture recordings by their object id (the ids of one labeller, e.g. the
  simulator's truth masks, are the same in every inspection);
- the other findings (thermal/acoustic alarms, measured defects) by position: a finding joins
  the track whose last centre is within ``tolerance_m`` (:func:`match_by_position`).

Reading the folders, rendering history.html and writing history.json / history.html is the
job's (:mod:`anomap.jobs.history`); this module holds the records, kernels and the page's data.

    history = build_history([inspection1, inspection2, inspection3], tolerance_m=0.25)
    history_json(history); history_page(history)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.findings import finding_kind, finding_object_id

FloatArray = NDArray[np.float64]

#: Defect classes of change findings (the findings of anomap.change.against_baselines). A
#: finding's ``kind`` (``change``) says whether it is one; this is the list of their classes.
CHANGE_CLASSES = ("deformation", "leakage", "foreign_object")
HISTORY_SCHEMA_VERSION = 1


@dataclass(frozen=True, slots=True)
class Inspection:
    """One inspect output: its folder, recording start (ns, sensor time), its findings
    (findings.json records) and compared objects (changes.json records; empty without
    baselines)."""

    out_dir: Path
    start_ns: int
    ran_utc: str
    recording: str
    findings: tuple[dict[str, Any], ...]
    objects: tuple[dict[str, Any], ...]
    compared: bool


@dataclass(frozen=True, slots=True)
class TrendPoint:
    """An object or finding in one inspection. displacement_mm: D (Eq. 8, mean over
    baselines); delta_t_c: relative ΔT (°C); probability: the change model's (NaN: rules or
    none); displacement_corrected_mm: D less what sampling alone gives (what the rule
    decides on); value: a map finding's peak (thermal °C, else acoustic dB; NaN for defects);
    classes: what it was reported as there; level: its finding's level, or ``""``."""

    displacement_mm: float = math.nan
    displacement_corrected_mm: float = math.nan
    delta_t_c: float = math.nan
    probability: float = math.nan
    value: float = math.nan
    classes: tuple[str, ...] = ()
    level: str = ""


@dataclass(frozen=True, slots=True)
class Track:
    """One object (``kind`` "object", key its id) or one place of map findings (``kind``
    "finding", key its first centre) through the inspections: ``points[k]`` in inspection k,
    None where not seen."""

    key: str
    kind: str
    label: str
    name: str
    center_m: tuple[float, float, float]
    points: tuple[TrendPoint | None, ...]

    @property
    def flagged(self) -> bool:
        """Reported (a change class or a finding) in at least one inspection."""
        return any(p is not None and (p.classes or p.level) for p in self.points)


@dataclass(frozen=True, slots=True)
class History:
    inspections: tuple[Inspection, ...]
    tracks: tuple[Track, ...]
    tolerance_m: float


# --- kernels ------------------------------------------------------------------------------------


def match_by_position(
    centers: Sequence[ArrayLike], *, tolerance_m: float
) -> list[NDArray[np.int64]]:
    """Tracks of places through a sequence: ``centers[k]`` (N_k, 3) float64 positions (m) in
    inspection k. Returns, per inspection, (N_k,) int64 track ids: a position joins the
    nearest track whose last position lies within ``tolerance_m`` and that it has not joined
    yet in this inspection (nearest pairs first), else starts a new track."""
    from scipy.spatial.distance import cdist

    last: list[FloatArray] = []
    out: list[NDArray[np.int64]] = []
    for c in centers:
        p = np.asarray(c, dtype=np.float64).reshape(-1, 3)
        ids = np.full(p.shape[0], -1, dtype=np.int64)
        if last and p.shape[0]:
            d = cdist(p, np.stack(last))
            for flat in np.argsort(d, axis=None):
                i, t = np.unravel_index(flat, d.shape)
                if d[i, t] > tolerance_m:
                    break
                if ids[i] < 0 and t not in ids:
                    ids[i] = t
        for i in range(p.shape[0]):
            if ids[i] < 0:
                ids[i] = len(last)
                last.append(p[i])
            else:
                last[int(ids[i])] = p[i]
        out.append(ids)
    return out


def _f(v: Any) -> float:
    return math.nan if v is None else float(v)


# --- orchestration ------------------------------------------------------------------------------


def build_history(inspections: Sequence[Inspection], *, tolerance_m: float = 0.25) -> History:
    """The history of ``inspections`` (module docstring), ordered by recording start.
    tolerance_m: how far a map finding may lie from its place's last position."""
    insp = sorted(inspections, key=lambda i: (i.start_ns, i.ran_utc))
    n = len(insp)
    # objects of capture recordings, by id
    by_id: dict[int, list[TrendPoint | None]] = {}
    meta: dict[int, dict[str, Any]] = {}
    for k, ins in enumerate(insp):
        flagged = {
            oid: f
            for f in ins.findings
            if finding_kind(f) == "change" and (oid := finding_object_id(f)) is not None
        }
        for o in ins.objects:
            j = int(o["object_id"])
            f = flagged.get(j)
            p = (f or {}).get("measurements", {}).get("probability")
            point = TrendPoint(
                displacement_mm=_f(o.get("displacement_mm")),
                displacement_corrected_mm=_f(o.get("displacement_corrected_mm")),
                delta_t_c=_f(o.get("delta_t_c")),
                probability=_f(p),
                classes=tuple(o.get("classes") or ()),
                level=str(f["level"]) if f else "",
            )
            by_id.setdefault(j, [None] * n)[k] = point
            meta.setdefault(j, o)
    tracks = [
        Track(
            key=str(j),
            kind="object",
            label=str(meta[j].get("label", "")),
            name=str(meta[j].get("name", "")),
            center_m=tuple(float(x) for x in meta[j].get("center", (0, 0, 0)))[:3],  # type: ignore[arg-type]
            points=tuple(pts),
        )
        for j, pts in sorted(by_id.items())
    ]
    # the other findings, by position
    others = [[f for f in ins.findings if finding_kind(f) != "change"] for ins in insp]
    ids = match_by_position(
        [np.array([f["center"] for f in fs], dtype=np.float64).reshape(-1, 3) for fs in others],
        tolerance_m=tolerance_m,
    )
    places: dict[int, list[TrendPoint | None]] = {}
    first: dict[int, dict[str, Any]] = {}
    for k, (fs, tid) in enumerate(zip(others, ids, strict=True)):
        for f, t in zip(fs, tid.tolist(), strict=True):
            peak = f.get("peak") or {}
            value = peak.get("thermal", peak.get("acoustic"))
            cls = f.get("defect_class") or "+".join(f.get("modalities", []))
            places.setdefault(t, [None] * n)[k] = TrendPoint(
                value=_f(value), classes=(str(cls),), level=str(f.get("level", ""))
            )
            first.setdefault(t, f)
    for t, pts in sorted(places.items()):
        f = first[t]
        c = tuple(float(x) for x in f["center"])
        tracks.append(
            Track(
                key="({:.2f}, {:.2f}, {:.2f})".format(*c),
                kind="finding",
                label=str(f.get("defect_class") or "+".join(f.get("modalities", []))),
                name="",
                center_m=c,  # type: ignore[arg-type]
                points=tuple(pts),
            )
        )
    return History(tuple(insp), tuple(tracks), float(tolerance_m))


def history_json(history: History) -> dict[str, Any]:
    """history.json (docs/change-in-inspect.md): the inspections in order and every track's
    values per inspection (null: not seen or not measured)."""

    def num(v: float) -> float | None:
        return None if not math.isfinite(v) else round(float(v), 6)

    return {
        "schema_version": HISTORY_SCHEMA_VERSION,
        "tolerance_m": history.tolerance_m,
        "inspections": [
            {
                "out_dir": str(i.out_dir),
                "recording": i.recording,
                "recording_start_ns": i.start_ns,
                "ran_utc": i.ran_utc,
                "compared": i.compared,
            }
            for i in history.inspections
        ],
        "tracks": [
            {
                "key": t.key,
                "kind": t.kind,
                "label": t.label,
                "name": t.name,
                "center": list(t.center_m),
                "flagged": t.flagged,
                "trend": [
                    None
                    if p is None
                    else {
                        "displacement_mm": num(p.displacement_mm),
                        "displacement_corrected_mm": num(p.displacement_corrected_mm),
                        "delta_t_c": num(p.delta_t_c),
                        "probability": num(p.probability),
                        "value": num(p.value),
                        "classes": list(p.classes),
                        "level": p.level,
                    }
                    for p in t.points
                ],
            }
            for t in history.tracks
        ],
    }


def shown_tracks(history: History, *, all_tracks: bool = False) -> list[Track]:
    """The tracks a table shows: those reported at least once (all with ``all_tracks``)."""
    return [t for t in history.tracks if all_tracks or t.flagged]


def _series(track: Track) -> list[tuple[str, str, list[float]]]:
    """(name, unit, values per inspection) of what a track measures."""
    pts = track.points
    if track.kind == "object":
        out = [
            ("D", "mm", [math.nan if p is None else p.displacement_mm for p in pts]),
            ("ΔT", "°C", [math.nan if p is None else p.delta_t_c for p in pts]),
        ]
        prob = [math.nan if p is None else p.probability for p in pts]
        if any(math.isfinite(v) for v in prob):
            out.append(("p", "", prob))
        return out
    unit = "°C" if "thermal" in track.label else "dB" if "acoustic" in track.label else ""
    return [("peak", unit, [math.nan if p is None else p.value for p in pts])]


@dataclass(frozen=True, slots=True)
class Sparkline:
    """A sparkline as templates/partials/sparkline.svg.j2 draws it: size (px), one "x,y x,y"
    point list per run of finite values, a dot per finite value (coordinates formatted)."""

    width: int
    height: int
    polylines: list[str]
    dots: list[tuple[str, str]]


def sparkline(values: Sequence[float], *, width: int = 120, height: int = 28) -> Sparkline | None:
    """A polyline of ``values`` (NaN: a gap), scaled to its own range; None when no value is
    finite."""
    v = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(v)
    if not ok.any():
        return None
    lo, hi = float(v[ok].min()), float(v[ok].max())
    span = hi - lo if hi > lo else 1.0
    n = max(len(v) - 1, 1)
    xs = [2 + (width - 4) * k / n for k in range(len(v))]
    ys = [height - 2 - (height - 4) * (x - lo) / span if math.isfinite(x) else math.nan for x in v]
    parts, run = [], []
    for x, y in zip(xs, ys, strict=True):
        if math.isfinite(y):
            run.append(f"{x:.1f},{y:.1f}")
        elif run:
            parts.append(run)
            run = []
    if run:
        parts.append(run)
    dots = [(f"{x:.1f}", f"{y:.1f}") for x, y in zip(xs, ys, strict=True) if math.isfinite(y)]
    return Sparkline(width, height, [" ".join(r) for r in parts], dots)


def _cell(p: TrendPoint | None, name: str, value: float, *, first: bool) -> str:
    """One value; D with its sampling-corrected value in brackets; the first measure of a
    track also says what the track was reported as there."""
    if p is None:
        return "-"
    if not math.isfinite(value):
        text = "n/a"
    elif name == "p":
        text = f"{value:.2f}"
    elif name == "ΔT":
        text = f"{value:+.2f}"
    else:
        text = f"{value:.1f}"
        if name == "D" and math.isfinite(p.displacement_corrected_mm):
            text += f" ({p.displacement_corrected_mm:.1f})"
    flag = f" [{','.join(p.classes)}]" if p.classes and first else ""
    return f"{text}{flag}"


def history_rows(history: History, *, all_tracks: bool = False) -> list[list[str]]:
    """The table: per shown track and measure, [object, measure, value per inspection...]."""
    rows = []
    for t in shown_tracks(history, all_tracks=all_tracks):
        who = (
            f"{t.kind} {t.key}"
            + (f" {t.name}" if t.name else "")
            + (f" ({t.label})" if t.label else "")
        )
        for s, (name, unit, values) in enumerate(_series(t)):
            cells = [_cell(p, name, v, first=s == 0) for p, v in zip(t.points, values, strict=True)]
            rows.append([who, f"{name} {unit}".strip(), *cells])
            who = ""
    return rows


def history_page(history: History, *, all_tracks: bool = False) -> dict[str, Any]:
    """What templates/history.html.j2 shows (``anomap.jobs.history.history_html`` renders it):
    the inspections, then each shown track's values per inspection with a :class:`Sparkline`
    (or None) per measure."""
    tracks = []
    for t in shown_tracks(history, all_tracks=all_tracks):
        label = f"{t.kind} {t.key}" + (f" {t.name}" if t.name else "")
        label += f" ({t.label})" if t.label else ""
        series = [
            {
                "measure": f"{name} {unit}".strip(),
                "cells": [
                    _cell(p, name, v, first=s == 0) for p, v in zip(t.points, values, strict=True)
                ],
                "sparkline": sparkline(values),
            }
            for s, (name, unit, values) in enumerate(_series(t))
        ]
        tracks.append({"label": label, "series": series})
    inspections = [
        {
            "name": i.out_dir.name,
            "path": str(i.out_dir),
            "recording": i.recording,
            "start_ns": i.start_ns,
            "compared": i.compared,
        }
        for i in history.inspections
    ]
    return {
        "inspections": inspections,
        "tolerance_m": f"{history.tolerance_m:.2f}",
        "tracks": tracks,
    }


#: Moved to anomap.jobs.history (they read and write files, or render the page); these names
#: go next release.
_MOVED = ("history_html", "load_inspection", "site_history", "sparkline_svg", "write_history")


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        from anomap.jobs import history as job

        return getattr(job, name)
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)
