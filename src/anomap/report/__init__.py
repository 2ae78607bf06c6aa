"""report.html of an inspection: overview renders of the fused map, the findings table with the
frame that saw each finding's peak, the reflections set aside (docs/architecture.md).

:func:`build_report` is what ``anomap inspect`` calls; :mod:`.render` (orthographic splats),
:mod:`.thumbnails` (finding outlines on their frames) and :mod:`.html` (the self-contained page's
context, rendered from ``templates/`` by :mod:`.templating`) are its parts.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from anomap.core.records import ImageRecord
from anomap.core.transforms import invert_T
from anomap.io.atomic import atomic_write_text
from anomap.labeling import image_values
from anomap.report.html import ReportImage, ReportInput, render_html
from anomap.report.render import Marker, View, encode_png, render_view
from anomap.report.thumbnails import finding_thumbnail

__all__ = ["ReportImage", "ReportInput", "build_report", "overview_images", "render_html"]

#: Colour-map ranges of the thumbnails: °C and dB.
_RANGES = {"thermal": (15.0, 80.0), "acoustic": (20.0, 75.0)}
#: Units on the thumbnails (OpenCV's fonts have no degree sign).
_UNIT = {"thermal": "C", "acoustic": "dB"}


def overview_images(
    points: ArrayLike,
    fields: Mapping[str, Any],
    findings: Sequence[Mapping[str, Any]],
    *,
    path_m: ArrayLike | None = None,
    width_px: int = 960,
) -> list[ReportImage]:
    """Top and side renders of the fused map, alarms highlighted, findings marked by id."""
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    rgb = np.asarray(fields.get("rgb", np.zeros((n, 3), np.uint8)), dtype=np.uint8)
    flags = [np.asarray(fields[k]) > 0 for k in ("thermal_alarm", "acoustic_alarm") if k in fields]
    highlight = np.logical_or.reduce(flags) if flags else np.zeros(n, bool)
    seen = np.zeros(n, bool)
    for k in ("temperature_c", "spl_db"):
        if k in fields:
            seen |= np.isfinite(np.asarray(fields[k], dtype=np.float64))
    markers = tuple(
        Marker(
            tuple(float(x) for x in f["center"]),  # type: ignore[arg-type]
            f"{f['id']}",
            (255, 255, 0) if f.get("level") == "alarm" else (255, 170, 0),
        )
        for f in findings
    )
    out = []
    views: tuple[tuple[View, str], ...] = (
        ("top", "Top view (x right, y up)"),
        ("side", "Side view from -y"),
    )
    for view, caption in views:
        r = render_view(
            p,
            rgb,
            view=view,
            highlight=highlight,
            seen=seen,
            markers=markers,
            path_m=path_m if view == "top" else None,
            width_px=width_px,
        )
        out.append(ReportImage(encode_png(r.image), caption))
    return out


def _frames_needed(findings: Sequence[Any]) -> dict[str, set[int]]:
    need: dict[str, set[int]] = {"thermal": set(), "acoustic": set()}
    for f in findings:
        for s in f.stats:
            if s.peak_frame is not None and s.peak_frame >= 0:
                need[s.modality].add(int(s.peak_frame))
    return need


def _images_at(recording: Any, labels: Any, wanted: set[int]) -> Iterator[tuple[int, Any]]:
    """(frame index, physical values) of the wanted frames, from one pass over the topic."""
    if not wanted:
        return
    by_stamp = {fr.record_stamp_ns: fr.index for fr in labels.frames if fr.index in wanted}
    for message in recording.messages([labels.sensor.topic]):
        image = message.record
        index = by_stamp.get(getattr(image, "stamp_ns", None))
        if index is not None and isinstance(image, ImageRecord):
            values = image_values(image, kind=labels.modality, units=labels.units or None)
            yield index, np.asarray(values, dtype=np.float64)


def build_report(
    path: Path,
    *,
    recording: Any,
    points: ArrayLike,
    fused: Any,
    trajectory: Any,
    labels: Mapping[str, Any],
    config: Any,
    summary: Sequence[tuple[str, str]] = (),
    title: str = "anomap inspection",
    extra_thumbnails: Mapping[int, Sequence[ReportImage]] | None = None,
    sections: Sequence[tuple[str, Sequence[tuple[str, str]]]] = (),
    dropped_frames: Sequence[Mapping[str, Any]] = (),
) -> Path:
    """Write report.html at ``path`` (atomically); returns the path. extra_thumbnails: more
    images per finding id (the before/after captures of a change finding); sections: more
    (heading, rows) after the findings (ReportInput.sections); dropped_frames: the images left
    out as unusable (``DroppedFrames.to_json()``)."""
    p = np.asarray(points, dtype=np.float64)
    doc = fused.to_json()
    path_m = np.asarray(trajectory.T_ref_body)[:, :3, 3] if len(trajectory) else None
    t0_ns = int(trajectory.stamps_ns[0]) if len(trajectory) else 0
    overview = overview_images(
        p, fused.fields, doc["findings"], path_m=path_m, width_px=config.render_width_px
    )
    thumbs: dict[int, list[ReportImage]] = {}
    if config.thumbnails:
        need = _frames_needed(fused.findings)
        for modality, wanted in need.items():
            lab = labels.get(modality)
            if lab is None:
                continue
            images = dict(_images_at(recording, lab, wanted))
            frames = {fr.index: fr for fr in lab.frames}
            for f in fused.findings:
                s = f.stat(modality)
                if s is None or s.peak_frame not in images:
                    continue
                fr = frames[s.peak_frame]
                values = images[s.peak_frame]
                camera = lab.sensor.camera
                if (values.shape[1], values.shape[0]) != (camera.width, camera.height):
                    camera = camera.scaled(values.shape[1] / camera.width)
                img = finding_thumbnail(
                    values,
                    camera,
                    invert_T(fr.T_map_cam),
                    p[list(f.point_indices)],
                    box_corners_map=f.extent.corners(),
                    value_range=_RANGES[modality],
                    modality=modality,
                    label=f"#{f.id} {modality} {s.peak:.1f} {_UNIT[modality]}",
                    width_px=config.thumbnail_width_px,
                )
                t = (fr.stamp_ns - t0_ns) / 1e9
                caption = f"{modality} frame {fr.index} ({t:.1f} s into the run)"
                thumbs.setdefault(f.id, []).append(ReportImage(encode_png(img), caption))
    for fid, extra in (extra_thumbnails or {}).items():
        thumbs.setdefault(fid, []).extend(extra)
    text = render_html(
        ReportInput(
            title=title,
            findings=doc,
            overview=overview,
            thumbnails=thumbs,
            summary=summary,
            sections=sections,
            dropped_frames=dropped_frames,
        )
    )
    atomic_write_text(path, text)
    return path
