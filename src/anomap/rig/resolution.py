"""A rig checked against a recording: which sensors are there, with which camera model and
extrinsics, and what is missing or wrong.

Reads only what it needs: the first message of each sensor topic and of each CameraInfo topic,
/tf_static, and /tf until every sensor frame resolves, then stops.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.camera import CameraModel, PinholeCamera
from anomap.core.recording import ProgressCallback, Recording, TopicInfo
from anomap.core.records import (
    CameraInfoRecord,
    ImageRecord,
    ScanRecord,
    TransformRecord,
    TransformsRecord,
)
from anomap.core.tf import TfTree
from anomap.core.transforms import T_from_translation_quat
from anomap.errors import AnomapError, CalibrationError, RigError
from anomap.rig.intrinsics import camera_from_intrinsics, load_intrinsics_file
from anomap.rig.model import CAMERA_KINDS, ENCODINGS_BY_UNITS, Rig, Sensor

#: What message types each sensor kind may arrive as (ROS 2 spelling).
MSGTYPES_BY_KIND: dict[str, tuple[str, ...]] = {
    **dict.fromkeys(
        ("rgb", "depth", "thermal", "acoustic"),
        ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"),
    ),
    "lidar": ("sensor_msgs/msg/PointCloud2",),
    "imu": ("sensor_msgs/msg/Imu",),
    "odometry": (
        "nav_msgs/msg/Odometry",
        "geometry_msgs/msg/PoseStamped",
        "geometry_msgs/msg/TransformStamped",
    ),
    "env_temperature": ("sensor_msgs/msg/Temperature",),
    "env_humidity": ("sensor_msgs/msg/RelativeHumidity",),
}
TF_TOPICS = ("/tf_static", "/tf")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"


@dataclass(frozen=True, slots=True)
class Problem:
    """Something wrong with one sensor. ``error`` stops a run; ``missing`` is reported."""

    severity: Literal["error", "missing"]
    message: str


@dataclass(frozen=True, slots=True)
class SensorResolution:
    """One rig sensor as found in the recording.

    T_base_sensor: (4, 4) float64, ``p_base = T_base_sensor @ p_sensor``, or None if unresolved.
    """

    name: str
    kind: str
    topic: str
    msgtype: str | None
    count: int
    frame_id: str | None
    encoding: str | None
    image_size: tuple[int, int] | None  # (width, height)
    camera: CameraModel | None
    camera_source: str | None  # "camera_info <topic>", "rig", "file <path>"
    T_base_sensor: NDArray[np.float64] | None
    extrinsics_source: str | None  # "tf", "rig"
    problems: tuple[Problem, ...] = ()

    @property
    def found(self) -> bool:
        return self.msgtype is not None


@dataclass(frozen=True, slots=True)
class RigResolution:
    """Every sensor of the rig, resolved against one recording."""

    base_frame: str
    sensors: tuple[SensorResolution, ...]
    frames: tuple[str, ...] = field(default_factory=tuple)

    @property
    def errors(self) -> list[tuple[str, Problem]]:
        return [(s.name, p) for s in self.sensors for p in s.problems if p.severity == "error"]

    @property
    def missing(self) -> list[tuple[str, Problem]]:
        return [(s.name, p) for s in self.sensors for p in s.problems if p.severity == "missing"]

    def sensor(self, name: str) -> SensorResolution:
        return next(s for s in self.sensors if s.name == name)

    def raise_errors(self) -> None:
        """Raise the first ``error`` problem as a RigError, worded as ``anomap info --rig``
        says it. A run must stop here: past it, it would fail later with a message about a
        symptom (or not at all, and label the map with a wrong image)."""
        errors = [p.message for _, p in self.errors]
        if errors:
            more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
            raise RigError(errors[0] + more)

    def camera(
        self,
        name: str | None = None,
        *,
        kinds: tuple[str, ...] = ("rgb", "thermal"),
        option: str = "--camera",
        need_extrinsics: bool = False,
    ) -> SensorResolution:
        """The camera ``name`` (images in the recording, a camera model, and extrinsics when
        ``need_extrinsics``), or without a name the first such camera of the first of ``kinds``
        the rig has. Raises RigError naming the cameras there are (``option`` says which
        command option chose the name)."""
        usable = [
            s
            for s in self.sensors
            if s.found
            and s.count > 0
            and s.camera is not None
            and (s.T_base_sensor is not None or not need_extrinsics)
        ]
        if name is not None:
            chosen = [s for s in usable if s.name == name]
            if not chosen:
                msg = (
                    f"{option} {name!r} is not a camera with images"
                    f"{' and extrinsics' if need_extrinsics else ''} in this recording; "
                    f"cameras: {', '.join(s.name for s in usable) or 'none'}"
                )
                raise RigError(msg)
            return chosen[0]
        for kind in kinds:
            chosen = [s for s in usable if s.kind == kind]
            if chosen:
                return chosen[0]
        msg = (
            f"the rig and the recording have no {' or '.join(kinds)} camera with images"
            f"{' and extrinsics' if need_extrinsics else ''}; see anomap info RECORDING --rig"
        )
        raise RigError(msg)


def default_camera_info_topic(image_topic: str) -> str:
    """The CameraInfo topic ROS drivers publish beside an image: ``/ns/image_raw`` ->
    ``/ns/camera_info`` (image_transport's convention)."""
    return image_topic.rsplit("/", 1)[0] + "/camera_info"


@dataclass(slots=True)
class _Seen:
    first: ImageRecord | ScanRecord | None = None
    frame_id: str | None = None
    stamp_ns: int | None = None
    error: str | None = None


def _topic_problem(sensor: Sensor, name: str, topics: dict[str, TopicInfo]) -> Problem | None:
    allowed = MSGTYPES_BY_KIND[sensor.kind]
    info = topics.get(sensor.topic)
    if info is None:
        same_type = sorted(t for t, i in topics.items() if i.msgtype in allowed)
        hint = f"; topics of that type: {', '.join(same_type)}" if same_type else ""
        msg = (
            f"topic {sensor.topic} of sensor {name!r} is not in the recording{hint}; "
            f"fix sensors.{name}.topic in the rig"
        )
        return Problem("error", msg)
    if info.msgtype not in allowed:
        msg = (
            f"topic {sensor.topic} of sensor {name!r} carries {info.msgtype}, but a "
            f"{sensor.kind} sensor needs {' or '.join(allowed)}"
        )
        return Problem("error", msg)
    return None


def _check_image(name: str, sensor: Sensor, image: ImageRecord) -> list[Problem]:
    """Encoding against the rig's units, and non-finite pixels."""
    problems = []
    if image.width * image.height < 2:
        # one pixel has no extent: there is no field of view to project onto the map
        msg = (
            f"sensor {name!r} ({sensor.topic}) sends {image.width}x{image.height} images: one "
            "pixel has no field of view to project onto the map; check the driver's output "
            "size, or leave the sensor out of the rig"
        )
        problems.append(Problem("error", msg))
    units = sensor.units
    if units is not None:
        allowed = ENCODINGS_BY_UNITS[units]
        if image.encoding not in allowed:
            msg = (
                f"sensor {name!r} ({sensor.topic}) sends {image.encoding} images, which cannot "
                f"carry {sensor.kind} in {units} (expected {' or '.join(allowed)}); "
                f"set sensors.{name}.units to match the driver"
            )
            problems.append(Problem("error", msg))
    if image.pixels.dtype.kind == "f":
        bad = ~np.isfinite(image.pixels)
        nbad = int(bad.sum())
        # depth images mark "no return" with NaN (REP 117); inf never is a measurement
        tolerated = int(np.isnan(image.pixels).sum()) if sensor.kind == "depth" else 0
        if nbad - tolerated > 0:
            msg = (
                f"sensor {name!r} ({sensor.topic}) image at stamp {image.stamp_ns} has "
                f"{nbad - tolerated} NaN/inf pixels of {bad.size}; a {sensor.kind} image must "
                "hold finite values: check the driver's output encoding and scaling"
            )
            problems.append(Problem("error", msg))
    return problems


def _check_camera_size(
    name: str, camera: CameraModel, source: str, image: ImageRecord | None
) -> Problem | None:
    if image is None or (camera.width, camera.height) == (image.width, image.height):
        return None
    msg = (
        f"sensor {name!r}: images are {image.width}x{image.height} but its intrinsics "
        f"({source}) are for {camera.width}x{camera.height}; use the calibration of this "
        "resolution (or scale it) in the rig"
    )
    return Problem("error", msg)


def resolve_rig(
    recording: Recording,
    rig: Rig,
    *,
    progress: ProgressCallback | None = None,
) -> RigResolution:
    """Check ``rig`` against ``recording`` and resolve every sensor's calibration.

    Raises nothing for problems of single sensors: they are listed per sensor, with severity.
    """
    topics = recording.topics()
    problems: dict[str, list[Problem]] = {name: [] for name in rig.sensors}
    info_topic: dict[str, str | None] = {}
    for name, sensor in rig.sensors.items():
        topic_problem = _topic_problem(sensor, name, topics)
        if topic_problem is not None:
            problems[name].append(topic_problem)
        ci = sensor.camera_info_topic
        if ci is not None and ci not in topics:
            msg = (
                f"camera_info_topic {ci} of sensor {name!r} is not in the recording; fix it, or "
                "give intrinsics in the rig"
            )
            problems[name].append(Problem("error", msg))
            ci = None
        if ci is None and sensor.kind in CAMERA_KINDS and sensor.intrinsics is None:
            guess = default_camera_info_topic(sensor.topic)
            info = topics.get(guess)
            ci = guess if info is not None and info.msgtype == CAMERA_INFO_TYPE else None
        info_topic[name] = ci

    # one pass over just the topics that calibration needs, stopping when all is known
    sensor_topics = {s.topic for s in rig.sensors.values() if s.topic in topics}
    ci_topics = {t for t in info_topic.values() if t is not None}
    tf_topics = {t for t in TF_TOPICS if t in topics}
    seen: dict[str, _Seen] = {t: _Seen() for t in sensor_topics}
    infos: dict[str, CameraInfoRecord] = {}
    tree = TfTree()

    def all_known() -> bool:
        if any(s.frame_id is None and s.error is None for s in seen.values()):
            return False
        if any(t not in infos for t in ci_topics):
            return False
        for sensor in rig.sensors.values():
            entry = seen.get(sensor.topic)
            frame = sensor.frame_id or (entry.frame_id if entry else None)
            if (
                sensor.extrinsics is None
                and frame
                and not tree.can_transform(rig.base_frame, frame)
            ):
                return False
        return True

    wanted: Iterable[str] = sensor_topics | ci_topics | tf_topics
    for message in recording.messages(wanted, progress=progress):
        record = message.record
        if isinstance(record, TransformsRecord):
            for t in record.transforms:
                tree.add(t)
        elif isinstance(record, TransformRecord) and message.topic in tf_topics:
            tree.add(record)
        if isinstance(record, CameraInfoRecord) and message.topic in ci_topics:
            infos.setdefault(message.topic, record)
        entry = seen.get(message.topic)
        if entry is not None and entry.frame_id is None:
            entry.frame_id = _frame_of(record)
            entry.stamp_ns = record.stamp_ns
            if isinstance(record, ImageRecord | ScanRecord):
                entry.first = record
        if all_known():
            break

    resolved = []
    for name, sensor in rig.sensors.items():
        entry = seen.get(sensor.topic, _Seen())
        info = topics.get(sensor.topic)
        first = entry.first
        frame = sensor.frame_id or entry.frame_id
        image = first if isinstance(first, ImageRecord) else None
        if image is not None:
            problems[name].extend(_check_image(name, sensor, image))
        if isinstance(first, ScanRecord) and len(first.cloud) == 0:
            msg = (
                f"sensor {name!r} ({sensor.topic}): the first scan has no finite points; check "
                "the driver (all returns NaN/inf)"
            )
            problems[name].append(Problem("error", msg))
        camera: CameraModel | None = None
        camera_source: str | None = None
        if sensor.kind in CAMERA_KINDS:
            try:
                if sensor.intrinsics is not None:
                    camera, camera_source = camera_from_intrinsics(sensor.intrinsics), "rig"
                elif sensor.intrinsics_file is not None:
                    camera = load_intrinsics_file(sensor.intrinsics_file)
                    camera_source = f"file {sensor.intrinsics_file}"
                elif info_topic[name] is not None and info_topic[name] in infos:
                    topic_name = info_topic[name]
                    assert topic_name is not None
                    camera = PinholeCamera.from_camera_info(infos[topic_name])
                    camera_source = f"camera_info {topic_name}"
            except AnomapError as err:
                problems[name].append(Problem("error", f"sensor {name!r}: {err}"))
            if camera is None and not any(p.severity == "error" for p in problems[name]):
                msg = (
                    f"sensor {name!r} has no intrinsics: no CameraInfo on "
                    f"{info_topic[name] or default_camera_info_topic(sensor.topic)}; add "
                    f"camera_info_topic or intrinsics to sensors.{name}"
                )
                problems[name].append(Problem("missing", msg))
            elif camera is not None and camera_source is not None:
                size_problem = _check_camera_size(name, camera, camera_source, image)
                if size_problem is not None:
                    problems[name].append(size_problem)
        T, extrinsics_source = _extrinsics(tree, rig, name, sensor, frame, entry.stamp_ns)
        if T is None and info is not None:
            where = f"frame {frame!r}" if frame else "its frame (no message header named one)"
            msg = (
                f"sensor {name!r} has no extrinsics: {where} does not connect to "
                f"{rig.base_frame!r} in /tf_static or /tf; give sensors.{name}.extrinsics"
            )
            problems[name].append(Problem("missing", msg))
        resolved.append(
            SensorResolution(
                name=name,
                kind=sensor.kind,
                topic=sensor.topic,
                msgtype=info.msgtype if info else None,
                count=info.count if info else 0,
                frame_id=frame,
                encoding=image.encoding if image else None,
                image_size=(image.width, image.height) if image else None,
                camera=camera,
                camera_source=camera_source,
                T_base_sensor=T,
                extrinsics_source=extrinsics_source,
                problems=tuple(problems[name]),
            )
        )
    return RigResolution(
        base_frame=rig.base_frame, sensors=tuple(resolved), frames=tuple(sorted(tree.frames()))
    )


def _frame_of(record: object) -> str | None:
    frame = getattr(record, "frame_id", None)
    if frame is None and isinstance(record, TransformRecord):
        frame = record.child_frame or record.parent_frame
    return str(frame).lstrip("/") if frame else None


def _extrinsics(
    tree: TfTree,
    rig: Rig,
    name: str,
    sensor: Sensor,
    frame: str | None,
    stamp_ns: int | None,
) -> tuple[NDArray[np.float64] | None, str | None]:
    """``T_base_sensor`` from the rig's extrinsics (composed to base through tf if its parent
    is another frame) or from the recording's tf tree."""
    if sensor.extrinsics is not None:
        ext = sensor.extrinsics
        T_parent_sensor = T_from_translation_quat(
            np.asarray(ext.translation), np.asarray(ext.rotation_xyzw)
        )
        if ext.parent.lstrip("/") == rig.base_frame:
            return T_parent_sensor, "rig"
        try:
            T_base_parent = tree.lookup(rig.base_frame, ext.parent, stamp_ns)
        except CalibrationError:
            return None, None
        return T_base_parent @ T_parent_sensor, "rig + tf"
    if frame is None:
        return None, None
    if sensor.kind == "odometry":
        return np.eye(4), "odometry"  # odometry poses are of the body itself
    try:
        return tree.lookup(rig.base_frame, frame, stamp_ns), "tf"
    except CalibrationError:
        return None, None
