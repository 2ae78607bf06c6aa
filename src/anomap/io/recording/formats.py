"""What a recording path holds (ROS 1 bag, ROS 2 sqlite3/mcap, anomap folder), from its content.

A module of its own so the readers (rosbag.py) can use it without importing the package that
imports them.
"""

from __future__ import annotations

from pathlib import Path

from anomap.core.recording import RecordingFormat
from anomap.errors import FormatError, RecordingError
from anomap.inputs import check_input_file

READABLE_FORMATS = (
    "ROS 1 .bag, ROS 2 bag folder (metadata.yaml with .db3 or .mcap), a single .mcap or .db3 "
    "file, or an anomap folder recording (recording.yaml)"
)

_MAGIC: tuple[tuple[bytes, RecordingFormat], ...] = (
    (b"#ROSBAG V2.0", "ros1"),
    (b"\x89MCAP0\r\n", "ros2-mcap"),
    (b"SQLite format 3\x00", "ros2-sqlite3"),
)


def _sniff(path: Path) -> RecordingFormat | None:
    try:
        with path.open("rb") as f:
            head = f.read(16)
    except OSError as err:
        msg = f"cannot read {path}: {err.strerror}"
        raise RecordingError(msg) from err
    for magic, fmt in _MAGIC:
        if head.startswith(magic):
            return fmt
    return None


def detect_format(path: Path | str) -> RecordingFormat:
    """The format of the recording at ``path``, from its content."""
    path = Path(path)
    if not path.exists():
        msg = f"{path} does not exist; give the path of a recording ({READABLE_FORMATS})"
        raise RecordingError(msg)
    if path.is_dir():
        if (path / "recording.yaml").is_file():
            return "folder"
        metadata = path / "metadata.yaml"
        if metadata.is_file():
            # rosbag2 names its storage there, also for file-compressed (.db3.zstd) bags
            text = metadata.read_text(encoding="utf-8", errors="replace")
            if "storage_identifier: mcap" in text:
                return "ros2-mcap"
            if "storage_identifier: sqlite3" in text:
                return "ros2-sqlite3"
        for child in sorted(path.iterdir()):
            if child.suffix in (".db3", ".mcap") and child.is_file():
                fmt = _sniff(child)
                if fmt is not None:
                    return fmt
        msg = (
            f"{path} is a folder but holds no recording: expected metadata.yaml with .db3/.mcap "
            "files (ROS 2) or recording.yaml (anomap folder format, docs/folder-format.md)"
        )
        raise FormatError(msg)
    # a device or FIFO would block (or never end) the read that sniffs the magic
    check_input_file(path, what="recording")
    fmt = _sniff(path)
    if fmt is None:
        msg = f"{path} is not a recording anomap can read; it reads {READABLE_FORMATS}"
        raise FormatError(msg)
    return fmt
