"""The anomap folder recording: one folder per sensor stream, files named by stamp.

A folder recording is what a user can make without ROS: LiDAR sweeps as ``<stamp_ns>.ply``,
images as ``<stamp_ns>.png``/``.tiff``, IMU and ambient readings as CSV, odometry as TUM, and the
calibration in YAML. The layout is documented for users in ``docs/folder-format.md``;
:class:`FolderRecording` reads it through the same :class:`~anomap.core.recording.Recording`
protocol as a bag, and :class:`FolderWriter` (``open_writer(path, format="folder")``) writes it.

Topics: each sensor of ``recording.yaml`` is one topic (``topic:``, default ``/<sensor>``).
CameraInfo is synthesised from ``calibration.yaml`` once per image, on ``camera_info_topic``
(default: ``/ns/camera_info`` beside ``/ns/<image>``, ``/<sensor>/camera_info`` for a top-level
topic), and the static transforms become one latched TFMessage on ``/tf_static``, so resolving a
rig works on a folder exactly as on a bag. A folder keeps no per-message log time: a
message's log time is its stamp plus the sensor's ``log_delay_ns`` (default 0), and the sensors'
streams are merged in that order.
"""

from __future__ import annotations

import csv
import dataclasses
import heapq
import os
import re
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import IO, Any, Final, Literal

import numpy as np
import yaml
from numpy.typing import NDArray

from anomap.config.loading import parse_yaml, yaml_error_text
from anomap.core.pointcloud import PointCloud
from anomap.core.recording import (
    Damage,
    Message,
    ProgressCallback,
    RecordingFormat,
    StampEntry,
    TopicInfo,
)
from anomap.core.records import (
    CameraInfoRecord,
    ImageRecord,
    ImuRecord,
    ScalarRecord,
    ScanRecord,
    SensorRecord,
    TransformRecord,
    TransformsRecord,
)
from anomap.core.transforms import T_from_translation_quat, translation_quat_from_T
from anomap.errors import (
    AnomapError,
    DamagedRecordingWarning,
    DataQualityWarning,
    DecodeError,
    FormatError,
    InputError,
    RecordingError,
    warn_once,
)
from anomap.io.images import check_npy_header, read_image_file
from anomap.io.pointcloud import read_point_cloud, write_point_cloud
from anomap.io.recording.encode import (
    CAMERA_INFO,
    IMAGE,
    IMU,
    ODOMETRY,
    POINTCLOUD2,
    RELATIVE_HUMIDITY,
    TEMPERATURE,
    TF_MESSAGE,
    TRANSFORM_STAMPED,
    check_record,
)
from anomap.io.recording.writer_base import RecordingWriter, TopicSpec

FOLDER_FORMAT: Final = "anomap-folder"
FOLDER_VERSION: Final = 1
MANIFEST = "recording.yaml"
CALIBRATION = "calibration.yaml"
TF_STATIC_TOPIC = "/tf_static"

#: Kinds of camera sensors; ``camera`` is any image stream (what the writer uses), the rig tells
#: what it measures.
CAMERA_FOLDER_KINDS: Final = frozenset({"camera", "rgb", "depth", "thermal", "acoustic"})

#: Message type each sensor kind is offered as.
MSGTYPE_BY_KIND: Mapping[str, str] = {
    "lidar": POINTCLOUD2,
    **dict.fromkeys(CAMERA_FOLDER_KINDS, IMAGE),
    "imu": IMU,
    "env_temperature": TEMPERATURE,
    "env_humidity": RELATIVE_HUMIDITY,
    "odometry": ODOMETRY,
    "tf": TF_MESSAGE,
}
KIND_BY_MSGTYPE: Mapping[str, str] = {
    POINTCLOUD2: "lidar",
    IMAGE: "camera",
    IMU: "imu",
    TEMPERATURE: "env_temperature",
    RELATIVE_HUMIDITY: "env_humidity",
    ODOMETRY: "odometry",
    TF_MESSAGE: "tf",
    TRANSFORM_STAMPED: "tf",
}

LIDAR_EXTENSIONS: Final = (".ply", ".pcd", ".las", ".laz", ".e57")
IMAGE_EXTENSIONS: Final = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".npy")

IMU_COLUMNS: Final = ("stamp_ns", "wx", "wy", "wz", "ax", "ay", "az", "qx", "qy", "qz", "qw")
TEMPERATURE_COLUMNS: Final = ("stamp_ns", "temperature_c", "variance")
HUMIDITY_COLUMNS: Final = ("stamp_ns", "relative_humidity", "variance")
TF_COLUMNS: Final = (
    "message",
    "stamp_ns",
    "parent_frame",
    "child_frame",
    "x",
    "y",
    "z",
    "qx",
    "qy",
    "qz",
    "qw",
)
CSV_COLUMNS: Mapping[str, tuple[str, ...]] = {
    "imu": IMU_COLUMNS,
    "env_temperature": TEMPERATURE_COLUMNS,
    "env_humidity": HUMIDITY_COLUMNS,
    "tf": TF_COLUMNS,
}

_STAMP_RE = re.compile(r"^-?[0-9]+$")
_NAME_RE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True, slots=True)
class FolderSensor:
    """One sensor stream of a folder recording, as ``recording.yaml`` describes it.

    files: path relative to the recording: a folder (``lidar/``) for LiDAR and cameras, a file
        (``imu.csv``, ``odometry.tum``) for the others.
    frame_id: the header frame of its messages (the parent frame for odometry).
    """

    name: str
    kind: str
    topic: str
    frame_id: str
    files: str
    msgtype: str
    encoding: str | None = None
    camera_info_topic: str | None = None
    child_frame_id: str | None = None
    log_delay_ns: int = 0

    @property
    def is_camera(self) -> bool:
        return self.kind in CAMERA_FOLDER_KINDS

    @property
    def is_file_per_message(self) -> bool:
        return self.kind == "lidar" or self.is_camera


def default_camera_info_topic(sensor: str, image_topic: str) -> str:
    """``/ns/image_raw`` -> ``/ns/camera_info`` (image_transport's convention); a top-level
    ``/cam`` -> ``/cam/camera_info``."""
    head = image_topic.rsplit("/", 1)[0]
    return f"{head}/camera_info" if head else f"{image_topic}/camera_info"


def _default_files(name: str, kind: str) -> str:
    if kind == "lidar" or kind in CAMERA_FOLDER_KINDS:
        return f"{name}/"
    if kind == "odometry":
        return f"{name}.tum"
    return f"{name}.csv"


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Entry:
    """One message of a stream before it is loaded: the loader reads the file on demand."""

    stamp_ns: int
    topic: str
    size_bytes: int
    has_header: bool
    load: Callable[[], SensorRecord]


@dataclass(slots=True)
class _Calibration:
    cameras: dict[str, CameraInfoRecord] = field(default_factory=dict)
    static: list[TransformRecord] = field(default_factory=list)
    stamp_ns: int | None = None


class FolderRecording:
    """A folder recording (docs/folder-format.md) read through the Recording protocol.

    Files are listed when the recording is opened and read one at a time while iterating;
    streams of all sensors are merged by stamp.
    """

    format: RecordingFormat = "folder"

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        manifest = self.path / MANIFEST
        if not manifest.is_file():
            what = "folder" if self.path.is_dir() else "path"
            msg = (
                f"{self.path} is not an anomap folder recording: the {what} has no {MANIFEST}. "
                f"A folder recording needs {MANIFEST} (format: {FOLDER_FORMAT}, version: "
                f"{FOLDER_VERSION}, sensors: ...) and one folder or file per sensor; see "
                "docs/folder-format.md"
            )
            raise RecordingError(msg)
        self.base_frame, self.sensors = _load_manifest(manifest)
        self.calibration = _load_calibration(self.path / CALIBRATION, self.sensors)
        self._damage: Damage | None = None
        self._topics: dict[str, TopicInfo] | None = None
        self._files: dict[str, list[tuple[int, str]]] = {}
        skipped: list[str] = []
        for sensor in self.sensors:
            if sensor.is_file_per_message:
                self._files[sensor.name] = _list_stamped_files(self.path, sensor, skipped)
            elif not (self.path / sensor.files).is_file():
                msg = (
                    f"sensor {sensor.name!r} of {self.path}: {sensor.files} is missing; add the "
                    f"file or remove the sensor from {MANIFEST}"
                )
                raise RecordingError(msg)
        if skipped:
            example = ", ".join(skipped[:3])
            msg = (
                f"{len(skipped)} file(s) in {self.path} are not named <stamp_ns>.<ext> with a "
                f"supported extension and were skipped (e.g. {example}); rename them or move "
                "them out of the sensor folders"
            )
            warnings.warn(msg, DataQualityWarning, stacklevel=2)

    # -- Recording protocol -----------------------------------------------------------------

    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name; counts from the file listings and CSV rows."""
        if self._topics is None:
            self._topics = self._count_topics()
        return dict(self._topics)

    def scan_stamps(
        self, topics: Iterable[str] | None = None, *, progress: ProgressCallback | None = None
    ) -> Iterator[StampEntry]:
        """Every message's stamp (file names and CSV stamp columns; no file is decoded)."""
        total, entries = self._merged(topics)
        return self._scan(total, entries, progress)

    def _scan(
        self, total: int, entries: Iterator[_Logged], progress: ProgressCallback | None
    ) -> Iterator[StampEntry]:
        for done, (log_ns, e) in enumerate(entries, start=1):
            yield StampEntry(e.topic, e.stamp_ns, log_ns, e.size_bytes, e.has_header)
            if progress is not None:
                progress(done, total)

    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        progress: ProgressCallback | None = None,
        on_error: Literal["raise", "skip"] = "raise",
    ) -> Iterator[Message]:
        """Decoded messages in stamp order.

        on_error: a file that cannot be read (truncated, not an image) raises DecodeError
            ("raise"), or is left out ("skip"), with one DamagedRecordingWarning per topic at
            the end; either way :attr:`damage` names the first one.
        """
        total, entries = self._merged(topics)
        return self._messages(total, entries, progress, on_error)

    def _messages(
        self,
        total: int,
        entries: Iterator[_Logged],
        progress: ProgressCallback | None,
        on_error: Literal["raise", "skip"],
    ) -> Iterator[Message]:
        msgtypes = {name: info.msgtype for name, info in self.topics().items()}
        read = 0
        last_good = 0
        skipped: dict[str, tuple[int, str]] = {}
        for done, (log_ns, e) in enumerate(entries, start=1):
            try:
                record = e.load()
            except (AnomapError, OSError, ValueError) as err:
                reason = (
                    f"cannot read the {e.topic} message of stamp {e.stamp_ns} in {self.path}: {err}"
                )
                if self._damage is None:
                    self._damage = Damage(reason, last_good, read)
                if on_error == "raise":
                    msg = f"{reason}; replace or delete the file, or read with on_error='skip'"
                    raise DecodeError(msg) from err
                count, first = skipped.get(e.topic, (0, reason))
                skipped[e.topic] = (count + 1, first)
            else:
                read += 1
                last_good = e.stamp_ns
                yield Message(e.topic, msgtypes[e.topic], log_ns, record)
            if progress is not None:
                progress(done, total)
        for topic, (count, first) in sorted(skipped.items()):
            msg = f"left out {count} unreadable message(s) of {topic} (first: {first})"
            # once per damaged file, however many stages (and workers) read the topic
            warn_once(msg, DamagedRecordingWarning, key=f"{self.path}: {first}", stacklevel=2)

    @property
    def damage(self) -> Damage | None:
        return self._damage

    def __enter__(self) -> FolderRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    # -- streams ----------------------------------------------------------------------------

    def _count_topics(self) -> dict[str, TopicInfo]:
        out: dict[str, TopicInfo] = {}
        first_stamps: list[int] = []
        for sensor in self.sensors:
            if sensor.is_file_per_message:
                stamps = [s for s, _ in self._files[sensor.name]]
                count = len(stamps)
                start, end = (stamps[0], stamps[-1]) if stamps else (0, 0)
            else:
                count, start, end = _csv_extent(self.path / sensor.files, sensor)
            if count:
                first_stamps.append(start)
            if count:
                start, end = start + sensor.log_delay_ns, end + sensor.log_delay_ns
            out[sensor.topic] = TopicInfo(sensor.topic, sensor.msgtype, count, start, end)
            if sensor.is_camera and sensor.name in self.calibration.cameras:
                info_topic = self._camera_info_topic(sensor)
                out[info_topic] = TopicInfo(info_topic, CAMERA_INFO, count, start, end)
        if self.calibration.static:
            stamp = self._static_stamp(first_stamps)
            out[TF_STATIC_TOPIC] = TopicInfo(TF_STATIC_TOPIC, TF_MESSAGE, 1, stamp, stamp)
        return out

    def _static_stamp(self, first_stamps: list[int]) -> int:
        if self.calibration.stamp_ns is not None:
            return self.calibration.stamp_ns
        return min(first_stamps) if first_stamps else 0

    def _camera_info_topic(self, sensor: FolderSensor) -> str:
        return sensor.camera_info_topic or default_camera_info_topic(sensor.name, sensor.topic)

    def _merged(self, topics: Iterable[str] | None) -> tuple[int, Iterator[_Logged]]:
        infos = self.topics()
        if topics is None:
            wanted = set(infos)
        else:
            wanted = {topics} if isinstance(topics, str) else set(topics)
            if unknown := sorted(wanted - infos.keys()):
                msg = (
                    f"{self.path} has no topic {', '.join(unknown)}; its topics are "
                    f"{', '.join(infos) or 'none'}"
                )
                raise RecordingError(msg)
        total = sum(infos[t].count for t in wanted)
        streams: list[Iterator[_Logged]] = []
        if TF_STATIC_TOPIC in wanted and self.calibration.static:
            stamp = infos[TF_STATIC_TOPIC].log_start_ns
            streams.append(iter([(stamp, self._tf_static_entry(stamp))]))
        for sensor in self.sensors:
            info_topic = (
                self._camera_info_topic(sensor)
                if sensor.is_camera and sensor.name in self.calibration.cameras
                else None
            )
            with_info = info_topic is not None and info_topic in wanted
            if sensor.topic in wanted or with_info:
                entries = self._sensor_entries(
                    sensor, sensor.topic in wanted, info_topic, with_info
                )
                streams.append(_logged(entries, sensor.log_delay_ns))
        # heapq.merge keeps equal log times in stream order: tf_static first, then the
        # manifest's order, and a CameraInfo right before its image.
        return total, heapq.merge(*streams, key=lambda item: item[0])

    def _tf_static_entry(self, stamp_ns: int) -> _Entry:
        transforms = tuple(
            t if t.stamp_ns >= 0 else dataclasses.replace(t, stamp_ns=stamp_ns)
            for t in self.calibration.static
        )
        record = TransformsRecord(stamp_ns, transforms)
        return _Entry(stamp_ns, TF_STATIC_TOPIC, 0, False, lambda: record)

    def _sensor_entries(
        self, sensor: FolderSensor, with_data: bool, info_topic: str | None, with_info: bool
    ) -> Iterator[_Entry]:
        if sensor.is_file_per_message:
            folder = self.path / sensor.files
            load_file = _load_scan if sensor.kind == "lidar" else _load_image
            template = self.calibration.cameras.get(sensor.name)
            for stamp, name in self._files[sensor.name]:
                if with_info and info_topic is not None and template is not None:
                    yield _Entry(stamp, info_topic, 0, True, _camera_info_at(template, stamp))
                if with_data:
                    path = folder / name
                    size = _size(path)
                    yield _Entry(
                        stamp, sensor.topic, size, True, _bind(load_file, sensor, path, stamp)
                    )
            return
        if sensor.kind == "odometry":
            yield from _tum_entries(self.path / sensor.files, sensor)
        else:
            yield from _csv_entries(self.path / sensor.files, sensor)


#: (log_ns, entry): what the merged stream yields.
_Logged = tuple[int, _Entry]


def _logged(entries: Iterator[_Entry], delay_ns: int) -> Iterator[_Logged]:
    for e in entries:
        yield e.stamp_ns + delay_ns, e


def _bind(
    load: Callable[[FolderSensor, Path, int], SensorRecord],
    sensor: FolderSensor,
    path: Path,
    stamp: int,
) -> Callable[[], SensorRecord]:
    return lambda: load(sensor, path, stamp)


def _camera_info_at(template: CameraInfoRecord, stamp: int) -> Callable[[], SensorRecord]:
    def make() -> SensorRecord:
        return CameraInfoRecord(
            stamp,
            template.frame_id,
            template.width,
            template.height,
            template.distortion_model,
            template.D.copy(),
            template.K.copy(),
            template.R.copy(),
            template.P.copy(),
        )

    return make


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _list_stamped_files(
    root: Path, sensor: FolderSensor, skipped: list[str]
) -> list[tuple[int, str]]:
    folder = root / sensor.files
    if not folder.is_dir():
        msg = (
            f"sensor {sensor.name!r} of {root}: folder {sensor.files} is missing; create it or "
            f"remove the sensor from {MANIFEST}"
        )
        raise RecordingError(msg)
    allowed = LIDAR_EXTENSIONS if sensor.kind == "lidar" else IMAGE_EXTENSIONS
    out: list[tuple[int, str]] = []
    seen: dict[int, str] = {}
    with os.scandir(folder) as it:
        for entry in it:
            name = entry.name
            if name.startswith("."):
                continue
            stem, dot, ext = name.partition(".")
            if not _STAMP_RE.match(stem) or not dot or f".{ext.lower()}" not in allowed:
                skipped.append(f"{sensor.files.rstrip('/')}/{name}")
                continue
            stamp = int(stem)
            if stamp in seen:
                msg = (
                    f"sensor {sensor.name!r} of {root} has two files for stamp {stamp} "
                    f"({seen[stamp]}, {name}); keep one"
                )
                raise RecordingError(msg)
            seen[stamp] = name
            out.append((stamp, name))
    out.sort()
    return out


def _load_scan(sensor: FolderSensor, path: Path, stamp: int) -> SensorRecord:
    cloud = read_point_cloud(path)
    # NaN x/y/z is a driver's "no return", dropped silently as decode_pointcloud2 drops it
    keep = np.isfinite(cloud.positions).all(axis=1)
    if not bool(keep.all()):
        cloud = PointCloud(cloud.positions[keep], {k: v[keep] for k, v in cloud.fields.items()})
    return ScanRecord(stamp, sensor.frame_id, cloud)


def _load_image(sensor: FolderSensor, path: Path, stamp: int) -> SensorRecord:
    if path.suffix.lower() == ".npy":
        check_npy_header(path)
        try:
            pixels: NDArray[Any] = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as err:
            msg = f"cannot read image {path} as a .npy array ({err}); the file is damaged"
            raise FormatError(msg) from err
        encoding = sensor.encoding or _infer_encoding(pixels, path)
        return ImageRecord(stamp, sensor.frame_id, encoding, pixels)
    pixels = read_image_file(path, hint="the file is damaged or not an image")
    encoding = sensor.encoding or _infer_encoding(pixels, path)
    # Image files hold blue-green-red; the message holds the channel order its encoding names.
    if encoding in ("rgb8", "rgb16") and pixels.ndim == 3:
        pixels = np.ascontiguousarray(pixels[:, :, ::-1])
    elif encoding in ("rgba8", "rgba16") and pixels.ndim == 3:
        pixels = np.ascontiguousarray(pixels[:, :, [2, 1, 0, 3]])
    return ImageRecord(stamp, sensor.frame_id, encoding, pixels)


def _infer_encoding(pixels: NDArray[Any], path: Path) -> str:
    channels = 1 if pixels.ndim == 2 else int(pixels.shape[2])
    names = {
        ("uint8", 1): "mono8",
        ("uint8", 3): "bgr8",
        ("uint8", 4): "bgra8",
        ("uint16", 1): "16UC1",
        ("uint16", 3): "bgr16",
        ("float32", 1): "32FC1",
        ("float64", 1): "64FC1",
    }
    encoding = names.get((pixels.dtype.name, channels))
    if encoding is None:
        msg = (
            f"cannot tell the encoding of {path} ({channels} channel(s) of {pixels.dtype}); "
            f"name it with 'encoding:' in {MANIFEST}"
        )
        raise FormatError(msg)
    return encoding


# -- CSV and TUM streams -------------------------------------------------------------------


def _open_csv(
    path: Path, sensor: FolderSensor
) -> tuple[IO[str], Iterator[list[str]], dict[str, int]]:
    handle = path.open(newline="", encoding="utf-8")
    reader = csv.reader(handle)
    header = next(reader, None)
    columns = CSV_COLUMNS[sensor.kind]
    # An IMU without orientation may leave out qx..qw, a reading its variance.
    optional = {"qx", "qy", "qz", "qw"} if sensor.kind == "imu" else {"variance"}
    index = {name.strip(): i for i, name in enumerate(header or [])}
    missing = [c for c in columns if c not in index and c not in optional]
    if missing:
        handle.close()
        msg = (
            f"{path} lacks the column(s) {', '.join(missing)}; its first line must be the header "
            f"{','.join(columns)}"
        )
        raise RecordingError(msg)
    return handle, reader, index


def _parse_stamp(text: str, path: Path) -> int:
    try:
        return int(text)
    except ValueError as err:
        msg = f"{path}: stamp {text!r} is not an integer number of nanoseconds; fix the row"
        raise RecordingError(msg) from err


def _csv_rows(
    path: Path, sensor: FolderSensor
) -> Iterator[tuple[int, int, list[str], dict[str, int]]]:
    """(stamp_ns, size_bytes, cells, column index) per data row, warning once if unsorted."""
    handle, reader, index = _open_csv(path, sensor)
    stamp_col = index["stamp_ns"]
    previous: int | None = None
    warned = False
    with handle:
        for row in reader:
            if not row or not "".join(row).strip():
                continue
            stamp = _parse_stamp(row[stamp_col], path)
            if previous is not None and stamp < previous and not warned:
                warned = True
                warnings.warn(
                    f"{path} is not sorted by stamp_ns; its messages come out of order. Sort the "
                    "rows by stamp_ns",
                    DataQualityWarning,
                    stacklevel=3,
                )
            previous = stamp
            yield stamp, sum(len(c) for c in row) + len(row), row, index


def _csv_extent(path: Path, sensor: FolderSensor) -> tuple[int, int, int]:
    if sensor.kind == "odometry":
        stamps = [e.stamp_ns for e in _tum_entries(path, sensor, parse=False)]
    elif sensor.kind == "tf":
        stamps = [e.stamp_ns for e in _csv_entries(path, sensor, parse=False)]
    else:
        stamps = [stamp for stamp, _, _, _ in _csv_rows(path, sensor)]
    if not stamps:
        return 0, 0, 0
    return len(stamps), min(stamps), max(stamps)


def _floats(row: list[str], index: Mapping[str, int], names: Iterable[str]) -> NDArray[np.float64]:
    return np.array([float(row[index[n]]) for n in names], dtype=np.float64)


def _csv_entries(path: Path, sensor: FolderSensor, *, parse: bool = True) -> Iterator[_Entry]:
    if sensor.kind == "tf":
        yield from _tf_entries(path, sensor, parse=parse)
        return
    for stamp, size, row, index in _csv_rows(path, sensor):
        yield _Entry(stamp, sensor.topic, size, True, _row_loader(path, sensor, stamp, row, index))


def _row_loader(
    path: Path, sensor: FolderSensor, stamp: int, row: list[str], index: dict[str, int]
) -> Callable[[], SensorRecord]:
    def load() -> SensorRecord:
        try:
            if sensor.kind == "imu":
                q_cells = [
                    row[index[c]].strip() if c in index else "" for c in ("qx", "qy", "qz", "qw")
                ]
                q = None if not any(q_cells) else np.array([float(c) for c in q_cells])
                return ImuRecord(
                    stamp,
                    sensor.frame_id,
                    _floats(row, index, ("wx", "wy", "wz")),
                    _floats(row, index, ("ax", "ay", "az")),
                    q,
                )
            column = "temperature_c" if sensor.kind == "env_temperature" else "relative_humidity"
            return ScalarRecord(
                stamp,
                sensor.frame_id,
                float(row[index[column]]),
                float(row[index["variance"]]) if "variance" in index else 0.0,
                "temperature_c" if sensor.kind == "env_temperature" else "relative_humidity",
            )
        except (ValueError, IndexError) as err:
            msg = f"{path}: the row for stamp {stamp} has a missing or non-numeric value"
            raise FormatError(msg) from err

    return load


def _tf_entries(path: Path, sensor: FolderSensor, *, parse: bool = True) -> Iterator[_Entry]:
    """One entry per ``message`` number: its rows are the transforms of one TFMessage."""
    group: list[TransformRecord] = []
    group_key: str | None = None
    group_stamp = 0
    group_size = 0
    single = sensor.msgtype == TRANSFORM_STAMPED

    def flush() -> _Entry:
        transforms = tuple(group)
        stamp = group_stamp
        if single:
            record: SensorRecord = transforms[0]
        else:
            record = TransformsRecord(stamp, transforms)
        return _Entry(stamp, sensor.topic, group_size, single, lambda: record)

    for stamp, size, row, index in _csv_rows(path, sensor):
        key = row[index["message"]]
        if group and key != group_key:
            yield flush()
            group = []
        if not group:
            group_key, group_stamp, group_size = key, stamp, 0
        group_size += size
        if parse:
            try:
                T = T_from_translation_quat(
                    _floats(row, index, ("x", "y", "z")),
                    _floats(row, index, ("qx", "qy", "qz", "qw")),
                )
            except (ValueError, IndexError) as err:
                msg = f"{path}: the transform row for stamp {stamp} has a non-numeric value"
                raise RecordingError(msg) from err
            group.append(
                TransformRecord(
                    stamp, row[index["parent_frame"]], row[index["child_frame"]], np.asarray(T)
                )
            )
        else:
            group.append(TransformRecord(stamp, "", "", np.eye(4)))
    if group:
        yield flush()


def _parse_tum_stamp(text: str, path: Path) -> int:
    try:
        return int(Decimal(text) * 1_000_000_000)
    except InvalidOperation as err:
        msg = f"{path}: timestamp {text!r} is not a number of seconds; fix the line"
        raise RecordingError(msg) from err


def _tum_entries(path: Path, sensor: FolderSensor, *, parse: bool = True) -> Iterator[_Entry]:
    """TUM lines ``t tx ty tz qx qy qz qw``, stamps parsed exactly (not through float)."""
    parent = sensor.frame_id
    child = sensor.child_frame_id or "base_link"
    with path.open(encoding="utf-8") as handle:
        for line in handle:
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            cells = text.replace(",", " ").split()
            if len(cells) != 8:
                msg = f"{path}: TUM lines need 8 values (t tx ty tz qx qy qz qw), got {len(cells)}"
                raise RecordingError(msg)
            stamp = _parse_tum_stamp(cells[0], path)
            if not parse:
                yield _Entry(stamp, sensor.topic, len(line), True, _never)
                continue
            values = np.array([float(c) for c in cells[1:]], dtype=np.float64)
            T = np.asarray(T_from_translation_quat(values[:3], values[3:]))
            record = TransformRecord(stamp, parent, child, T)
            yield _Entry(stamp, sensor.topic, len(line), True, _const(record))


def _const(record: SensorRecord) -> Callable[[], SensorRecord]:
    return lambda: record


def _never() -> SensorRecord:
    raise AssertionError("stamp-only entry loaded")


# -- manifest and calibration -----------------------------------------------------------------


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = parse_yaml(path.read_text(encoding="utf-8"), source=str(path))
    except yaml.YAMLError as err:
        # one line: PyYAML's own text spans several and names no file
        msg = f"{path}: invalid YAML{yaml_error_text(err)}; fix the file"
        raise RecordingError(msg) from err
    except UnicodeDecodeError as err:
        msg = f"{path} is not a UTF-8 text file ({err}); fix the file"
        raise RecordingError(msg) from err
    if data is None:
        data = {}
    if not isinstance(data, dict):
        msg = f"{path} must hold a mapping (key: value lines), got {type(data).__name__}"
        raise RecordingError(msg)
    return data


def _load_manifest(path: Path) -> tuple[str, list[FolderSensor]]:
    data = _read_yaml(path)
    if data.get("format") != FOLDER_FORMAT:
        msg = f"{path}: 'format' must be {FOLDER_FORMAT!r}, got {data.get('format')!r}"
        raise RecordingError(msg)
    version = data.get("version", FOLDER_VERSION)
    if version != FOLDER_VERSION:
        msg = (
            f"{path} is folder format version {version}; this anomap reads version "
            f"{FOLDER_VERSION}. Update anomap or rewrite the recording"
        )
        raise RecordingError(msg)
    raw_sensors = data.get("sensors")
    if not isinstance(raw_sensors, dict) or not raw_sensors:
        msg = f"{path} names no sensors; add them under 'sensors:' (see docs/folder-format.md)"
        raise RecordingError(msg)
    sensors: list[FolderSensor] = []
    topics: dict[str, str] = {}
    for name, raw in raw_sensors.items():
        if not isinstance(raw, dict):
            msg = f"{path}: sensor {name!r} must be a mapping with at least 'kind:'"
            raise RecordingError(msg)
        kind = str(raw.get("kind"))
        if kind not in MSGTYPE_BY_KIND:
            msg = (
                f"{path}: sensor {name!r} has kind {kind!r}; use one of "
                f"{', '.join(sorted(MSGTYPE_BY_KIND))}"
            )
            raise RecordingError(msg)
        topic = str(raw.get("topic") or f"/{name}")
        msgtype = MSGTYPE_BY_KIND[kind]
        if kind == "tf" and raw.get("msgtype") in (TRANSFORM_STAMPED, TF_MESSAGE):
            msgtype = raw["msgtype"]
        sensor = FolderSensor(
            name=str(name),
            kind=kind,
            topic=topic,
            frame_id=str(raw.get("frame_id") or ""),
            files=str(raw.get("files") or _default_files(str(name), kind)),
            msgtype=msgtype,
            encoding=raw.get("encoding"),
            camera_info_topic=raw.get("camera_info_topic"),
            child_frame_id=raw.get("child_frame_id"),
            log_delay_ns=_int(raw.get("log_delay_ns", 0), f"log_delay_ns of {name}", path),
        )
        for t in (sensor.topic, sensor.camera_info_topic):
            if t is None:
                continue
            if not t.startswith("/"):
                msg = f"{path}: topic {t!r} of sensor {name!r} must start with '/'"
                raise RecordingError(msg)
            if t in topics or t == TF_STATIC_TOPIC:
                msg = (
                    f"{path}: topic {t} is used by sensors {topics.get(t)!r} and {name!r}; "
                    "rename one"
                )
                raise RecordingError(msg)
            topics[t] = str(name)
        sensors.append(sensor)
    return str(data.get("base_frame") or "base_link"), sensors


def _int(value: Any, what: str, path: Path) -> int:
    try:
        return int(value)
    except (TypeError, ValueError, OverflowError) as err:
        msg = f"{path}: {what} must be an integer, got {value!r}"
        raise RecordingError(msg) from err


def _matrix(values: Any, size: int, what: str, path: Path) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.size != size:
        msg = f"{path}: {what} needs {size} numbers, got {arr.size}"
        raise RecordingError(msg)
    return arr


def _camera_from_yaml(
    name: str, raw: dict[str, Any], frame_id: str, path: Path
) -> CameraInfoRecord:
    try:
        if "camera_info" in raw:
            ci = raw["camera_info"]
            return CameraInfoRecord(
                0,
                frame_id,
                int(ci["width"]),
                int(ci["height"]),
                str(ci.get("distortion_model", "plumb_bob")),
                np.asarray(ci.get("D", []), dtype=np.float64).reshape(-1),
                _matrix(ci["K"], 9, f"{name} K", path).reshape(3, 3),
                _matrix(ci.get("R", np.eye(3)), 9, f"{name} R", path).reshape(3, 3),
                _matrix(ci["P"], 12, f"{name} P", path).reshape(3, 4),
            )
        intr = raw["intrinsics"]
        width, height = int(intr["width"]), int(intr["height"])
        model = intr.get("model", "pinhole")
        if model == "fov":
            # TA-Mapping, Eq. 4: f = size / (2 tan(FOV / 2)), principal point at the centre.
            fx = width / (2.0 * np.tan(np.radians(float(intr["hfov_deg"])) / 2.0))
            fy = height / (2.0 * np.tan(np.radians(float(intr["vfov_deg"])) / 2.0))
            cx, cy = width / 2.0, height / 2.0
            dist_model, D = "plumb_bob", np.zeros(5)
        elif model == "pinhole":
            fx, fy = float(intr["fx"]), float(intr["fy"])
            cx, cy = float(intr["cx"]), float(intr["cy"])
            dist_model = str(intr.get("distortion_model", "plumb_bob"))
            D = np.asarray(intr.get("D", []), dtype=np.float64).reshape(-1)
            if dist_model == "none":
                dist_model, D = "plumb_bob", np.zeros(5)
        else:
            msg = f"{path}: camera {name!r} has intrinsics model {model!r}; use pinhole or fov"
            raise RecordingError(msg)
    except (KeyError, TypeError, ValueError, OverflowError) as err:
        msg = (
            f"{path}: camera {name!r} needs camera_info (width, height, K, P, ...) or intrinsics "
            f"(width, height, fx, fy, cx, cy); {err!r} is missing or malformed"
        )
        raise RecordingError(msg) from err
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    P = np.hstack([K, np.zeros((3, 1))])
    return CameraInfoRecord(0, frame_id, width, height, dist_model, D, K, np.eye(3), P)


def _transform_from_yaml(raw: Any, child: str | None, stamp: int, path: Path) -> TransformRecord:
    try:
        parent = str(raw["parent"])
        child_frame = str(raw.get("child") or child or "")
        t = _matrix(raw["translation"], 3, f"translation of {child_frame}", path)
        q = _matrix(raw.get("rotation_xyzw", [0, 0, 0, 1]), 4, f"rotation of {child_frame}", path)
        stamp_ns = int(raw.get("stamp_ns", stamp))
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as err:
        msg = (
            f"{path}: a static transform needs parent, translation [x, y, z] and rotation_xyzw "
            f"[x, y, z, w]; {err!r} is missing or malformed"
        )
        raise RecordingError(msg) from err
    if not child_frame:
        msg = f"{path}: a static transform from {parent} names no child frame; add 'child:'"
        raise RecordingError(msg)
    T = np.asarray(T_from_translation_quat(t, q))
    return TransformRecord(stamp_ns, parent, child_frame, T, static=True)


def _load_calibration(path: Path, sensors: list[FolderSensor]) -> _Calibration:
    calib = _Calibration()
    if not path.is_file():
        return calib
    data = _read_yaml(path)
    by_name = {s.name: s for s in sensors}
    stamp = data.get("tf_static_stamp_ns")
    calib.stamp_ns = int(stamp) if stamp is not None else None
    # -1: no stamp given; the transform takes the synthesised message's stamp.
    default_stamp = calib.stamp_ns if calib.stamp_ns is not None else -1
    for name, raw in (data.get("sensors") or {}).items():
        sensor = by_name.get(str(name))
        if sensor is None:
            msg = f"{path}: sensor {name!r} is not in {MANIFEST}; add it there or remove it here"
            raise RecordingError(msg)
        if not isinstance(raw, dict):
            msg = f"{path}: sensor {name!r} must be a mapping (camera_info/intrinsics/extrinsics)"
            raise RecordingError(msg)
        if sensor.is_camera and ("camera_info" in raw or "intrinsics" in raw):
            calib.cameras[sensor.name] = _camera_from_yaml(sensor.name, raw, sensor.frame_id, path)
        if "extrinsics" in raw:
            calib.static.append(
                _transform_from_yaml(raw["extrinsics"], sensor.frame_id, default_stamp, path)
            )
    for raw in data.get("static_transforms") or []:
        calib.static.append(_transform_from_yaml(raw, None, default_stamp, path))
    return calib


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------


def _float(x: float | np.floating[Any]) -> str:
    # repr is the shortest text that reads back as the same float64.
    return repr(float(x))


def _stamp_s(stamp_ns: int) -> str:
    if stamp_ns < 0:
        msg = f"stamp {stamp_ns} ns is before 1970; shift the stamps before writing"
        raise InputError(msg)
    return f"{stamp_ns // 1_000_000_000}.{stamp_ns % 1_000_000_000:09d}"


def _quat_xyzw(T: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    t, q = translation_quat_from_T(np.asarray(T, dtype=np.float64))
    return np.asarray(t), np.asarray(q)


@dataclass(slots=True)
class _SensorOut:
    name: str
    kind: str
    topic: str
    msgtype: str
    files: str
    frame_id: str | None = None
    encoding: str | None = None
    camera_info_topic: str | None = None
    child_frame_id: str | None = None
    handle: IO[str] | None = None
    writer: Any = None
    messages: int = 0
    warned_frame: bool = False
    delay_sum_ns: int = 0

    def manifest(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "topic": self.topic}
        if self.kind == "tf":
            out["msgtype"] = self.msgtype
        else:
            out["frame_id"] = self.frame_id or ""
        if self.encoding is not None:
            out["encoding"] = self.encoding
        if self.camera_info_topic is not None:
            out["camera_info_topic"] = self.camera_info_topic
        if self.child_frame_id is not None:
            out["child_frame_id"] = self.child_frame_id
        if self.messages and self.delay_sum_ns:
            out["log_delay_ns"] = round(self.delay_sum_ns / self.messages)
        out["files"] = self.files
        return out


class FolderWriter(RecordingWriter):
    """Writes the folder layout of docs/folder-format.md; get one from ``open_writer``.

    Sensor names (and so folder and file names) come from ``add_topic(..., sensor=...)`` or from
    the topic (``/thermal/image_raw`` -> ``thermal_image_raw``). CameraInfo topics are stored in
    calibration.yaml with the image sensor they belong to (same ``sensor=``, or the image topic in
    the same namespace), and latched TFMessages (``/tf_static``) as its static transforms. Of
    the log times only each sensor's mean delay after the stamp is kept (``log_delay_ns``):
    exact for drivers with a constant latency, like the simulator's.
    """

    format: RecordingFormat = "folder"

    def __init__(self, path: Path | str, *, overwrite: bool = False) -> None:
        super().__init__(path, overwrite=overwrite)
        self.work_path.mkdir()
        self._sensors: dict[str, _SensorOut] = {}
        self._names: set[str] = set()
        self._info_topics: dict[str, str | None] = {}
        self._info_sensor: dict[str, _SensorOut] = {}
        self._cameras: dict[str, CameraInfoRecord] = {}
        self._warned_camera: set[str] = set()
        self._static: dict[str, TransformRecord] = {}
        self._static_stamp: int | None = None
        self._static_topics: set[str] = set()

    # -- hooks ------------------------------------------------------------------------------

    def _add_topic(self, spec: TopicSpec) -> None:
        if spec.msgtype == CAMERA_INFO:
            self._info_topics[spec.name] = spec.sensor
            return
        if spec.msgtype == TF_MESSAGE and (spec.latched or spec.name == TF_STATIC_TOPIC):
            self._static_topics.add(spec.name)
            return
        name = self._sensor_name(spec)
        kind = KIND_BY_MSGTYPE[spec.msgtype]
        out = _SensorOut(name, kind, spec.name, spec.msgtype, _default_files(name, kind))
        target = self.work_path / out.files
        if out.kind == "lidar" or out.kind in CAMERA_FOLDER_KINDS:
            target.mkdir(parents=True)
        else:
            out.handle = target.open("w", newline="", encoding="utf-8")
            if kind == "odometry":
                out.handle.write("# timestamp tx ty tz qx qy qz qw\n")
            else:
                out.writer = csv.writer(out.handle, lineterminator="\n")
                out.writer.writerow(CSV_COLUMNS[kind])
        self._sensors[spec.name] = out

    def _sensor_name(self, spec: TopicSpec) -> str:
        if spec.sensor is not None:
            name = spec.sensor
            if not name or _NAME_RE.search(name) or name.startswith("."):
                msg = f"sensor name {name!r} must be letters, digits, '_', '-' or '.'"
                raise InputError(msg)
            if name in self._names:
                msg = f"sensor name {name!r} is given to two topics; give each its own"
                raise InputError(msg)
        else:
            base = _NAME_RE.sub("_", spec.name.strip("/").replace("/", "_")) or "sensor"
            name, n = base, 2
            while name in self._names:
                name, n = f"{base}_{n}", n + 1
        if name in (Path(MANIFEST).stem, Path(CALIBRATION).stem):
            name = f"{name}_sensor"
        self._names.add(name)
        return name

    def _write(self, spec: TopicSpec, record: SensorRecord, log_ns: int) -> None:
        check_record(record, spec.msgtype)
        if spec.name in self._static_topics:
            self._write_static(record)
            return
        if spec.name in self._info_topics:
            assert isinstance(record, CameraInfoRecord)
            self._write_camera_info(spec, record)
            return
        out = self._sensors[spec.name]
        out.delay_sum_ns += log_ns - record.stamp_ns
        if isinstance(record, ScanRecord):
            self._set_frame(out, record.frame_id)
            self._write_scan(out, record)
        elif isinstance(record, ImageRecord):
            self._set_frame(out, record.frame_id)
            self._write_image(out, record)
        elif isinstance(record, ImuRecord):
            self._set_frame(out, record.frame_id)
            q = record.orientation_xyzw
            q_cells = ["", "", "", ""] if q is None else [_float(v) for v in np.asarray(q)]
            out.writer.writerow(
                [
                    str(record.stamp_ns),
                    *(_float(v) for v in np.asarray(record.angular_velocity_rad_s)),
                    *(_float(v) for v in np.asarray(record.linear_acceleration_m_s2)),
                    *q_cells,
                ]
            )
        elif isinstance(record, ScalarRecord):
            self._set_frame(out, record.frame_id)
            out.writer.writerow(
                [str(record.stamp_ns), _float(record.value), _float(record.variance)]
            )
        elif out.kind == "odometry":
            assert isinstance(record, TransformRecord)
            self._set_frame(out, record.parent_frame)
            if out.child_frame_id is None:
                out.child_frame_id = record.child_frame
            elif record.child_frame != out.child_frame_id:
                msg = (
                    f"odometry topic {out.topic} changed child frame from {out.child_frame_id} "
                    f"to {record.child_frame}; a folder keeps one per odometry sensor"
                )
                raise InputError(msg)
            t, q = _quat_xyzw(record.T_parent_child)
            assert out.handle is not None
            out.handle.write(
                " ".join([_stamp_s(record.stamp_ns), *(_float(v) for v in (*t, *q))]) + "\n"
            )
        else:
            transforms = record.transforms if isinstance(record, TransformsRecord) else (record,)
            for tr in transforms:
                assert isinstance(tr, TransformRecord)
                t, q = _quat_xyzw(tr.T_parent_child)
                out.writer.writerow(
                    [
                        str(out.messages),
                        str(tr.stamp_ns),
                        tr.parent_frame,
                        tr.child_frame,
                        *(_float(v) for v in (*t, *q)),
                    ]
                )
        out.messages += 1

    def _set_frame(self, out: _SensorOut, frame_id: str) -> None:
        if out.frame_id is None:
            out.frame_id = frame_id
        elif frame_id != out.frame_id and not out.warned_frame:
            out.warned_frame = True
            warnings.warn(
                f"topic {out.topic} changed frame_id from {out.frame_id!r} to {frame_id!r}; a "
                f"folder recording keeps one frame per sensor, so it reads back as "
                f"{out.frame_id!r}",
                DataQualityWarning,
                stacklevel=4,
            )

    def _stamp_file(self, out: _SensorOut, stamp_ns: int, ext: str) -> Path:
        path = self.work_path / out.files / f"{stamp_ns}{ext}"
        if any((path.with_suffix(e)).exists() for e in (*LIDAR_EXTENSIONS, *IMAGE_EXTENSIONS)):
            msg = (
                f"topic {out.topic} has two messages with stamp {stamp_ns}; a folder recording "
                "names files by stamp, so stamps must be unique per sensor"
            )
            raise InputError(msg)
        return path

    def _write_scan(self, out: _SensorOut, record: ScanRecord) -> None:
        write_point_cloud(self._stamp_file(out, record.stamp_ns, ".ply"), record.cloud)

    def _write_image(self, out: _SensorOut, record: ImageRecord) -> None:
        if out.encoding is None:
            out.encoding = record.encoding
        elif record.encoding != out.encoding:
            msg = (
                f"topic {out.topic} changed encoding from {out.encoding} to {record.encoding}; "
                "a folder recording keeps one encoding per camera: write it to another topic"
            )
            raise InputError(msg)
        pixels = np.asarray(record.pixels)
        ext = _image_extension(pixels)
        path = self._stamp_file(out, record.stamp_ns, ext)
        if ext == ".npy":
            np.save(path, pixels, allow_pickle=False)
            return
        import cv2

        if record.encoding in ("rgb8", "rgb16"):
            pixels = np.ascontiguousarray(pixels[:, :, ::-1])
        elif record.encoding in ("rgba8", "rgba16"):
            pixels = np.ascontiguousarray(pixels[:, :, [2, 1, 0, 3]])
        if not cv2.imwrite(str(path), pixels):
            msg = f"cannot write image {path}; check free disk space"
            raise InputError(msg)

    def _write_camera_info(self, spec: TopicSpec, record: CameraInfoRecord) -> None:
        out = self._info_sensor.get(spec.name)
        if out is None:
            out = self._pair_camera_info(spec)
            self._info_sensor[spec.name] = out
            out.camera_info_topic = spec.name
        first = self._cameras.get(out.name)
        if first is None:
            self._cameras[out.name] = record
        elif not _same_camera(first, record) and out.name not in self._warned_camera:
            self._warned_camera.add(out.name)
            warnings.warn(
                f"CameraInfo on {spec.name} changed during the recording; a folder recording "
                "keeps one calibration per camera (the first)",
                DataQualityWarning,
                stacklevel=4,
            )

    def _pair_camera_info(self, spec: TopicSpec) -> _SensorOut:
        cameras = [s for s in self._sensors.values() if s.kind in CAMERA_FOLDER_KINDS]
        hint = self._info_topics.get(spec.name)
        if hint is not None:
            match = [s for s in cameras if s.name == hint]
        else:
            namespace = spec.name.rsplit("/", 1)[0]
            match = [
                s for s in cameras if s.topic.rsplit("/", 1)[0] == namespace or s.topic == namespace
            ]
        if len(match) != 1:
            msg = (
                f"cannot tell which image topic CameraInfo {spec.name} belongs to "
                f"({len(match)} candidates); add the image topic first and pass the same "
                "sensor= to both add_topic calls"
            )
            raise InputError(msg)
        return match[0]

    def _write_static(self, record: SensorRecord) -> None:
        transforms = record.transforms if isinstance(record, TransformsRecord) else (record,)
        if self._static_stamp is None:
            self._static_stamp = record.stamp_ns
        for tr in transforms:
            assert isinstance(tr, TransformRecord)
            self._static[tr.child_frame] = tr

    def _finish(self) -> None:
        self._close_handles()
        if not self._sensors:
            msg = "a folder recording needs at least one sensor topic; add one before closing"
            raise InputError(msg)
        manifest: dict[str, Any] = {"format": FOLDER_FORMAT, "version": FOLDER_VERSION}
        # The base frame is the root of the static tree, when there is exactly one.
        parents = {t.parent_frame for t in self._static.values()}
        children = {t.child_frame for t in self._static.values()}
        roots = sorted(parents - children)
        if len(roots) == 1:
            manifest["base_frame"] = roots[0]
        manifest["sensors"] = {s.name: s.manifest() for s in self._sensors.values()}
        _dump_yaml(self.work_path / MANIFEST, manifest)
        calibration: dict[str, Any] = {}
        if self._static_stamp is not None:
            calibration["tf_static_stamp_ns"] = self._static_stamp
        if self._cameras:
            calibration["sensors"] = {
                name: {"camera_info": _camera_yaml(info)} for name, info in self._cameras.items()
            }
        if self._static:
            calibration["static_transforms"] = [_transform_yaml(t) for t in self._static.values()]
        if calibration:
            _dump_yaml(self.work_path / CALIBRATION, calibration)

    def _abort(self) -> None:
        self._close_handles()

    def _close_handles(self) -> None:
        for out in self._sensors.values():
            if out.handle is not None:
                out.handle.close()
                out.handle = None


def _image_extension(pixels: NDArray[Any]) -> str:
    """PNG for 8/16-bit images of 1, 3 or 4 channels, float32 TIFF for one channel, else npy:
    all lossless."""
    if pixels.ndim == 2 or (pixels.ndim == 3 and pixels.shape[2] in (3, 4)):
        if pixels.dtype in (np.uint8, np.uint16):
            return ".png"
        if pixels.dtype == np.float32 and pixels.ndim == 2:
            return ".tiff"
    return ".npy"


def _same_camera(a: CameraInfoRecord, b: CameraInfoRecord) -> bool:
    return (
        (a.width, a.height, a.distortion_model) == (b.width, b.height, b.distortion_model)
        and np.array_equal(a.D, b.D)
        and np.array_equal(a.K, b.K)
        and np.array_equal(a.R, b.R)
        and np.array_equal(a.P, b.P)
    )


def _floats_list(values: NDArray[np.float64]) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)]


def _camera_yaml(info: CameraInfoRecord) -> dict[str, Any]:
    return {
        "width": int(info.width),
        "height": int(info.height),
        "distortion_model": info.distortion_model,
        "D": _floats_list(info.D),
        "K": _floats_list(info.K),
        "R": _floats_list(info.R),
        "P": _floats_list(info.P),
    }


def _transform_yaml(tr: TransformRecord) -> dict[str, Any]:
    t, q = _quat_xyzw(tr.T_parent_child)
    return {
        "parent": tr.parent_frame,
        "child": tr.child_frame,
        "translation": _floats_list(t),
        "rotation_xyzw": _floats_list(q),
        "stamp_ns": int(tr.stamp_ns),
    }


def _dump_yaml(path: Path, data: dict[str, Any]) -> None:
    # Flow style for number lists keeps K, P and quaternions on one line each.
    class _Dumper(yaml.SafeDumper):
        pass

    def _list(dumper: yaml.SafeDumper, value: list[Any]) -> yaml.Node:
        flow = all(isinstance(v, int | float) for v in value)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=flow)

    _Dumper.add_representer(list, _list)
    with path.open("w", encoding="utf-8") as handle:
        yaml.dump(data, handle, Dumper=_Dumper, sort_keys=False, allow_unicode=True)
