"""The writer protocol every recording writer implements (:class:`RecordingWriter`) and the
topics it is given (:class:`TopicSpec`); the writers are in writer.py (ROS bags) and folder.py.

A module of its own so folder.py can subclass it without importing writer.py, which picks the
folder writer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from anomap.core.recording import RecordingFormat
from anomap.core.records import SensorRecord
from anomap.errors import InputError
from anomap.io.atomic import StagedOutputDir
from anomap.io.recording.encode import LayoutName, PointLayout, check_msgtype

if TYPE_CHECKING:
    from types import TracebackType


@dataclass(slots=True)
class TopicSpec:
    """A topic added to a writer: its type, QoS, PointCloud2 layout and counters."""

    name: str
    msgtype: str
    latched: bool
    layout: PointLayout | LayoutName
    sensor: str | None
    count: int = 0


class RecordingWriter:
    """Base of the writers: topic bookkeeping, staging folder, atomic commit. Use ``with``.

    path: the final recording path (a ``.bag`` file for ROS 1, a folder otherwise).
    """

    format: RecordingFormat

    def __init__(self, path: Path | str, *, overwrite: bool = False) -> None:
        self.path = Path(path)
        self.overwrite = overwrite
        if self.path.exists() and not overwrite:
            msg = (
                f"{self.path} exists already; pass overwrite=True (CLI: --overwrite) to replace "
                "it, or choose another path"
            )
            raise InputError(msg)
        try:
            self._stage = StagedOutputDir(
                self.path,
                prefix=f"{self.path.name}.partial-",
                entry=self.path.name,
                check=None if overwrite else self._refuse,
            )
        except OSError as err:
            msg = f"cannot create {self.path}: {err.strerror}; check the folder and its permissions"
            raise InputError(msg) from err
        #: Where the recording is built; renamed onto ``path`` by :meth:`close`.
        self.work_path = self._stage.path / self.path.name
        self.topics: dict[str, TopicSpec] = {}
        self._done = False

    # -- topics and messages ----------------------------------------------------------------

    def add_topic(
        self,
        name: str,
        msgtype: str,
        *,
        latched: bool = False,
        layout: PointLayout | LayoutName = "generic",
        sensor: str | None = None,
    ) -> None:
        """Declare a topic before writing to it.

        msgtype: ROS 1 or ROS 2 spelling (``sensor_msgs/Image``, ``sensor_msgs/msg/Image``).
        latched: ROS 1 ``latching=1``; ROS 2 transient-local durability (``/tf_static``).
        layout: PointCloud2 byte layout (``"velodyne"``, ``"ouster"``, ``"generic"``, or a
            :class:`~anomap.io.recording.encode.PointLayout`).
        sensor: folder recordings only: the sensor (and file folder) name; default derived from
            the topic (see docs/folder-format.md). Bags ignore it.
        """
        self._check_open()
        if not name.startswith("/"):
            msg = f"topic {name!r} must start with '/', e.g. '/{name}'"
            raise InputError(msg)
        if name in self.topics:
            msg = f"topic {name} was added twice; add each topic once"
            raise InputError(msg)
        spec = TopicSpec(name, check_msgtype(msgtype), latched, layout, sensor)
        self._add_topic(spec)
        self.topics[name] = spec

    def write(self, topic: str, record: SensorRecord, *, log_ns: int | None = None) -> None:
        """Write one record to a topic.

        log_ns: the recorder's log time; default the record's stamp. Real drivers publish after
            the sensor stamp, so callers that mimic them pass a later time.
        """
        self._check_open()
        spec = self.topics.get(topic)
        if spec is None:
            msg = f"topic {topic} was not added; call add_topic({topic!r}, msgtype) first"
            raise InputError(msg)
        self._write(spec, record, record.stamp_ns if log_ns is None else int(log_ns))
        spec.count += 1

    # -- lifecycle --------------------------------------------------------------------------

    def close(self) -> Path:
        """Finish the recording and move it onto :attr:`path`; returns the path."""
        if self._done:
            return self.path
        try:
            self._finish()
            self._commit()
        except BaseException:
            self.abort()
            raise
        self._done = True
        return self.path

    def abort(self) -> None:
        """Drop everything written so far; the target path is left as it was."""
        if self._done:
            return
        self._done = True
        try:
            self._abort()
        finally:
            self._stage.discard()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def _commit(self) -> None:
        self._stage.publish()

    def _refuse(self, path: Path) -> None:
        msg = (
            f"{path} appeared while writing; pass overwrite=True to replace it, "
            "or choose another path"
        )
        raise InputError(msg)

    def _check_open(self) -> None:
        if self._done:
            msg = f"the writer for {self.path} is closed; open a new one to write more"
            raise InputError(msg)

    # -- format hooks -------------------------------------------------------------------------

    def _add_topic(self, spec: TopicSpec) -> None:
        raise NotImplementedError

    def _write(self, spec: TopicSpec, record: SensorRecord, log_ns: int) -> None:
        raise NotImplementedError

    def _finish(self) -> None:
        raise NotImplementedError

    def _abort(self) -> None:
        """Release open files before the staging folder is removed."""
