"""What is in a recording: per topic its type, count, rate and sensor-time range.

One streaming pass over the message stamps (no message bodies are decoded), so it runs in
constant memory on recordings of any size.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from anomap.core.recording import Damage, ProgressCallback, Recording, RecordingFormat

#: A sensor stamp this much earlier than the previous one of the same topic is a time jump.
BACKWARD_JUMP_NS = 0


@dataclass(frozen=True, slots=True)
class TopicSummary:
    """One topic. Stamps are header (sensor) time when the type has a header, else log time.

    count: messages actually read; index_count: what the recording's index claims.
    rate_hz: (count - 1) / sensor-time span; 0 for fewer than two messages.
    log_delay_s: mean of log time minus sensor time (how late the recorder got the messages).
    backward_jumps: messages whose sensor stamp is earlier than the one before it.
    """

    name: str
    msgtype: str
    count: int
    index_count: int
    first_stamp_ns: int
    last_stamp_ns: int
    rate_hz: float
    size_bytes: int
    stamps_from_header: bool
    log_delay_s: float
    backward_jumps: int

    @property
    def duration_s(self) -> float:
        return (self.last_stamp_ns - self.first_stamp_ns) / 1e9


@dataclass(frozen=True, slots=True)
class RecordingSummary:
    """Every topic of a recording, and where it was damaged if it was."""

    path: Path
    format: RecordingFormat
    size_bytes: int
    topics: tuple[TopicSummary, ...]
    damage: Damage | None

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)

    @property
    def start_ns(self) -> int:
        stamps = [t.first_stamp_ns for t in self.topics if t.count]
        return min(stamps) if stamps else 0

    @property
    def end_ns(self) -> int:
        stamps = [t.last_stamp_ns for t in self.topics if t.count]
        return max(stamps) if stamps else 0

    def topic(self, name: str) -> TopicSummary | None:
        return next((t for t in self.topics if t.name == name), None)


@dataclass(slots=True)
class _Accumulator:
    count: int = 0
    first: int = 0
    last: int = 0
    previous: int = 0
    size: int = 0
    header: bool = False
    delay_sum_ns: int = 0
    backward: int = 0
    lo: int = field(default=2**63 - 1)
    hi: int = field(default=-(2**63))


def path_size_bytes(path: Path) -> int:
    """Bytes on disk of a file, or of every file under a folder."""
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def summarize_recording(
    recording: Recording, *, progress: ProgressCallback | None = None
) -> RecordingSummary:
    """Scan every message stamp of ``recording`` once and summarise each topic."""
    index = recording.topics()
    acc: dict[str, _Accumulator] = {name: _Accumulator() for name in index}
    for entry in recording.scan_stamps(progress=progress):
        a = acc.get(entry.topic)
        if a is None:  # a topic the index did not list (folder recordings, damaged bags)
            a = acc[entry.topic] = _Accumulator()
        stamp = entry.stamp_ns
        if a.count == 0:
            a.first = stamp
        elif stamp < a.previous - BACKWARD_JUMP_NS:
            a.backward += 1
        a.count += 1
        a.previous = stamp
        a.last = stamp
        a.lo = min(a.lo, stamp)
        a.hi = max(a.hi, stamp)
        a.size += entry.size_bytes
        a.header = a.header or entry.has_header
        a.delay_sum_ns += entry.log_ns - stamp
    topics = []
    for name, a in sorted(acc.items()):
        info = index.get(name)
        span = (a.hi - a.lo) if a.count else 0
        topics.append(
            TopicSummary(
                name=name,
                msgtype=info.msgtype if info else "unknown",
                count=a.count,
                index_count=info.count if info else a.count,
                first_stamp_ns=a.lo if a.count else 0,
                last_stamp_ns=a.hi if a.count else 0,
                rate_hz=(a.count - 1) / (span / 1e9) if a.count > 1 and span > 0 else 0.0,
                size_bytes=a.size,
                stamps_from_header=a.header,
                log_delay_s=(a.delay_sum_ns / a.count / 1e9) if a.count else 0.0,
                backward_jumps=a.backward,
            )
        )
    return RecordingSummary(
        path=recording.path,
        format=recording.format,
        size_bytes=path_size_bytes(recording.path),
        topics=tuple(topics),
        damage=recording.damage,
    )
