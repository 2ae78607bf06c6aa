"""report.html: what an inspector reads first, one self-contained file.

Site overview renders of the fused map, then the findings table (level, modalities, peak values,
where, how big, how confident, a thumbnail of the frame that saw the peak), then the acoustic
reflections that were *not* reported as findings, then what ran. Every image is embedded as a
base64 PNG and the style sheet is inline, so the file opens anywhere, offline.

This module turns the findings document into plain, already-formatted context; the markup is
the templates' (``templates/report.html.j2``, rendered by :mod:`anomap.report.templating`).
"""

from __future__ import annotations

import base64
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from anomap.report.templating import render


@dataclass(frozen=True)
class ReportImage:
    """A PNG to embed, with its caption."""

    png: bytes
    caption: str


@dataclass(frozen=True)
class ReportInput:
    """Everything report.html shows.

    findings: the findings.json document (``FusionResult.to_json()``); overview: the map renders;
    thumbnails: finding id -> its images; summary: (label, value) rows about the run.
    """

    title: str
    findings: Mapping[str, Any]
    overview: Sequence[ReportImage] = ()
    thumbnails: Mapping[int, Sequence[ReportImage]] = field(default_factory=dict)
    summary: Sequence[tuple[str, str]] = ()
    sections: Sequence[tuple[str, Sequence[tuple[str, str]]]] = ()
    """Further (heading, (label, value) rows) sections after the findings: the change
    against the baselines and the site's change map."""
    dropped_frames: Sequence[Mapping[str, Any]] = ()
    """Images left out as unusable, ``{"topic", "reason", "frames", "of"}`` per topic and
    reason (``anomap.io.frame_check.DroppedFrames.to_json()``); no section when empty."""


@dataclass(frozen=True)
class _Figure:
    """An image as the templates embed it: its data URI and caption."""

    src: str
    caption: str


@dataclass(frozen=True)
class _FindingRow:
    """A finding as the findings table shows it (templates/partials/findings.html.j2)."""

    css: str
    id: str
    level: str
    modalities: str
    peak: list[str]
    center: str
    size: str
    area_m2: str
    confidence: str
    thumbs: list[_Figure]


def _figure(image: ReportImage) -> _Figure:
    data = base64.b64encode(image.png).decode("ascii")
    return _Figure(f"data:image/png;base64,{data}", image.caption)


def _xyz(v: Any) -> str:
    if v is None:
        return "-"
    return "(" + ", ".join(f"{float(x):.2f}" for x in v) + ")"


def _values(f: Mapping[str, Any]) -> list[str]:
    parts = []
    for m in f.get("modalities", []):
        unit = "°C" if m == "thermal" else "dB"
        peak = f.get("peak", {}).get(m)
        if peak is not None:
            parts.append(f"{m} {float(peak):.1f} {unit}")
    if f.get("contrast_c") is not None:
        parts.append(f"+{float(f['contrast_c']):.1f} °C over surroundings")
    if f.get("defect_class"):
        # a measured defect (Charron et al. Tables 5-6): its class, severity and measures
        parts.append(f"{f['defect_class']}" + (f" ({f['severity']})" if f.get("severity") else ""))
        m = f.get("measurements") or {}
        for key, label, unit, scale in _MEASURES:
            if m.get(key) is not None:
                parts.append(f"{label} {float(m[key]) * scale:.{2 if scale == 1 else 0}f} {unit}")
    return parts


#: (measurement key, label, unit, factor from SI) shown for a defect finding.
_MEASURES = (
    ("area_m2", "area", "m²", 1.0),
    ("box_length_m", "length", "mm", 1000.0),
    ("box_width_m", "width", "mm", 1000.0),
    ("length_m", "crack length", "mm", 1000.0),
    ("depth_m", "depth", "mm", 1000.0),
    ("volume_m3", "volume", "cm³", 1.0e6),
    # a change against the baselines (STF-Inspector): percentile distance D, relative ΔT
    ("displacement_mm", "displacement D", "mm", 1.0),
    ("delta_t_c", "relative ΔT", "°C", 1.0),
    ("probability", "probability", "", 1.0),
)


def _finding_row(f: Mapping[str, Any], thumbs: Sequence[ReportImage]) -> _FindingRow:
    level = str(f.get("level", ""))
    low = bool(f.get("low_confidence"))
    notes = "; ".join(str(n) for n in f.get("confidence_notes", []))
    confidence = "low" + (f": {notes}" if notes else "") if low else "confident"
    views = ", ".join(f"{m} {v}" for m, v in f.get("views", {}).items())
    return _FindingRow(
        css=f"{level}{' low' if low else ''}",
        id=str(f.get("id")),
        level=level,
        modalities=", ".join(f.get("modalities", [])) or str(f.get("defect_class") or ""),
        peak=_values(f),
        center=_xyz(f.get("center")),
        size=_xyz(f.get("extent", {}).get("size_m")),
        area_m2=f"{float(f.get('area_m2', 0.0)):.3f}",
        confidence=f"{confidence}; {f.get('point_count', 0)} points; views {views}",
        thumbs=[_figure(t) for t in thumbs],
    )


def _reflection_row(r: Mapping[str, Any]) -> list[str]:
    return [
        str(r.get("id", "-")),
        _xyz(r.get("position")),
        _xyz(r.get("mirrored_position")),
        "-" if r.get("finding_id") is None else f"finding {r['finding_id']}",
        f"{float(r.get('peak_db', float('nan'))):.1f} dB",
        str(r.get("points_removed", 0)),
    ]


def render_html(report: ReportInput) -> str:
    """The report as one HTML document (module docstring)."""
    doc = report.findings
    findings = list(doc.get("findings", []))
    reflections = list(doc.get("reflections", []))
    levels = doc.get("alarm_levels", {})
    return render(
        "report.html.j2",
        title=report.title,
        n_alarms=sum(f.get("level") == "alarm" for f in findings),
        n_warnings=sum(f.get("level") == "warning" for f in findings),
        n_reflections=len(reflections),
        thermal_level=str(levels.get("thermal_c", "-")),
        acoustic_level=str(levels.get("acoustic_db", "-")),
        overview=[_figure(i) for i in report.overview],
        findings=[
            _finding_row(f, report.thumbnails.get(int(f.get("id", 0)), ())) for f in findings
        ],
        dropped_frames=[
            [str(d["topic"]), str(d["reason"]), str(int(d["frames"])), str(int(d["of"]))]
            for d in report.dropped_frames
        ],
        sections=[(h, [(str(k), str(v)) for k, v in rows]) for h, rows in report.sections],
        reflections=[_reflection_row(r) for r in reflections],
        summary=[(str(k), str(v)) for k, v in report.summary],
    )
