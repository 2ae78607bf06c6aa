"""The rig file: which sensor is on which topic, in which units, and any calibration the recording
does not carry.

Calibration comes from the recording where ROS carries it (CameraInfo, /tf_static, /tf); the rig
only overrides or completes it. Documented for users in docs/rig.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    field_validator,
    model_validator,
)

from anomap.config.loading import load_model, read_yaml
from anomap.errors import RigError

SensorKind = Literal[
    "rgb",
    "depth",
    "thermal",
    "acoustic",
    "lidar",
    "imu",
    "odometry",
    "env_temperature",
    "env_humidity",
]
SENSOR_KINDS: tuple[str, ...] = SensorKind.__args__  # type: ignore[attr-defined]

#: Kinds whose messages are images with a camera model.
CAMERA_KINDS = frozenset({"rgb", "depth", "thermal", "acoustic"})

#: Allowed ``units`` per kind, the first one being the default. ``centikelvin`` is the
#: Lepton/TLinear convention (16UC1, K × 100); ``radiometric`` (raw counts + Planck constants)
#: is read by the radiometry stage of a later issue.
UNITS_BY_KIND: dict[str, tuple[str, ...]] = {
    "thermal": ("centikelvin", "kelvin", "celsius", "radiometric"),
    "acoustic": ("db",),
    "depth": ("mm", "m"),
}

#: Image encodings each unit arrives in.
ENCODINGS_BY_UNITS: dict[str, tuple[str, ...]] = {
    "centikelvin": ("16UC1", "mono16"),
    "kelvin": ("32FC1", "64FC1"),
    "celsius": ("32FC1", "64FC1"),
    "radiometric": ("16UC1", "mono16"),
    "db": ("32FC1", "64FC1"),
    "mm": ("16UC1", "mono16"),
    "m": ("32FC1", "64FC1"),
}

#: The most sensors a rig may name. Robots carry tens; a rig of a million generated sensors
#: would take hours to check against a recording, so it is refused up front.
MAX_RIG_SENSORS = 1000


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class PinholeIntrinsics(_Strict):
    """A pinhole camera with optional distortion, in pixels."""

    model: Literal["pinhole"] = "pinhole"
    width: Annotated[int, Field(gt=0)]
    height: Annotated[int, Field(gt=0)]
    fx: Annotated[float, Field(gt=0)]
    fy: Annotated[float, Field(gt=0)]
    cx: float
    cy: float
    distortion_model: Literal["none", "plumb_bob", "rational_polynomial", "equidistant"] = "none"
    D: tuple[float, ...] = ()


class FovIntrinsics(_Strict):
    """A distortion-free camera given by its field of view.

    K follows TA-Mapping, Eq. 4: ``fx = width / (2 tan(hFOV/2))``,
    ``cx = width / 2``, and likewise for y.
    """

    model: Literal["fov"] = "fov"
    width: Annotated[int, Field(gt=0)]
    height: Annotated[int, Field(gt=0)]
    hfov_deg: Annotated[float, Field(gt=0, lt=180)]
    vfov_deg: Annotated[float, Field(gt=0, lt=180)]


class DoubleSphereIntrinsics(_Strict):
    """Usenko, Demmel & Cremers (2018) double-sphere model, as Kalibr calibrates it (``ds``)."""

    model: Literal["double_sphere"] = "double_sphere"
    width: Annotated[int, Field(gt=0)]
    height: Annotated[int, Field(gt=0)]
    fx: Annotated[float, Field(gt=0)]
    fy: Annotated[float, Field(gt=0)]
    cx: float
    cy: float
    xi: float
    alpha: Annotated[float, Field(ge=0, le=1)]


INTRINSICS_MODELS = ("pinhole", "fov", "double_sphere")


def _intrinsics_model(value: Any) -> str | None:
    """The ``model`` tag; a rig may leave it out for the common pinhole case."""
    if isinstance(value, dict):
        return str(value.get("model", "pinhole"))
    return getattr(value, "model", None)


Intrinsics = Annotated[
    Annotated[PinholeIntrinsics, Tag("pinhole")]
    | Annotated[FovIntrinsics, Tag("fov")]
    | Annotated[DoubleSphereIntrinsics, Tag("double_sphere")],
    Discriminator(_intrinsics_model),
]


class Extrinsics(_Strict):
    """The sensor frame in ``parent``: ``p_parent = T_parent_sensor @ p_sensor``."""

    parent: str
    translation: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @field_validator("rotation_xyzw")
    @classmethod
    def _unit_quaternion(
        cls, q: tuple[float, float, float, float]
    ) -> tuple[float, float, float, float]:
        norm = sum(c * c for c in q) ** 0.5
        if abs(norm - 1.0) > 1e-3:
            msg = f"rotation_xyzw must be a unit quaternion (x, y, z, w); its norm is {norm:.4f}"
            raise ValueError(msg)
        return q


class Sensor(_Strict):
    """One sensor of the rig.

    ``frame_id`` overrides the frame the messages name in their header (for drivers that write a
    wrong or empty one). ``intrinsics`` or ``intrinsics_file`` (Kalibr camchain YAML, ROS
    camera_info YAML, or a BEAM/libbeam JSON) stand in for CameraInfo; ``extrinsics`` stands in
    for /tf_static. ``time_offset_s`` is added to the header stamp of every message.
    """

    kind: SensorKind
    topic: str
    camera_info_topic: str | None = None
    units: str | None = None
    frame_id: str | None = None
    intrinsics: Intrinsics | None = None
    intrinsics_file: Path | None = None
    extrinsics: Extrinsics | None = None
    time_offset_s: float = 0.0

    @field_validator("topic", "camera_info_topic")
    @classmethod
    def _absolute_topic(cls, topic: str | None) -> str | None:
        if topic is not None and not topic.startswith("/"):
            msg = f"topic {topic!r} must start with '/', e.g. '/{topic}'"
            raise ValueError(msg)
        return topic

    @model_validator(mode="after")
    def _units_and_camera(self) -> Sensor:
        allowed = UNITS_BY_KIND.get(self.kind, ())
        if self.units is None:
            if allowed:
                object.__setattr__(self, "units", allowed[0])
        elif self.units not in allowed:
            import difflib

            choices = ", ".join(allowed) if allowed else "none (omit 'units')"
            close = difflib.get_close_matches(self.units, allowed, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            msg = (
                f"units {self.units!r} is not valid for a {self.kind} sensor{hint}; "
                f"allowed: {choices}"
            )
            raise ValueError(msg)
        is_camera = self.kind in CAMERA_KINDS
        if not is_camera and (
            self.camera_info_topic or self.intrinsics or self.intrinsics_file is not None
        ):
            msg = f"a {self.kind} sensor has no camera model; remove camera_info_topic/intrinsics"
            raise ValueError(msg)
        if self.intrinsics is not None and self.intrinsics_file is not None:
            msg = "give either intrinsics or intrinsics_file, not both"
            raise ValueError(msg)
        return self

    @property
    def is_camera(self) -> bool:
        return self.kind in CAMERA_KINDS


class Rig(_Strict):
    """The robot's sensors; extrinsics are resolved to ``base_frame`` (REP 105 ``base_link``)."""

    base_frame: str = "base_link"
    sensors: dict[str, Sensor]

    @field_validator("base_frame")
    @classmethod
    def _named_base_frame(cls, frame: str) -> str:
        # an empty frame matches no /tf_static parent, and the error would then blame the
        # publisher of the transforms rather than this key
        if not frame.strip():
            msg = f"base_frame {frame!r} is empty; name the robot body frame, e.g. base_link"
            raise ValueError(msg)
        return frame

    @field_validator("sensors", mode="before")
    @classmethod
    def _not_too_many(cls, sensors: Any) -> Any:
        # counted before each sensor is validated: that is where the time goes
        if isinstance(sensors, dict) and len(sensors) > MAX_RIG_SENSORS:
            msg = (
                f"the rig names {len(sensors)} sensors, more than the {MAX_RIG_SENSORS} anomap "
                "handles; is it the right file? (a rig lists the sensors of one robot)"
            )
            raise ValueError(msg)
        return sensors

    @field_validator("sensors")
    @classmethod
    def _at_least_one(cls, sensors: dict[str, Sensor]) -> dict[str, Sensor]:
        if not sensors:
            msg = "the rig names no sensors; add at least one under 'sensors:'"
            raise ValueError(msg)
        return sensors

    def by_kind(self, kind: str) -> dict[str, Sensor]:
        """The sensors of one kind, by name."""
        return {name: s for name, s in self.sensors.items() if s.kind == kind}

    def to_yaml_dict(self) -> dict[str, Any]:
        """A plain dict to write as YAML (defaults left out, paths as strings)."""
        return self.model_dump(mode="json", exclude_defaults=True, exclude_none=True)


def load_rig(path: Path | str) -> Rig:
    """Read and validate a rig file; ``intrinsics_file`` paths are made relative to it."""
    path = Path(path)
    data = read_yaml(path)
    rig = load_model(Rig, data, source=str(path), error=RigError)
    sensors = {}
    for name, sensor in rig.sensors.items():
        if sensor.intrinsics_file is not None and not sensor.intrinsics_file.is_absolute():
            sensor = sensor.model_copy(
                update={"intrinsics_file": (path.parent / sensor.intrinsics_file).resolve()}
            )
        sensors[name] = sensor
    return rig.model_copy(update={"sensors": sensors})
