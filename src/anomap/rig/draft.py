"""A draft rig from what a recording holds: each sensor topic gets a kind from its message type,
its image encoding and its name; CameraInfo topics are paired with their images."""

from __future__ import annotations

import re
from dataclasses import dataclass

from anomap.core.recording import Recording
from anomap.core.records import ImageRecord
from anomap.errors import RigError
from anomap.rig.model import Rig, Sensor
from anomap.rig.resolution import CAMERA_INFO_TYPE, default_camera_info_topic

_IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
_KIND_BY_TYPE = {
    "sensor_msgs/msg/PointCloud2": "lidar",
    "sensor_msgs/msg/Imu": "imu",
    "nav_msgs/msg/Odometry": "odometry",
    "sensor_msgs/msg/Temperature": "env_temperature",
    "sensor_msgs/msg/RelativeHumidity": "env_humidity",
}
_NAME_HINTS = (
    ("thermal", re.compile(r"thermal|flir|lepton|boson|ir_|/ir\b|infrared|lwir", re.I)),
    ("acoustic", re.compile(r"acoustic|sound|spl|sorama|beamform", re.I)),
    ("depth", re.compile(r"depth|aligned_depth|range_image", re.I)),
)


@dataclass(frozen=True, slots=True)
class DraftRig:
    """A rig to start from, and notes on every guess that a person should check."""

    rig: Rig
    notes: tuple[str, ...]


def _image_kind(topic: str, encoding: str | None) -> tuple[str, str | None, str]:
    """(kind, units, why) for an image topic."""
    for kind, pattern in _NAME_HINTS:
        if pattern.search(topic):
            if kind == "thermal":
                units = "celsius" if encoding in ("32FC1", "64FC1") else "centikelvin"
            elif kind == "depth":
                units = "m" if encoding in ("32FC1", "64FC1") else "mm"
            else:
                units = "db"
            return kind, units, f"name suggests {kind}"
    if encoding in (
        "rgb8",
        "bgr8",
        "rgba8",
        "bgra8",
        "mono8",
        "8UC3",
        "bgr8; jpeg compressed bgr8",
    ):
        return "rgb", None, f"encoding {encoding}"
    if encoding in ("16UC1", "mono16"):
        return "depth", "mm", f"encoding {encoding} (could be thermal centikelvin: check)"
    return "rgb", None, f"encoding {encoding or 'unknown'} (check the kind)"


def _sensor_name(topic: str, kind: str, taken: set[str]) -> str:
    parts = [p for p in topic.strip("/").split("/") if p not in ("image_raw", "image", "data")]
    base = re.sub(r"[^a-z0-9_]+", "_", (parts[0] if parts else kind).lower()).strip("_") or kind
    name, i = base, 2
    while name in taken:
        name, i = f"{base}_{i}", i + 1
    taken.add(name)
    return name


def draft_rig(recording: Recording, *, base_frame: str = "base_link") -> DraftRig:
    """Guess a rig from the topics, message types and image encodings of ``recording``."""
    if not base_frame.strip():
        msg = (
            f"base frame {base_frame!r} is empty; name the robot body frame: --base-frame base_link"
        )
        raise RigError(msg)
    topics = recording.topics()
    image_topics = [t for t, i in topics.items() if i.msgtype in _IMAGE_TYPES]
    encodings: dict[str, str] = {}
    if image_topics:
        for message in recording.messages(image_topics):
            if isinstance(message.record, ImageRecord):
                encodings.setdefault(message.topic, message.record.encoding)
            if len(encodings) == len(image_topics):
                break
    sensors: dict[str, Sensor] = {}
    notes: list[str] = []
    taken: set[str] = set()
    for topic, info in sorted(topics.items()):
        if info.msgtype in _IMAGE_TYPES:
            kind, units, why = _image_kind(topic, encodings.get(topic))
            ci = default_camera_info_topic(topic)
            has_ci = ci in topics and topics[ci].msgtype == CAMERA_INFO_TYPE
            name = _sensor_name(topic, kind, taken)
            sensors[name] = Sensor(
                kind=kind,
                topic=topic,
                camera_info_topic=ci if has_ci else None,
                units=units,
            )
            notes.append(f"{name}: {kind} from {topic} ({why})")
            if not has_ci:
                notes.append(f"{name}: no CameraInfo beside {topic}; add intrinsics to the rig")
        elif info.msgtype in _KIND_BY_TYPE:
            kind = _KIND_BY_TYPE[info.msgtype]
            name = _sensor_name(topic, kind, taken) if kind in ("lidar",) else kind
            if name in sensors:
                name = _sensor_name(topic, kind, taken)
            taken.add(name)
            sensors[name] = Sensor(kind=kind, topic=topic)
    if not sensors:
        notes.append("no sensor topics found; the rig lists none and must be written by hand")
    return DraftRig(Rig(base_frame=base_frame, sensors=sensors), tuple(notes))
