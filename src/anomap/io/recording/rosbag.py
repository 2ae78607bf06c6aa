"""ROS 1 and ROS 2 bags (sqlite3, mcap) as a streamed :class:`~anomap.core.recording.Recording`.

Intact bags are read through rosbags' readers (ROS 1 ``.bag``; a ROS 2 folder with
``metadata.yaml``; a bare ``.db3``/``.mcap`` file, or a folder of them whose metadata.yaml is
lost). Damaged bags — a partial copy, a recorder that was killed — are read front to back by
linear scanners (:mod:`anomap.io.recording.ros1scan` for ROS 1, and this module's MCAP and
SQLite scanners), which keep every complete message before the damage, then record a
:class:`~anomap.core.recording.Damage` and warn once.

Nothing here writes to the input: files are opened ``rb``, SQLite read-only and immutable.
"""

from __future__ import annotations

import functools
import importlib
import os
import re
import struct
import time
import warnings
import zlib
from collections.abc import Callable, Iterable, Iterator
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any, Literal, NamedTuple, Protocol

import yaml

from anomap.config.loading import parse_yaml, yaml_error_text
from anomap.core.recording import (
    Damage,
    Message,
    ProgressCallback,
    RecordingFormat,
    StampEntry,
    TopicInfo,
)
from anomap.errors import (
    DamagedRecordingWarning,
    DataQualityWarning,
    DecodeError,
    FormatError,
    InputError,
    RecordingError,
    warn_once,
)
from anomap.io.recording.decode import DECODERS, decode_message, is_supported
from anomap.io.recording.formats import detect_format
from anomap.io.recording.ros1scan import Ros1Scanner, read_index_pos

__all__ = ["RosbagRecording"]

MsgdefFormat = Literal["msg", "idl", "none"]
StampKind = Literal["header", "tf", "none"]

_MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Seconds between two progress callbacks.
PROGRESS_INTERVAL_S = 0.1


# --------------------------------------------------------------------------------------------
# connections, raw messages, progress


@dataclass(frozen=True, slots=True)
class _Conn:
    """What a reader needs to know of a connection/channel to type its messages."""

    topic: str
    msgtype: str
    msgdef: str
    msgdef_format: MsgdefFormat


class _Raw(NamedTuple):
    conn: _Conn
    log_ns: int
    data: bytes | memoryview


class _Progress:
    """Calls ``callback(done, total)`` at most every PROGRESS_INTERVAL_S, and once at the end."""

    __slots__ = ("_callback", "_next", "done", "total")

    def __init__(self, callback: ProgressCallback | None) -> None:
        self._callback = callback
        self._next = 0.0
        self.done = 0
        self.total: int | None = None

    def update(self, done: int) -> None:
        self.done = done
        if self._callback is None:
            return
        now = time.monotonic()
        if now >= self._next:
            self._next = now + PROGRESS_INTERVAL_S
            self._callback(done, self.total)

    def finish(self) -> None:
        if self._callback is not None:
            self._callback(self.done, self.total)


class _DamagedError(Exception):
    """Raised by a source at the end of its data when the data stopped early."""


def _msgdef_format(value: Any) -> MsgdefFormat:
    name = str(getattr(value, "name", value)).lower()
    return "msg" if name == "msg" else "idl" if name == "idl" else "none"


# --------------------------------------------------------------------------------------------
# types: the bag's own definitions first, a default typestore for bags that carry none


class _Types:
    """Deserialisation and header layout of every message type met in one recording."""

    def __init__(self, *, ros1: bool, default_store: str) -> None:
        from rosbags.typesys import Stores, get_typestore

        self._ros1 = ros1
        self._bag = get_typestore(Stores.EMPTY)
        self._default_name = "ros1_noetic" if ros1 else default_store
        self._default: Any = None
        self._parsed: dict[str, dict[str, Any] | None] = {}
        self._store_of: dict[str, Any] = {}
        self._kinds: dict[str, StampKind] = {}

    def _default_store(self) -> Any:
        if self._default is None:
            from rosbags.typesys import Stores, get_typestore

            self._default = get_typestore(Stores(self._default_name))
        return self._default

    def _parse(self, conn: _Conn) -> dict[str, Any] | None:
        """The bag's definition of ``conn.msgtype`` and its dependencies, None if it has none."""
        if conn.msgtype in self._parsed:
            return self._parsed[conn.msgtype]
        typs: dict[str, Any] | None = None
        if conn.msgdef and conn.msgdef_format != "none":
            from rosbags.typesys import TypesysError, get_types_from_idl, get_types_from_msg

            try:
                if conn.msgdef_format == "msg":
                    typs = dict(get_types_from_msg(conn.msgdef, conn.msgtype))
                else:
                    typs = {}
                    # rosbag2 stores an IDL type with its dependencies as "=====\nIDL: name" parts
                    sep = "=" * 80 + "\n"
                    parts = (
                        conn.msgdef.split(sep)[1:]
                        if conn.msgdef.startswith(f"{sep}IDL: ")
                        else [f"IDL: {conn.msgtype}\n{conn.msgdef}"]
                    )
                    for part in parts:
                        typs.update(get_types_from_idl(part.split("\n", 1)[1]))
            except (TypesysError, IndexError, ValueError):
                typs = None  # an unparsable definition: fall back on the default store
        self._parsed[conn.msgtype] = typs
        return typs

    def stamp_kind(self, conn: _Conn) -> StampKind:
        """Where the header stamp sits: first field a std_msgs/Header, a TFMessage, or none."""
        kind = self._kinds.get(conn.msgtype)
        if kind is not None:
            return kind
        if conn.msgtype == "tf2_msgs/msg/TFMessage":
            kind = "tf"
        else:
            typs = self._parse(conn)
            if typs is None or conn.msgtype not in typs:
                typs = self._default_store().fielddefs
            fields = typs.get(conn.msgtype, ([], []))[1]
            first = fields[0] if fields else None
            is_header = (
                first is not None
                and first[0] == "header"
                and first[1][1] in ("std_msgs/msg/Header", "std_msgs/Header")
            )
            kind = "header" if is_header else "none"
        self._kinds[conn.msgtype] = kind
        return kind

    def _store(self, conn: _Conn) -> Any:
        store = self._store_of.get(conn.msgtype)
        if store is not None:
            return store
        typs = self._parse(conn)
        if typs is not None and conn.msgtype in typs:
            # first definition wins: registering a second, different one would raise
            new = {k: v for k, v in typs.items() if k not in self._bag.fielddefs}
            if new:
                self._bag.register(new)
            store = self._bag
        else:
            store = self._default_store()
            if conn.msgtype not in store.fielddefs:
                msg = (
                    f"the recording has no definition of {conn.msgtype} and the default "
                    f"typestore ({self._default_name}) does not know it"
                )
                raise DecodeError(msg)
        self._store_of[conn.msgtype] = store
        return store

    def deserialize(self, conn: _Conn, data: bytes | memoryview) -> object:
        store = self._store(conn)
        if self._ros1:
            return store.deserialize_ros1(data, conn.msgtype)
        return store.deserialize_cdr(data, conn.msgtype)


_CDR_STAMP = {True: struct.Struct("<iI"), False: struct.Struct(">iI")}
_CDR_U32 = {True: struct.Struct("<I"), False: struct.Struct(">I")}
_ROS1_STAMP = struct.Struct("<II")
_ROS1_U32 = struct.Struct("<I")


def _header_stamp_ns(data: bytes | memoryview, kind: StampKind, *, ros1: bool) -> int | None:
    """The header stamp read from serialised bytes, or None when there is none to read.

    ROS 2 CDR: a 4-byte encapsulation header (``00 01`` little, ``00 00`` big endian), then the
    header's ``int32 sec, uint32 nanosec``; a TFMessage starts with its uint32 sequence length,
    then the first transform's header. ROS 1: ``uint32 seq, uint32 secs, uint32 nsecs``
    (TFMessage: length first). See the OMG CDR spec and http://wiki.ros.org/msg.
    """
    if kind == "none":
        return None
    try:
        if ros1:
            if kind == "header":
                sec, nsec = _ROS1_STAMP.unpack_from(data, 4)
            else:
                if _ROS1_U32.unpack_from(data, 0)[0] == 0:
                    return None
                sec, nsec = _ROS1_STAMP.unpack_from(data, 8)
        else:
            if data[0] != 0 or data[1] not in (0, 1):
                return None
            little = data[1] == 1
            if kind == "header":
                sec, nsec = _CDR_STAMP[little].unpack_from(data, 4)
            else:
                if _CDR_U32[little].unpack_from(data, 4)[0] == 0:
                    return None
                sec, nsec = _CDR_STAMP[little].unpack_from(data, 8)
    except (struct.error, IndexError):
        return None
    return int(sec) * 1_000_000_000 + int(nsec)


# --------------------------------------------------------------------------------------------
# sources: where raw messages come from


class _Source(Protocol):
    ros1: bool

    def index(self) -> dict[str, TopicInfo] | None:
        """Topics from an index or metadata without reading messages; None if a scan is needed."""
        ...

    def raw(self, topics: frozenset[str] | None, progress: _Progress) -> Iterator[_Raw]:
        """Raw messages in log order; raises _DamagedError at the end if the data stop early."""
        ...

    def close(self) -> None: ...


def _topic_infos(rows: Iterable[tuple[str, str, int, int, int]]) -> dict[str, TopicInfo]:
    """Merge (topic, msgtype, count, log_start, log_end) rows of connections into topics."""
    merged: dict[str, TopicInfo] = {}
    for topic, msgtype, count, start, end in rows:
        have = merged.get(topic)
        if have is None:
            merged[topic] = TopicInfo(topic, msgtype, count, start, end)
            continue
        starts = [x for x in (have.log_start_ns, start) if x]
        merged[topic] = TopicInfo(
            topic,
            have.msgtype,
            have.count + count,
            min(starts) if starts else 0,
            max(have.log_end_ns, end),
        )
    return dict(sorted(merged.items()))


class _RosbagsSource:
    """Intact bags through rosbags: one ROS 1 reader, a ROS 2 folder reader, or bare files."""

    def __init__(self, readers: list[Any], *, ros1: bool) -> None:
        self.ros1 = ros1
        self._readers = readers
        self._conns: list[dict[int, _Conn]] = [
            {
                c.id: _Conn(c.topic, c.msgtype, c.msgdef.data, _msgdef_format(c.msgdef.format))
                for c in reader.connections
            }
            for reader in readers
        ]

    def index(self) -> dict[str, TopicInfo] | None:
        rows: list[tuple[str, str, int, int, int]] = []
        for reader in self._readers:
            indexes = getattr(reader, "indexes", None) if self.ros1 else None
            for c in reader.connections:
                entries = indexes.get(c.id) if indexes is not None else None
                if entries:
                    rows.append(
                        (c.topic, c.msgtype, len(entries), entries[0].time, entries[-1].time)
                    )
                else:
                    rows.append((c.topic, c.msgtype, int(c.msgcount), 0, 0))
        return _topic_infos(rows)

    def raw(self, topics: frozenset[str] | None, progress: _Progress) -> Iterator[_Raw]:
        selected = [
            [c for c in reader.connections if topics is None or c.topic in topics]
            for reader in self._readers
        ]
        total = sum(int(c.msgcount) for conns in selected for c in conns)
        progress.total = total
        done = 0
        for reader, conns, conn_map in zip(self._readers, selected, self._conns, strict=True):
            if not conns:
                continue
            for connection, log_ns, data in reader.messages(connections=conns):
                done += 1
                progress.update(done)
                yield _Raw(conn_map[connection.id], log_ns, data)
        if done < total:
            # rosbags' MCAP chunk parser stops silently at a garbled record length; the index
            # count is the check that catches it (and any other silent loss)
            paths = ", ".join(str(getattr(r, "path", "?")) for r in self._readers)
            msg = (
                f"{paths} is damaged: its index lists {total} messages but only {done} could be "
                "read"
            )
            raise _DamagedError(msg)

    def close(self) -> None:
        for reader in self._readers:
            with suppress(Exception):
                reader.close()
        self._readers = []


class _Ros1LinearSource:
    """A ROS 1 bag without a usable index, scanned front to back."""

    ros1 = True

    def __init__(self, path: Path, why: str) -> None:
        self._path = path
        self._why = why

    def index(self) -> dict[str, TopicInfo] | None:
        return None

    def raw(self, topics: frozenset[str] | None, progress: _Progress) -> Iterator[_Raw]:
        scanner = Ros1Scanner(self._path)
        progress.total = self._path.stat().st_size
        conns: dict[int, _Conn] = {}
        for item in scanner.messages(progress=lambda done, _total: progress.update(done)):
            c = item.connection
            if topics is not None and c.topic not in topics:
                continue
            conn = conns.get(c.conn_id)
            if conn is None:
                conn = conns[c.conn_id] = _Conn(c.topic, c.msgtype, c.msgdef, "msg")
            yield _Raw(conn, item.log_ns, item.data)
        if scanner.stop_reason is not None:
            raise _DamagedError(
                f"{self._why}; scanning it front to back stopped: {scanner.stop_reason}"
            )
        raise _DamagedError(f"{self._why}; every record up to the end of the file was read")

    def close(self) -> None:
        pass


# ---- MCAP linear scan (https://mcap.dev/spec) ----

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MCAP_MESSAGE = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_MCAP_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed_size, uncompressed_crc
_MCAP_OP_FOOTER = 0x02
_MCAP_OP_SCHEMA = 0x03
_MCAP_OP_CHANNEL = 0x04
_MCAP_OP_MESSAGE = 0x05
_MCAP_OP_CHUNK = 0x06
_MCAP_OP_DATA_END = 0x0F
_MCAP_SCHEMA_FORMATS: dict[str, MsgdefFormat] = {
    "ros2msg": "msg",
    "ros2idl": "idl",
    "omgidl": "idl",
}


def _zstd_decompressor() -> Any:
    """A streaming zstd decompressor: ``compression.zstd`` (3.14), its backport, or zstandard."""
    for name in ("compression.zstd", "backports.zstd"):
        with suppress(ImportError):
            return importlib.import_module(name).ZstdDecompressor()
    try:
        zstandard: Any = importlib.import_module("zstandard")
    except ImportError as err:
        msg = "this recording is zstd-compressed; install the zstandard package"
        raise RecordingError(msg) from err
    return zstandard.ZstdDecompressor().decompressobj()


def _offset_update(progress: _Progress, base: int, done: int) -> None:
    progress.update(base + done)


def _zstd_decompress_one(data: bytes) -> bytes:
    """One zstd-compressed message (rosbag2 ``compression_mode: message``)."""
    return bytes(_zstd_decompressor().decompress(data))


def _decompress_partial(compression: str, data: bytes, *, complete: bool, size: int) -> bytes:
    """Decompress MCAP chunk records; from a chunk cut off by the file end, what decodes.

    At most ``size`` bytes (the chunk's uncompressed size) are decoded, so a chunk that would
    inflate without end stops there instead of filling memory."""
    if compression == "":
        return data
    if compression == "zstd":
        try:
            zstd = _zstd_decompressor()
            if hasattr(zstd, "needs_input"):  # compression.zstd and its backport take a bound
                return bytes(zstd.decompress(data, max_length=size))
            return bytes(zstd.decompress(data))[:size]
        except Exception as err:
            if complete:
                raise ValueError(f"zstd chunk does not decompress: {err}") from err
            return b""
    if compression == "lz4":
        try:
            lz4frame: Any = importlib.import_module("lz4.frame")
        except ImportError as err:
            msg = "this recording has lz4-compressed chunks; install the lz4 package"
            raise RecordingError(msg) from err
        try:
            return bytes(lz4frame.LZ4FrameDecompressor().decompress(data, max_length=size))
        except RuntimeError as err:
            if complete:
                raise ValueError(f"lz4 chunk does not decompress: {err}") from err
            return b""
    raise ValueError(f"MCAP chunk compression {compression!r} is not one anomap reads")


def _read_str(view: memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(view, pos)
    end = pos + 4 + n
    if end > len(view):
        raise struct.error("string runs past its record")
    return bytes(view[pos + 4 : end]).decode("utf-8", "replace"), end


class _McapScanner:
    """One front-to-back pass over an MCAP file without its summary section.

    rosbags needs the footer and summary, which a truncated file lacks. Records are ``opcode
    u8, length u64, body``; messages are read from Message records at top level or inside Chunk
    records (Schema and Channel records may be in either place). Stops at DataEnd/Footer, or at
    the first incomplete record; ``stop_reason`` says which.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.stop_reason: str | None = None
        self._schemas: dict[int, tuple[str, str, str]] = {}
        self._channels: dict[int, _Conn] = {}

    def messages(self, progress: Callable[[int], None]) -> Iterator[tuple[_Conn, int, memoryview]]:
        self.stop_reason = None
        with self.path.open("rb") as f:
            size = os.fstat(f.fileno()).st_size
            if f.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
                self.stop_reason = "it does not start with the MCAP magic"
                return
            while True:
                pos = f.tell()
                progress(pos)
                head = f.read(9)
                if len(head) < 9:
                    self.stop_reason = (
                        f"the file ends at byte {size} without the MCAP footer (truncated)"
                    )
                    return
                op, length = head[0], _U64.unpack_from(head, 1)[0]
                available = size - f.tell()
                if op in (_MCAP_OP_DATA_END, _MCAP_OP_FOOTER):
                    return
                if op == _MCAP_OP_CHUNK:
                    complete = length <= available
                    body = f.read(min(length, available))
                    try:
                        records = self._chunk_records(body, complete=complete)
                        yield from self._records(memoryview(records))
                    except (ValueError, struct.error) as err:
                        self.stop_reason = f"corrupt chunk at byte {pos}: {err}"
                        return
                    if not complete:
                        self.stop_reason = (
                            f"the file ends inside a chunk (truncated) at byte {size}; "
                            f"the chunk started at byte {pos}"
                        )
                        return
                elif length > available:
                    self.stop_reason = (
                        f"the file ends inside a record (truncated) at byte {size}; "
                        f"the record started at byte {pos}"
                    )
                    return
                elif op in (_MCAP_OP_SCHEMA, _MCAP_OP_CHANNEL, _MCAP_OP_MESSAGE):
                    try:
                        yield from self._records(memoryview(head + f.read(length)))
                    except (ValueError, struct.error) as err:
                        self.stop_reason = f"corrupt record at byte {pos}: {err}"
                        return
                else:
                    f.seek(length, os.SEEK_CUR)

    def _chunk_records(self, body: bytes, *, complete: bool) -> bytes:
        view = memoryview(body)
        _, _, uncompressed_size, crc = _MCAP_CHUNK.unpack_from(view, 0)
        compression, pos = _read_str(view, _MCAP_CHUNK.size)
        (records_len,) = _U64.unpack_from(view, pos)
        records = bytes(view[pos + 8 : pos + 8 + records_len])
        complete = complete and len(records) == records_len
        out = _decompress_partial(compression, records, complete=complete, size=uncompressed_size)
        if complete:
            if len(out) != uncompressed_size:
                raise ValueError(
                    f"chunk holds {len(out)} bytes, its header says {uncompressed_size}"
                )
            if crc and zlib.crc32(out) != crc:
                raise ValueError("chunk CRC mismatch")
        return out

    def _records(self, view: memoryview) -> Iterator[tuple[_Conn, int, memoryview]]:
        pos, end = 0, len(view)
        while pos + 9 <= end:
            op = view[pos]
            (length,) = _U64.unpack_from(view, pos + 1)
            body_start = pos + 9
            if body_start + length > end:
                return  # the cut end of a truncated chunk
            body = view[body_start : body_start + length]
            pos = body_start + length
            if op == _MCAP_OP_MESSAGE:
                channel_id, _, log_ns, _ = _MCAP_MESSAGE.unpack_from(body, 0)
                conn = self._channels.get(channel_id)
                if conn is not None:
                    yield conn, int(log_ns), body[_MCAP_MESSAGE.size :]
            elif op == _MCAP_OP_SCHEMA:
                (schema_id,) = _U16.unpack_from(body, 0)
                name, p = _read_str(body, 2)
                encoding, p = _read_str(body, p)
                data, _ = _read_str(body, p)
                self._schemas[schema_id] = (name, encoding, data)
            elif op == _MCAP_OP_CHANNEL:
                channel_id, schema_id = struct.unpack_from("<HH", body, 0)
                topic, p = _read_str(body, 4)
                encoding, _ = _read_str(body, p)
                name, schema_encoding, data = self._schemas.get(schema_id, ("", "", ""))
                if encoding != "cdr" or not name:
                    continue  # not a ROS 2 message channel: nothing anomap can type
                fmt = _MCAP_SCHEMA_FORMATS.get(schema_encoding, "none")
                self._channels[channel_id] = _Conn(topic, name, data, fmt)


# ---- SQLite salvage ----


def _sqlite_padded_size(path: Path) -> int:
    """The size SQLite expects the file to have: its pages per the header, or the file rounded
    up to whole pages (https://www.sqlite.org/fileformat2.html#database_header)."""
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(100)
    if len(head) < 100:
        return size
    (page_size,) = struct.unpack_from(">H", head, 16)
    page_size = 65536 if page_size == 1 else page_size
    if page_size < 512:
        return size
    pages = -(-size // page_size)
    if head[24:28] == head[92:96]:  # the in-header size is valid only when these match
        pages = max(pages, struct.unpack_from(">I", head, 28)[0])
    return pages * page_size


def _sqlite_looks_truncated(path: Path) -> bool:
    return _sqlite_padded_size(path) > path.stat().st_size


def _open_salvage_db(path: Path) -> tuple[Any, Any]:
    """A read-only apsw connection to a possibly truncated database, and its VFS.

    SQLite refuses a file shorter than its header says ("database disk image is malformed")
    before reading a row. The VFS shows the file padded with zero bytes to the expected size,
    so every row on an intact page reads and the first missing page raises a CorruptError.
    """
    import apsw

    padded = _sqlite_padded_size(path)

    class _PaddedFile(apsw.VFSFile):
        def xFileSize(self) -> int:
            return padded

        def xRead(self, amount: int, offset: int) -> bytes:
            real = super().xFileSize()
            if offset >= real:
                return b"\x00" * amount
            data = bytes(super().xRead(min(amount, real - offset), offset))
            return data + b"\x00" * (amount - len(data))

    class _PaddedVFS(apsw.VFS):
        def xOpen(self, name: Any, flags: Any) -> Any:
            return _PaddedFile("", name, flags)

    vfs_name = f"anomap-salvage-{id(path)}-{time.monotonic_ns()}"
    vfs = _PaddedVFS(vfs_name, "")
    try:
        db = apsw.Connection(
            f"file:{path}?immutable=1",
            flags=apsw.SQLITE_OPEN_READONLY | apsw.SQLITE_OPEN_URI,
            vfs=vfs_name,
        )
    except BaseException:
        vfs.unregister()
        raise
    return db, vfs


class _Sqlite3Salvage:
    """Rows of a damaged rosbag2 .db3, read in insertion order until SQLite reports damage."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.stop_reason: str | None = None

    def messages(self, progress: Callable[[int], None]) -> Iterator[tuple[_Conn, int, bytes]]:
        import apsw

        self.stop_reason = None
        db, vfs = _open_salvage_db(self.path)
        rows = 0
        try:
            try:
                conns = self._connections(db)
                cursor = db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id")
                for topic_id, log_ns, data in cursor:
                    # a row on a half-zeroed page reads as NULLs: that is where the data end
                    if not (
                        isinstance(topic_id, int)
                        and isinstance(log_ns, int)
                        and isinstance(data, bytes)
                    ):
                        self.stop_reason = f"row {rows + 1} is damaged (NULL or mistyped values)"
                        return
                    rows += 1
                    progress(rows)
                    conn = conns.get(topic_id)
                    if conn is not None:
                        yield conn, log_ns, data
            except apsw.Error as err:
                self.stop_reason = f"SQLite reports {err} after {rows} readable rows"
        finally:
            db.close()
            vfs.unregister()

    @staticmethod
    def _connections(db: Any) -> dict[int, _Conn]:
        import apsw

        defs: dict[str, tuple[str, MsgdefFormat]] = {}
        with suppress(apsw.SQLError):  # schema < 4 bags have no message_definitions table
            for name, encoding, text in db.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            ):
                fmt: MsgdefFormat = "msg" if encoding == "ros2msg" else "idl"
                defs[str(name)] = (str(text), fmt if text else "none")
        conns: dict[int, _Conn] = {}
        for topic_id, topic, msgtype in db.execute("SELECT id, name, type FROM topics"):
            text, fmt = defs.get(str(msgtype), ("", "none"))
            conns[int(topic_id)] = _Conn(str(topic), str(msgtype), text, fmt)
        return conns


class _Ros2LinearSource:
    """ROS 2 storage files scanned front to back (MCAP) or row by row (SQLite), in order."""

    ros1 = False

    def __init__(
        self,
        files: list[Path],
        storage: Literal["mcap", "sqlite3"],
        *,
        metadata_topics: dict[str, TopicInfo] | None,
        message_compressed: bool,
        why: str,
    ) -> None:
        self._files = files
        self._storage = storage
        self._metadata_topics = metadata_topics
        self._message_compressed = message_compressed
        self._why = why

    def index(self) -> dict[str, TopicInfo] | None:
        return self._metadata_topics

    def raw(self, topics: frozenset[str] | None, progress: _Progress) -> Iterator[_Raw]:
        # progress counts bytes for MCAP (sizes known), rows for SQLite (no count survives)
        mcap = self._storage == "mcap"
        progress.total = sum(p.stat().st_size for p in self._files) if mcap else None
        decompress = _zstd_decompress_one if self._message_compressed else None
        base = 0
        for path in self._files:
            scanner: _McapScanner | _Sqlite3Salvage = (
                _McapScanner(path) if mcap else _Sqlite3Salvage(path)
            )
            report = functools.partial(_offset_update, progress, base)
            for conn, log_ns, data in scanner.messages(report):
                if topics is not None and conn.topic not in topics:
                    continue
                yield _Raw(conn, log_ns, decompress(bytes(data)) if decompress else data)
            if scanner.stop_reason is not None:
                raise _DamagedError(f"{self._why}: {path.name}: {scanner.stop_reason}")
            base = base + path.stat().st_size if mcap else progress.done
        # only damaged files come here: even when every message was readable, the index was not
        raise _DamagedError(f"{self._why}; every message up to the damage was read")

    def close(self) -> None:
        pass


# --------------------------------------------------------------------------------------------
# opening


def _natural_key(path: Path) -> tuple[Any, ...]:
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name))


def _read_metadata(path: Path) -> dict[str, Any]:
    try:
        # rosbag2 wrote it, not the user: read it as leniently as rosbag2 itself does
        data = parse_yaml(path.read_text(encoding="utf-8"), unique_keys=False)
        info = data["rosbag2_bagfile_information"]
        if not isinstance(info, dict):
            raise TypeError("rosbag2_bagfile_information is not a mapping")
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as err:
        # one line: PyYAML's own text spans several and names no file
        problem = str(err)
        if isinstance(err, yaml.YAMLError):
            problem = f"invalid YAML{yaml_error_text(err)}"
        elif isinstance(err, KeyError):
            problem = f"no key {err}"
        msg = (
            f"{path} is not a readable rosbag2 metadata file ({problem}); delete or move it "
            "away and anomap reads the .db3/.mcap files of the folder directly"
        )
        raise RecordingError(msg) from err
    return info


def _metadata_topics(info: dict[str, Any]) -> dict[str, TopicInfo]:
    rows = []
    for entry in info.get("topics_with_message_count", []) or []:
        meta = entry.get("topic_metadata", {})
        rows.append(
            (str(meta.get("name")), str(meta.get("type")), int(entry.get("message_count", 0)), 0, 0)
        )
    return _topic_infos(rows)


def _mcap_looks_truncated(path: Path) -> bool:
    size = path.stat().st_size
    if size < 2 * len(_MCAP_MAGIC):
        return True
    with path.open("rb") as f:
        f.seek(size - len(_MCAP_MAGIC))
        return f.read() != _MCAP_MAGIC


def _ros1_damage(path: Path) -> str | None:
    """Why rosbags cannot use this ROS 1 bag's index, or None if it looks usable."""
    index_pos = read_index_pos(path)
    size = path.stat().st_size
    if index_pos is None:
        return "the bag header is cut off or corrupt"
    if index_pos == 0:
        return "the bag has no index (the recorder was stopped before it closed the bag)"
    if index_pos >= size:
        return f"the bag's index (at byte {index_pos}) lies past the end of the file ({size} bytes)"
    return None


def _bag_format(path: Path) -> RecordingFormat:
    """The format of ``path``: a ROS 2 folder's metadata names its storage (which may be
    file-compressed, ``*.db3.zstd``); anything else is sniffed from its content."""
    meta = path / "metadata.yaml"
    if path.is_dir() and meta.is_file():
        storage = _read_metadata(meta).get("storage_identifier")
        if storage == "sqlite3":
            return "ros2-sqlite3"
        if storage == "mcap":
            return "ros2-mcap"
        msg = (
            f"{meta} names storage {storage!r}; anomap reads rosbag2 storage sqlite3 and mcap. "
            "Convert the bag (ros2 bag convert) to one of them"
        )
        raise FormatError(msg)
    return detect_format(path)


def _store_name(ros2_distro: str) -> str:
    from rosbags.typesys import Stores

    name = f"ros2_{ros2_distro.lower()}"
    known = [s.value for s in Stores if s.value.startswith("ros2_")]
    if name not in known:
        msg = (
            f"unknown ROS 2 distribution {ros2_distro!r}; rosbags knows "
            f"{', '.join(k.removeprefix('ros2_') for k in known)}"
        )
        raise InputError(msg)
    return name


class RosbagRecording:
    """A ROS 1 ``.bag``, a ROS 2 bag folder (sqlite3 or mcap) or a bare ``.db3``/``.mcap`` file.

    Opens the index at construction (errors surface here) and streams on iteration; use it as a
    context manager so rosbags' file handles are closed. ``ros2_distro`` names the rosbags
    typestore used for ROS 2 bags that carry no message definitions (old sqlite3 schema).

    Damaged recordings: read as far as the data go; see :attr:`damage`. ``topics()`` on a
    damaged file without metadata (a bare truncated file, a ROS 1 bag without index) scans the
    readable part once to count messages.
    """

    path: Path
    format: RecordingFormat

    def __init__(self, path: Path | str, *, ros2_distro: str = "humble") -> None:
        self.path = Path(path)
        fmt = _bag_format(self.path)
        if fmt == "folder":
            msg = (
                f"{self.path} is an anomap folder recording, not a bag; open it with "
                "anomap.io.recording.open_recording"
            )
            raise FormatError(msg)
        self.format = fmt
        self._default_store = _store_name(ros2_distro)
        self._types = _Types(ros1=fmt == "ros1", default_store=self._default_store)
        self._damage: Damage | None = None
        self._warned = False
        self._scanned_topics: dict[str, TopicInfo] | None = None
        self._source: _Source = self._open_source()

    # ---- opening ----

    def _open_source(self) -> _Source:
        if self.format == "ros1":
            return self._open_ros1()
        storage: Literal["mcap", "sqlite3"] = "mcap" if self.format == "ros2-mcap" else "sqlite3"
        info: dict[str, Any] | None = None
        if self.path.is_dir():
            meta_path = self.path / "metadata.yaml"
            if meta_path.is_file():
                info = _read_metadata(meta_path)
                files = [
                    self.path / PurePath(x).name for x in info.get("relative_file_paths", []) or []
                ]
                if missing := [p.name for p in files if not p.is_file()]:
                    msg = (
                        f"{self.path}: metadata.yaml lists storage files that are missing: "
                        f"{', '.join(missing)}; copy them into the folder, or delete metadata.yaml "
                        "to read the files that are there"
                    )
                    raise RecordingError(msg)
            else:
                suffix = ".mcap" if storage == "mcap" else ".db3"
                files = sorted(
                    (p for p in self.path.iterdir() if p.suffix == suffix and p.is_file()),
                    key=_natural_key,
                )
        else:
            files = [self.path]
        if not files:
            msg = f"{self.path}: the bag lists no storage files; the bag folder is incomplete"
            raise RecordingError(msg)
        compression_mode = str((info or {}).get("compression_mode", "") or "").lower()
        # whole-file zstd storage cannot be checked before rosbags decompresses it
        damaged = [
            p.name
            for p in files
            if compression_mode != "file"
            and (_mcap_looks_truncated(p) if storage == "mcap" else _sqlite_looks_truncated(p))
        ]
        if damaged:
            why = f"truncated: {', '.join(damaged)} ends early"
            return self._ros2_linear(files, storage, info, compression_mode, why)
        try:
            return self._open_ros2_rosbags(files, storage, info is not None)
        except RecordingError as err:
            if storage == "sqlite3" and "malformed" in str(err):
                return self._ros2_linear(files, storage, info, compression_mode, str(err))
            raise

    def _ros2_linear(
        self,
        files: list[Path],
        storage: Literal["mcap", "sqlite3"],
        info: dict[str, Any] | None,
        compression_mode: str,
        why: str,
    ) -> _Source:
        if compression_mode == "file":
            msg = (
                f"{self.path} is damaged and file-compressed (zstd); anomap cannot salvage a "
                "compressed file: decompress it with `zstd -d` first and open the result"
            )
            raise RecordingError(msg)
        return _Ros2LinearSource(
            files,
            storage,
            metadata_topics=_metadata_topics(info) if info is not None else None,
            message_compressed=compression_mode == "message",
            why=f"{self.path} is damaged ({why})",
        )

    def _open_ros2_rosbags(
        self, files: list[Path], storage: Literal["mcap", "sqlite3"], has_metadata: bool
    ) -> _Source:
        from rosbags.rosbag2 import Reader
        from rosbags.rosbag2.storage_mcap import McapReader
        from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

        readers: list[Any] = []
        try:
            if has_metadata:
                readers.append(Reader(self.path))
            else:
                # bare storage files, used directly so a renamed file needs no right suffix
                cls = McapReader if storage == "mcap" else Sqlite3Reader
                readers.extend(cls(p) for p in files)
            for reader in readers:
                reader.open()
        except Exception as err:
            for reader in readers:
                with suppress(Exception):
                    reader.close()
            msg = f"cannot open the ROS 2 bag {self.path}: {err}"
            raise RecordingError(msg) from err
        return _RosbagsSource(readers, ros1=False)

    def _open_ros1(self) -> _Source:
        from rosbags.rosbag1 import Reader

        why = _ros1_damage(self.path)
        if why is not None:
            return _Ros1LinearSource(self.path, f"{self.path} is damaged ({why})")
        reader = Reader(self.path)
        try:
            reader.open()
        except Exception as err:
            # rosbags' reasons: index unreadable, chunk headers cut; the records may still be good
            return _Ros1LinearSource(self.path, f"{self.path} is damaged ({err})")
        return _RosbagsSource([reader], ros1=True)

    # ---- Recording protocol ----

    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name, from the index/metadata (no message is read).

        For a damaged recording without index or metadata, one scan of the readable part counts
        the messages (cached)."""
        index = self._source.index()
        if index is not None:
            return index
        if self._scanned_topics is None:
            rows = [
                (r.conn.topic, r.conn.msgtype, 1, r.log_ns, r.log_ns)
                for r in self._guarded(self._source.raw(None, _Progress(None)), full=True)
            ]
            self._scanned_topics = _topic_infos(rows)
        return self._scanned_topics

    def _select(self, topics: Iterable[str] | None) -> frozenset[str] | None:
        if topics is None:
            return None
        wanted = frozenset([topics] if isinstance(topics, str) else topics)
        known = self.topics()
        if unknown := sorted(wanted - known.keys()):
            msg = (
                f"{self.path} has no topic {', '.join(unknown)}; its topics are "
                f"{', '.join(known) or 'none'}"
            )
            raise RecordingError(msg)
        return wanted

    def scan_stamps(
        self, topics: Iterable[str] | None = None, *, progress: ProgressCallback | None = None
    ) -> Iterator[StampEntry]:
        """Every message's header stamp and size, in log order, without deserialising bodies.

        The stamp is read straight from the serialised bytes when the type starts with a
        std_msgs/Header (and for tf2_msgs/TFMessage, from its first transform); other messages
        report their log time with ``has_header=False``. Constant memory.
        """
        selected = self._select(topics)
        return self._scan_stamps(selected, _Progress(progress))

    def _scan_stamps(
        self, selected: frozenset[str] | None, progress: _Progress
    ) -> Iterator[StampEntry]:
        ros1 = self._source.ros1
        stamp_kind = self._types.stamp_kind
        for raw in self._guarded(self._source.raw(selected, progress), full=selected is None):
            stamp = _header_stamp_ns(raw.data, stamp_kind(raw.conn), ros1=ros1)
            yield StampEntry(
                topic=raw.conn.topic,
                stamp_ns=raw.log_ns if stamp is None else stamp,
                log_ns=raw.log_ns,
                size_bytes=len(raw.data),
                has_header=stamp is not None,
            )
        progress.finish()

    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        progress: ProgressCallback | None = None,
        on_error: Literal["raise", "skip"] = "raise",
    ) -> Iterator[Message]:
        """Decoded messages in log order.

        topics: the topics to read; None reads every topic whose type anomap decodes (see
            :data:`anomap.io.recording.decode.DECODERS`) and leaves the others out. Naming a
            topic of another type raises DecodeError here, before anything is read.
        on_error: "raise" stops at the first message that does not decode, with a DecodeError
            naming topic and log time; "skip" leaves such messages out and ends with one
            DataQualityWarning per topic that lost messages.
        """
        selected = self._select(topics)
        if selected is not None:
            known = self.topics()
            if bad := sorted(t for t in selected if not is_supported(known[t].msgtype)):
                types = ", ".join(f"{t} ({known[t].msgtype})" for t in bad)
                msg = (
                    f"anomap cannot decode {types}; it decodes {', '.join(sorted(DECODERS))}. "
                    "Leave these topics out"
                )
                raise DecodeError(msg)
        return self._messages(selected, _Progress(progress), on_error)

    def _messages(
        self,
        selected: frozenset[str] | None,
        progress: _Progress,
        on_error: Literal["raise", "skip"],
    ) -> Iterator[Message]:
        from rosbags.serde import SerdeError
        from rosbags.typesys import TypesysError

        skipped: dict[str, tuple[int, str]] = {}
        for raw in self._guarded(self._source.raw(selected, progress), full=selected is None):
            conn = raw.conn
            if selected is None and not is_supported(conn.msgtype):
                continue
            try:
                obj = self._types.deserialize(conn, raw.data)
                record = decode_message(conn.msgtype, obj, topic=conn.topic, log_ns=raw.log_ns)
            except (DecodeError, SerdeError, TypesysError, KeyError, ValueError) as err:
                text = (
                    f"cannot decode the {conn.msgtype} message on {conn.topic} logged at "
                    f"{raw.log_ns} ns in {self.path}: {err}"
                )
                if on_error == "raise":
                    raise DecodeError(text) from err
                count, first = skipped.get(conn.topic, (0, text))
                skipped[conn.topic] = (count + 1, first)
                continue
            yield Message(topic=conn.topic, msgtype=conn.msgtype, log_ns=raw.log_ns, record=record)
        progress.finish()
        for topic, (count, first) in sorted(skipped.items()):
            warnings.warn(
                f"{count} message(s) on {topic} did not decode and were left out; first: {first}",
                DataQualityWarning,
                stacklevel=2,
            )

    def _guarded(self, raws: Iterator[_Raw], *, full: bool) -> Iterator[_Raw]:
        """The raw stream, ending normally at damage, which is recorded (and warned once).

        Any exception from the reading side is damage: a damaged file makes rosbags, sqlite,
        bz2/lz4/zstd raise a wide range of exception types, and what was read stays valid.
        """
        count = 0
        last_log_ns = 0
        try:
            while True:
                try:
                    raw = next(raws)
                except StopIteration:
                    return
                except RecordingError:
                    raise
                except Exception as err:
                    reason = (
                        str(err)
                        if isinstance(err, _DamagedError)
                        else f"{self.path} is damaged: reading stopped at a corrupt record "
                        f"({type(err).__name__}: {err})"
                    )
                    self._set_damage(Damage(reason, last_log_ns, count), replace=full)
                    return
                count += 1
                last_log_ns = raw.log_ns
                yield raw
        finally:
            # a consumer that stops early must not leave the reader's generator half-open
            close = getattr(raws, "close", None)
            if close is not None:
                close()

    def _set_damage(self, damage: Damage, *, replace: bool) -> None:
        if self._damage is None or replace:
            self._damage = damage
        if self._warned:
            return
        self._warned = True
        # once per damage, not per read: inspect reads the file in several stages and a worker
        warn_once(
            f"{damage.reason}. Read {damage.messages_read} messages, the last logged at "
            f"{damage.last_good_stamp_ns} ns; what follows is lost. Copy the recording again if "
            "the original is intact; otherwise use what was read.",
            DamagedRecordingWarning,
            key=f"{self.path}: {damage.reason}",
            stacklevel=4,
        )

    @property
    def damage(self) -> Damage | None:
        """Set once an iteration hit the end of the readable data early; None while intact."""
        return self._damage

    def close(self) -> None:
        """Close the underlying readers (idempotent)."""
        self._source.close()

    def __enter__(self) -> RosbagRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RosbagRecording({str(self.path)!r}, format={self.format!r})"
