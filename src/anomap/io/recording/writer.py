"""Recording writers: typed records -> ROS 1 bag, ROS 2 bag (sqlite3 or mcap), or folder.

::

    with open_writer("run.bag", format="ros1") as w:
        w.add_topic("/velodyne_points", "sensor_msgs/msg/PointCloud2", layout="velodyne")
        w.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        w.write("/velodyne_points", scan, log_ns=scan.stamp_ns + 100_000_000)

Every writer is atomic (``anomap.io.atomic.StagedOutputDir``): it writes into
``PATH.partial-XXXX/`` beside the target and renames the result onto ``PATH`` only when the
``with`` block ends cleanly; an exception removes the partial folder, so no half-written
recording is ever left under the target name. (The result is written
one level down, ``PATH.partial-XXXX/<name>``, because rosbag2 names its storage file after its
folder: ``run/run.db3`` must not become ``run/run.partial-XXXX.db3``.) An existing recording is
replaced only with ``overwrite=True``, and only once the new one is complete.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from anomap.core.recording import RecordingFormat
from anomap.core.records import SensorRecord
from anomap.errors import InputError
from anomap.io.recording.encode import (
    RosVersion,
    encode_record,
    serialize,
    typestore_for,
)
from anomap.io.recording.folder import FolderWriter
from anomap.io.recording.writer_base import RecordingWriter, TopicSpec

if TYPE_CHECKING:
    from rosbags.interfaces import Connection, Qos

__all__ = ["WRITER_FORMATS", "RecordingWriter", "RosbagWriter", "TopicSpec", "open_writer"]

WRITER_FORMATS: tuple[RecordingFormat, ...] = ("ros1", "ros2-sqlite3", "ros2-mcap", "folder")

# rmw's "infinite" duration, as `ros2 bag record` writes it into offered_qos_profiles.
_INFINITE_SEC = 9223372036
_INFINITE_NSEC = 854775807


class RosbagWriter(RecordingWriter):
    """ROS 1 (``.bag``) or ROS 2 (sqlite3 / mcap, rosbag2 version 9) via rosbags."""

    def __init__(
        self, path: Path | str, *, format: RecordingFormat, overwrite: bool = False
    ) -> None:
        super().__init__(path, overwrite=overwrite)
        self.format = format
        self.ros: RosVersion = "ros1" if format == "ros1" else "ros2"
        self.typestore = typestore_for(self.ros)
        self._connections: dict[str, Connection] = {}
        self._writer: Any
        try:
            if format == "ros1":
                from rosbags.rosbag1 import Writer as Writer1

                self._writer = Writer1(self.work_path)
            else:
                from rosbags.rosbag2 import StoragePlugin
                from rosbags.rosbag2 import Writer as Writer2

                plugin = StoragePlugin.MCAP if format == "ros2-mcap" else StoragePlugin.SQLITE3
                self._writer = Writer2(self.work_path, version=9, storage_plugin=plugin)
            self._writer.open()
        except BaseException:
            self._stage.discard()
            raise

    def _add_topic(self, spec: TopicSpec) -> None:
        if spec.msgtype not in self.typestore.fielddefs:
            msg = f"message type {spec.msgtype} is unknown to the {self.ros} typestore"
            raise InputError(msg)
        if self.ros == "ros1":
            conn = self._writer.add_connection(
                spec.name,
                spec.msgtype,
                typestore=self.typestore,
                callerid="/anomap",
                latching=1 if spec.latched else 0,
            )
        else:
            conn = self._writer.add_connection(
                spec.name,
                spec.msgtype,
                typestore=self.typestore,
                offered_qos_profiles=[_qos(latched=spec.latched)],
            )
        self._connections[spec.name] = conn

    def _write(self, spec: TopicSpec, record: SensorRecord, log_ns: int) -> None:
        msg = encode_record(
            record,
            typestore=self.typestore,
            msgtype=spec.msgtype,
            seq=spec.count,
            layout=spec.layout,
        )
        self._writer.write(
            self._connections[spec.name], log_ns, serialize(msg, spec.msgtype, self.typestore)
        )

    def _finish(self) -> None:
        self._writer.close()

    def _abort(self) -> None:
        self._writer.abort()


def _qos(*, latched: bool) -> Qos:
    """The offered QoS `ros2 bag record` stores: reliable; transient-local when latched."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    infinite = QosTime(_INFINITE_SEC, _INFINITE_NSEC)
    return Qos(
        history=QosHistory.KEEP_LAST if latched else QosHistory.UNKNOWN,
        depth=1 if latched else 0,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        deadline=infinite,
        lifespan=infinite,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite,
        avoid_ros_namespace_conventions=False,
    )


def open_writer(
    path: Path | str, *, format: RecordingFormat, overwrite: bool = False
) -> RecordingWriter:
    """A writer for a new recording at ``path``; use it as a context manager.

    format: ``ros1`` (a ``.bag`` file), ``ros2-sqlite3`` / ``ros2-mcap`` (a rosbag2 folder),
        ``folder`` (anomap's plain folder layout, docs/folder-format.md).
    Raises InputError when ``path`` exists and ``overwrite`` is False.
    """
    if format == "folder":
        return FolderWriter(path, overwrite=overwrite)
    if format in ("ros1", "ros2-sqlite3", "ros2-mcap"):
        return RosbagWriter(path, format=format, overwrite=overwrite)
    msg = f"unknown recording format {format!r}; use one of {', '.join(WRITER_FORMATS)}"
    raise InputError(msg)
