"""Recordings: ROS 1 bags, ROS 2 bags (sqlite3, mcap) and plain folders, behind one protocol.

``open_recording(path)`` picks the reader from what the path holds (not only its name), so a
renamed file is still read correctly and a wrong file gets one clear error.
"""

from __future__ import annotations

from pathlib import Path

from anomap.core.recording import (
    Damage,
    Message,
    ProgressCallback,
    Recording,
    RecordingFormat,
    StampEntry,
    TopicInfo,
)
from anomap.io.recording.folder import FolderRecording
from anomap.io.recording.formats import READABLE_FORMATS, detect_format
from anomap.io.recording.rosbag import RosbagRecording

__all__ = [
    "READABLE_FORMATS",
    "Damage",
    "Message",
    "ProgressCallback",
    "Recording",
    "RecordingFormat",
    "StampEntry",
    "TopicInfo",
    "detect_format",
    "open_recording",
]


def open_recording(path: Path | str) -> Recording:
    """Open the recording at ``path`` for streaming reads (use it as a context manager)."""
    path = Path(path)
    fmt = detect_format(path)
    if fmt == "folder":
        return FolderRecording(path)
    return RosbagRecording(path)
