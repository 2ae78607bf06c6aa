"""A linear scan of a ROS 1 bag's records, for bags whose index is missing or cut off.

rosbags reads a ROS 1 bag through its index (at the end of the file) and refuses bags without
one ("reindex"). A bag whose recorder was killed, or a partial copy, has no usable index, but its
chunks still hold every message written before the cut. This reads the records front to back
and yields the messages of every complete record, including the complete records inside a chunk
that was itself cut off, then stops at the first incomplete or corrupt record and says why.

Format: ROS 1 bag format 2.0, http://wiki.ros.org/Bags/Format/2.0 — after the line
``#ROSBAG V2.0``, records of ``header_len u32, header, data_len u32, data``; a header is fields of
``len u32, name=value``; field ``op`` (u8) says what the record is: 0x03 bag header, 0x05 chunk
(``compression`` none/bz2/lz4; its data holds connection and message records), 0x07 connection,
0x02 message data (``conn`` u32, ``time`` u32 sec + u32 nsec), 0x04 index data, 0x06 chunk info.
"""

from __future__ import annotations

import bz2
import importlib
import os
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from anomap.errors import RecordingError

__all__ = ["MAGIC", "Ros1Connection", "Ros1RawMessage", "Ros1Scanner", "read_index_pos"]

MAGIC = b"#ROSBAG V2.0\n"

OP_MSG_DATA = 0x02
OP_BAG_HEADER = 0x03
OP_INDEX_DATA = 0x04
OP_CHUNK = 0x05
OP_CHUNK_INFO = 0x06
OP_CONNECTION = 0x07

_U32 = struct.Struct("<I")
_TIME = struct.Struct("<II")
_U64 = struct.Struct("<Q")

# A header longer than this is garbage, not a record (real headers are well under 64 KiB; a
# connection's message definition lives in the data part).
_MAX_HEADER_BYTES = 1 << 24


@dataclass(frozen=True, slots=True)
class Ros1Connection:
    """A connection record: one publisher's topic and type.

    msgtype: ROS 2 spelling (``sensor_msgs/msg/Image``), as rosbags names ROS 1 types.
    msgdef: the full message definition text the recorder stored (with dependencies).
    """

    conn_id: int
    topic: str
    msgtype: str
    msgdef: str
    md5sum: str


class Ros1RawMessage(NamedTuple):
    """One message record: its connection, log time and serialised (ROS 1) bytes."""

    connection: Ros1Connection
    log_ns: int
    data: memoryview


class _StopScanError(Exception):
    """The scan cannot go on: the file ends inside a record or holds garbage."""


def _parse_header(raw: bytes | memoryview) -> dict[str, bytes]:
    fields: dict[str, bytes] = {}
    view = memoryview(raw)
    pos, end = 0, len(view)
    while pos < end:
        if pos + 4 > end:
            raise _StopScanError("a header field length is cut off")
        (size,) = _U32.unpack_from(view, pos)
        pos += 4
        if pos + size > end:
            raise _StopScanError("a header field runs past its header")
        name, sep, value = bytes(view[pos : pos + size]).partition(b"=")
        if not sep:
            raise _StopScanError("a header field has no '='")
        fields[name.decode("ascii", "replace")] = value
        pos += size
    if "op" not in fields or len(fields["op"]) != 1:
        raise _StopScanError("a record header has no op field")
    return fields


def _u32(fields: dict[str, bytes], name: str) -> int:
    value = fields.get(name, b"")
    if len(value) != 4:
        raise _StopScanError(f"header field {name!r} is not a uint32")
    return int(_U32.unpack(value)[0])


def _time_ns(fields: dict[str, bytes], name: str) -> int:
    value = fields.get(name, b"")
    if len(value) != 8:
        raise _StopScanError(f"header field {name!r} is not a ROS time")
    sec, nsec = _TIME.unpack(value)
    return int(sec) * 1_000_000_000 + int(nsec)


def _normalize_msgtype(typ: str) -> str:
    from rosbags.typesys.msg import normalize_msgtype

    return str(normalize_msgtype(typ))


def _partial_decompress(compression: str, data: bytes, complete: bool, size: int) -> bytes:
    """Decompress a chunk; for a chunk cut off by the end of the file, as much as decodes.

    ``size`` is the chunk header's uncompressed size: no more is decoded, so a chunk that would
    inflate without end (a bz2 or lz4 bomb) stops there instead of filling memory."""
    if compression == "none":
        return data
    if compression == "bz2":
        if complete:
            whole = bz2.BZ2Decompressor()
            out = whole.decompress(data, max_length=size)
            if not whole.eof and len(out) < size:
                raise ValueError("the bz2 stream ends before the chunk's data")
            return out
        return bz2.BZ2Decompressor().decompress(data, max_length=size)
    if compression == "lz4":
        try:
            lz4frame: Any = importlib.import_module("lz4.frame")
        except ImportError as err:
            msg = "this bag has lz4-compressed chunks; install the lz4 package (pip install lz4)"
            raise RecordingError(msg) from err
        frame = lz4frame.LZ4FrameDecompressor()
        out = bytes(frame.decompress(data, max_length=size))
        if complete and not frame.eof and len(out) < size:
            raise ValueError("the lz4 frame ends before the chunk's data")
        return out
    raise _StopScanError(
        f"a chunk uses compression {compression!r}, which ROS 1 bags do not define"
    )


def read_index_pos(path: Path | str) -> int | None:
    """The ``index_pos`` of a bag's header record (0: the bag was never indexed), or None when
    the header is cut off or corrupt. Reads only the first record."""
    with Path(path).open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            return None
        head = f.read(4)
        if len(head) < 4:
            return None
        (header_len,) = _U32.unpack(head)
        raw = f.read(min(header_len, _MAX_HEADER_BYTES))
    if len(raw) != header_len:
        return None
    try:
        fields = _parse_header(raw)
    except _StopScanError:
        return None
    value = fields.get("index_pos", b"")
    if fields["op"][0] != OP_BAG_HEADER or len(value) != 8:
        return None
    return int(_U64.unpack(value)[0])


class Ros1Scanner:
    """One front-to-back pass over a ROS 1 bag (format 2.0) without its index.

    ``messages()`` yields the messages of every complete message record in file order (which is
    the recorder's write order); ``connections`` fills as connection records are met. After the
    iterator is exhausted, ``stop_reason`` is None if the file ended exactly at a record
    boundary, else why the scan stopped (truncation or corruption, with the byte offset), and
    ``index_pos`` is the index position the bag header announced (0: never indexed).

    Memory: one chunk (decompressed) at a time; message data are views into it.
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.connections: dict[int, Ros1Connection] = {}
        self.stop_reason: str | None = None
        self.index_pos = 0
        self.bytes_done = 0

    def messages(
        self, *, progress: Callable[[int, int], None] | None = None
    ) -> Iterator[Ros1RawMessage]:
        """Every readable message record, in file order. ``progress(bytes_done, file_size)`` is
        called after each top-level record (throttle it on the caller's side)."""
        self.stop_reason = None
        with self.path.open("rb") as f:
            size = os.fstat(f.fileno()).st_size
            if f.read(len(MAGIC)) != MAGIC:
                self.stop_reason = f"{self.path} does not start with {MAGIC!r}"
                return
            while True:
                pos = f.tell()
                self.bytes_done = pos
                if progress is not None:
                    progress(pos, size)
                if pos == size:
                    return
                try:
                    fields, data, complete = self._read_record(f, size)
                except _StopScanError as stop:
                    self.stop_reason = f"{stop} at byte {pos} of {size}"
                    return
                op = fields["op"][0]
                try:
                    if op == OP_CHUNK:
                        compression = fields.get("compression", b"none").decode("latin-1")
                        # without a size field, at most the ROS 1 record limit (u32)
                        inflated = _u32(fields, "size") if "size" in fields else 0xFFFFFFFF
                        try:
                            body = _partial_decompress(compression, data, complete, inflated)
                        except (OSError, ValueError, RuntimeError, EOFError) as err:
                            raise _StopScanError(
                                f"a {compression} chunk does not decompress ({err})"
                            ) from err
                        yield from self._chunk_messages(body)
                    elif op == OP_CONNECTION and complete:
                        self._add_connection(fields, data)
                    elif op == OP_MSG_DATA and complete:
                        item = self._message(fields, memoryview(data))
                        if item is not None:
                            yield item
                except _StopScanError as stop:
                    self.stop_reason = f"{stop} (record at byte {pos} of {size})"
                    return
                if op == OP_BAG_HEADER and "index_pos" in fields:
                    value = fields["index_pos"]
                    self.index_pos = int(_U64.unpack(value)[0]) if len(value) == 8 else 0
                if not complete:
                    self.stop_reason = (
                        f"the file ends inside a record (truncated) at byte {size}; "
                        f"the record started at byte {pos}"
                    )
                    return

    def _read_record(self, f: Any, size: int) -> tuple[dict[str, bytes], bytes, bool]:
        """Header fields, data, and whether the data is complete (only a chunk may be cut)."""
        head = f.read(4)
        if len(head) < 4:
            raise _StopScanError("the file ends inside a record length (truncated)")
        (header_len,) = _U32.unpack(head)
        if header_len > _MAX_HEADER_BYTES:
            raise _StopScanError(f"a record header claims {header_len} bytes (corrupt)")
        if f.tell() + header_len > size:
            raise _StopScanError("the file ends inside a record header (truncated)")
        fields = _parse_header(f.read(header_len))
        raw_len = f.read(4)
        if len(raw_len) < 4:
            raise _StopScanError("the file ends inside a record length (truncated)")
        (data_len,) = _U32.unpack(raw_len)
        available = size - f.tell()
        if data_len > available:
            if fields["op"][0] != OP_CHUNK:
                raise _StopScanError("the file ends inside a record (truncated)")
            return fields, f.read(available), False
        return fields, f.read(data_len), True

    def _chunk_messages(self, body: bytes) -> Iterator[Ros1RawMessage]:
        view = memoryview(body)
        pos, end = 0, len(view)
        # A cut-off chunk ends mid-record: stop quietly there, the caller reports the cut.
        while pos + 4 <= end:
            (header_len,) = _U32.unpack_from(view, pos)
            if pos + 4 + header_len + 4 > end:
                return
            fields = _parse_header(view[pos + 4 : pos + 4 + header_len])
            (data_len,) = _U32.unpack_from(view, pos + 4 + header_len)
            start = pos + 8 + header_len
            if start + data_len > end:
                return
            data = view[start : start + data_len]
            op = fields["op"][0]
            if op == OP_CONNECTION:
                self._add_connection(fields, data)
            elif op == OP_MSG_DATA:
                item = self._message(fields, data)
                if item is not None:
                    yield item
            pos = start + data_len

    def _add_connection(self, fields: dict[str, bytes], data: bytes | memoryview) -> None:
        conn_id = _u32(fields, "conn")
        if conn_id in self.connections:
            return
        info = _parse_header_fields(data)
        topic = fields.get("topic", info.get("topic", b"")).decode("utf-8", "replace")
        msgtype = info.get("type", b"").decode("utf-8", "replace")
        if not msgtype:
            raise _StopScanError(f"connection {conn_id} has no message type")
        self.connections[conn_id] = Ros1Connection(
            conn_id=conn_id,
            topic=topic,
            msgtype=_normalize_msgtype(msgtype),
            msgdef=info.get("message_definition", b"").decode("utf-8", "replace"),
            md5sum=info.get("md5sum", b"").decode("ascii", "replace"),
        )

    def _message(self, fields: dict[str, bytes], data: memoryview) -> Ros1RawMessage | None:
        conn = self.connections.get(_u32(fields, "conn"))
        if conn is None:
            return None  # a message whose connection record was lost cannot be typed
        return Ros1RawMessage(conn, _time_ns(fields, "time"), data)


def _parse_header_fields(raw: bytes | memoryview) -> dict[str, bytes]:
    """Connection data: the same ``len, name=value`` fields as a header, without ``op``."""
    fields: dict[str, bytes] = {}
    view = memoryview(raw)
    pos, end = 0, len(view)
    while pos + 4 <= end:
        (size,) = _U32.unpack_from(view, pos)
        pos += 4
        if pos + size > end:
            raise _StopScanError("a connection field runs past its record")
        name, _, value = bytes(view[pos : pos + size]).partition(b"=")
        fields[name.decode("ascii", "replace")] = value
        pos += size
    return fields
