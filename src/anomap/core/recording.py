"""What every recording reader offers: topics, a cheap stamp scan, and decoded records.

A recording is streamed, never held in memory whole: each iterator reads one message at a time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol, runtime_checkable

from anomap.core.records import SensorRecord

RecordingFormat = Literal["ros1", "ros2-sqlite3", "ros2-mcap", "folder"]

#: Called with (bytes or messages done, total or None) so the CLI can draw progress.
ProgressCallback = Callable[[int, int | None], None]


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """A topic as the recording's index or metadata describes it.

    msgtype: ROS 2 spelling (``sensor_msgs/msg/Image``) for every format, ROS 1 included.
    count: messages in the index (a damaged recording may hold fewer readable ones).
    log_start_ns / log_end_ns: recorder log time range of the topic (0 when unknown).
    """

    name: str
    msgtype: str
    count: int
    log_start_ns: int = 0
    log_end_ns: int = 0


@dataclass(frozen=True, slots=True)
class StampEntry:
    """One message seen by a stamp scan, without decoding its body.

    stamp_ns: header (sensor) time, or log time when the message type has no header.
    """

    topic: str
    stamp_ns: int
    log_ns: int
    size_bytes: int
    has_header: bool


@dataclass(frozen=True, slots=True)
class Message:
    """One decoded message: the typed record, with where and when it was logged."""

    topic: str
    msgtype: str
    log_ns: int
    record: SensorRecord

    @property
    def stamp_ns(self) -> int:
        return self.record.stamp_ns


@dataclass(frozen=True, slots=True)
class Damage:
    """Where a damaged recording stopped being readable.

    last_good_stamp_ns: log time of the last message read before the damage (0 if none).
    """

    reason: str
    last_good_stamp_ns: int
    messages_read: int


@runtime_checkable
class Recording(Protocol):
    """A readable recording. Use as a context manager; iterators stream."""

    path: Path
    format: RecordingFormat

    def topics(self) -> dict[str, TopicInfo]:
        """Topics from the index/metadata, by name."""
        ...

    def scan_stamps(
        self, topics: Iterable[str] | None = None, *, progress: ProgressCallback | None = None
    ) -> Iterator[StampEntry]:
        """Every message's stamp and size, in log order, without full deserialisation."""
        ...

    def messages(
        self, topics: Iterable[str] | None = None, *, progress: ProgressCallback | None = None
    ) -> Iterator[Message]:
        """Decoded messages of the given topics (all when None), in log order."""
        ...

    @property
    def damage(self) -> Damage | None:
        """Set once an iterator has hit a truncation or corruption; None while intact."""
        ...

    def __enter__(self) -> Recording: ...

    def __exit__(self, *exc: object) -> None: ...
