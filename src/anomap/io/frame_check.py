"""Every image of a stream checked as it arrives: the per-frame form of the checks
:mod:`anomap.rig.resolution` makes on a sensor's first image.

A recording can go wrong after its first frame: a driver hiccup puts NaN into one acoustic
image, a camera restarts at another resolution, a topic switches encoding. Such a frame is
dropped (it would put NaN or a misprojected image onto the map) and counted per topic and
reason in :class:`DroppedFrames`; a stream whose frames are mostly bad stops the run instead,
because what is left of it would not be an inspection of that sensor.

    spec = FrameSpec.of("acoustic", units="db", camera=sensor.camera)
    reason = frame_problem(image, spec)      # None, or "NaN/inf pixels", ...
    if reason is not None:
        dropped.drop(topic, reason)

LiDAR sweeps are not checked here: NaN points are "no return" (the drivers' convention) and
are dropped silently by the readers.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from anomap.core.records import ImageRecord
from anomap.errors import DataQualityWarning, InputError
from anomap.rig.model import ENCODINGS_BY_UNITS


@dataclass(frozen=True, slots=True)
class FrameSpec:
    """What every image of one camera must be.

    encodings: the encodings its units arrive in (None: not checked).
    size: (width, height) of its camera model (None: not checked).
    nan_is_no_return: NaN pixels mean "no return" (depth images, REP 117) and are kept; inf
        never is a measurement.
    """

    encodings: tuple[str, ...] | None
    size: tuple[int, int] | None
    nan_is_no_return: bool = False

    @classmethod
    def of(
        cls,
        kind: str,
        *,
        units: str | None = None,
        camera: Any = None,
        encoding: str | None = None,
    ) -> FrameSpec:
        """The spec of a ``kind`` camera in ``units`` with the ``camera`` model (``width``,
        ``height``); without units (rgb) the stream keeps the ``encoding`` of its first
        image."""
        if units is not None:
            encodings: tuple[str, ...] | None = ENCODINGS_BY_UNITS.get(units)
        else:
            encodings = (encoding,) if encoding is not None else None
        size = (int(camera.width), int(camera.height)) if camera is not None else None
        return cls(encodings, size, nan_is_no_return=kind == "depth")


def frame_problem(image: ImageRecord, spec: FrameSpec) -> str | None:
    """Why ``image`` cannot be used, or None. The reason is short and the same for every frame
    with the same fault (so that frames can be counted by it)."""
    if spec.encodings is not None and image.encoding not in spec.encodings:
        return f"encoding {image.encoding}, not {' or '.join(spec.encodings)}"
    if spec.size is not None and (image.width, image.height) != spec.size:
        w, h = spec.size
        return f"{image.width}x{image.height} pixels, not the camera's {w}x{h}"
    pixels = image.pixels
    if pixels.dtype.kind == "f":
        if spec.nan_is_no_return:
            if bool(np.isinf(pixels).any()):
                return "inf pixels"
        elif not bool(np.isfinite(pixels).all()):
            return "NaN/inf pixels"
    return None


@dataclass(slots=True)
class DroppedFrames:
    """Frames left out of image streams: per (topic, reason) how many, and per topic how many
    were read."""

    counts: dict[tuple[str, str], int] = field(default_factory=dict)
    read: dict[str, int] = field(default_factory=dict)

    def seen(self, topic: str) -> None:
        """One more frame of ``topic`` was read (used or not)."""
        self.read[topic] = self.read.get(topic, 0) + 1

    def drop(self, topic: str, reason: str) -> None:
        """One frame of ``topic`` was dropped for ``reason``."""
        self.counts[(topic, reason)] = self.counts.get((topic, reason), 0) + 1

    def dropped(self, topic: str | None = None) -> int:
        """Frames dropped, of ``topic`` or of all topics."""
        return sum(n for (t, _), n in self.counts.items() if topic is None or t == topic)

    def topics(self) -> list[str]:
        """Topics that lost frames, in name order."""
        return sorted({t for t, _ in self.counts})

    def commonest(self, topic: str) -> tuple[str, int]:
        """The reason most frames of ``topic`` were dropped for, and how many."""
        reasons = [(n, r) for (t, r), n in self.counts.items() if t == topic]
        n, reason = min(reasons, key=lambda nr: (-nr[0], nr[1]))
        return reason, n

    def merged(self, other: DroppedFrames) -> DroppedFrames:
        """Both counts in one. A topic that two stages stream (a camera that is labelled and
        segmented) drops the same frames in each, so the larger count of each is kept."""
        counts = dict(self.counts)
        for key, n in other.counts.items():
            counts[key] = max(counts.get(key, 0), n)
        read = dict(self.read)
        for topic, n in other.read.items():
            read[topic] = max(read.get(topic, 0), n)
        return DroppedFrames(counts, read)

    def to_json(self) -> list[dict[str, Any]]:
        """``[{"topic", "reason", "frames", "of"}]`` (``of``: the frames of the topic read), by
        topic and then by count."""
        rows = sorted(self.counts.items(), key=lambda kv: (kv[0][0], -kv[1], kv[0][1]))
        return [
            {"topic": t, "reason": r, "frames": n, "of": self.read.get(t, n)} for (t, r), n in rows
        ]

    def check(self, topic: str, max_fraction: float, *, total: int | None = None) -> None:
        """Raise InputError when more than ``max_fraction`` of the topic's frames are dropped:
        of ``total`` (its index count, to stop early) or, without it, of those read."""
        n = self.dropped(topic)
        of = total if total is not None else self.read.get(topic, 0)
        if n == 0 or of <= 0 or n <= max_fraction * of:
            return
        reason, k = self.commonest(topic)
        msg = (
            f"{n} of {of} frames of {topic} are unusable (commonest: {reason}, {k} frames), "
            f"more than {max_fraction:.0%}; check the driver and the rig (anomap info "
            "RECORDING --rig), or raise max_dropped_fraction in the config"
        )
        raise InputError(msg)

    def warn(self, topic: str, sensor: str) -> None:
        """One DataQualityWarning for all the frames ``topic`` lost (none if it lost none)."""
        n = self.dropped(topic)
        if n == 0:
            return
        why = ", ".join(f"{r} ({k})" for (t, r), k in sorted(self.counts.items()) if t == topic)
        msg = (
            f"{n} of {self.read.get(topic, n)} images of {sensor!r} ({topic}) were dropped: "
            f"{why}; the others were used"
        )
        warnings.warn(msg, DataQualityWarning, stacklevel=3)
