"""Typed records of sensor data, one per kind of message, independent of ROS.

Readers (``anomap.io.recording``) turn bag messages and folder files into these; every later stage
reads only these. Stamps are integer nanoseconds of *sensor* time (the message header), not the
time the recorder logged the message.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud

DistortionModel = Literal["none", "plumb_bob", "rational_polynomial", "equidistant"]


@dataclass(frozen=True, slots=True)
class ImageRecord:
    """One image as sent by the camera.

    pixels: (H, W) or (H, W, C) array in the dtype of the encoding (16UC1 -> uint16,
        32FC1 -> float32, rgb8/bgr8 -> (H, W, 3) uint8 in the named channel order).
    encoding: the ROS encoding string (``mono16``/``16UC1``, ``32FC1``, ``rgb8``, ``bgr8``...);
        for compressed images the decoded encoding (``bgr8``, ``mono8``, ``16UC1``).
    """

    stamp_ns: int
    frame_id: str
    encoding: str
    pixels: NDArray[np.generic]

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])


@dataclass(frozen=True, slots=True)
class CameraInfoRecord:
    """sensor_msgs/CameraInfo, as values.

    K: (3, 3) intrinsic matrix; D: (k,) distortion coefficients of ``distortion_model``;
    R: (3, 3) rectification; P: (3, 4) projection.
    """

    stamp_ns: int
    frame_id: str
    width: int
    height: int
    distortion_model: str
    D: NDArray[np.float64]
    K: NDArray[np.float64]
    R: NDArray[np.float64]
    P: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ScanRecord:
    """One LiDAR sweep (sensor_msgs/PointCloud2) in its sensor frame.

    cloud: positions in ``frame_id``; fields as in the message (``intensity``, ``ring``,
        ``time``/``t``...), plus ``time_offset_s`` (N,) float64 when the message had a per-point
        time field, normalised to seconds relative to ``stamp_ns``.
    """

    stamp_ns: int
    frame_id: str
    cloud: PointCloud


@dataclass(frozen=True, slots=True)
class ImuRecord:
    """sensor_msgs/Imu. ``orientation_xyzw`` is None when the IMU gives none (covariance[0] = -1).

    angular_velocity_rad_s: (3,); linear_acceleration_m_s2: (3,); orientation_xyzw: (4,) or None.
    """

    stamp_ns: int
    frame_id: str
    angular_velocity_rad_s: NDArray[np.float64]
    linear_acceleration_m_s2: NDArray[np.float64]
    orientation_xyzw: NDArray[np.float64] | None


@dataclass(frozen=True, slots=True)
class ScalarRecord:
    """A scalar sensor reading: ambient temperature in °C, or relative humidity as 0–1 (ROS)."""

    stamp_ns: int
    frame_id: str
    value: float
    variance: float
    quantity: Literal["temperature_c", "relative_humidity"]


@dataclass(frozen=True, slots=True)
class TransformRecord:
    """One rigid transform: ``p_parent = T_parent_child @ p_child`` (from tf, Odometry or Pose).

    T_parent_child: (4, 4) float64. ``static`` is True for /tf_static.
    """

    stamp_ns: int
    parent_frame: str
    child_frame: str
    T_parent_child: NDArray[np.float64]
    static: bool = False


@dataclass(frozen=True, slots=True)
class TransformsRecord:
    """A tf2_msgs/TFMessage: several transforms in one message."""

    stamp_ns: int
    transforms: tuple[TransformRecord, ...]


SensorRecord = (
    ImageRecord
    | CameraInfoRecord
    | ScanRecord
    | ImuRecord
    | ScalarRecord
    | TransformRecord
    | TransformsRecord
)
