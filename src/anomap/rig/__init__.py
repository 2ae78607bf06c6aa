"""The rig: which sensors are on which topics, how they are calibrated, and how a rig file meets
a recording.

- :mod:`anomap.rig.model`: the rig file's schema (pydantic) and :func:`load_rig`.
- :mod:`anomap.rig.intrinsics`: calibration files (Kalibr, OpenCV/ROS YAML) to camera models.
- :mod:`anomap.rig.resolution`: a rig resolved against one recording (topics, CameraInfo, tf).
- :mod:`anomap.rig.draft`: a first rig file written from what a recording holds.
- :mod:`anomap.rig.thermal_offset`: the thermal-colour offset fit (STF-Inspector Eq. 1-3).

The rig sits below io/: it reads a recording only through the protocol
:class:`anomap.core.recording.Recording`, so any reader resolves a rig without this package
importing the readers.
"""

from anomap.rig.model import Rig, Sensor, load_rig

__all__ = ["Rig", "Sensor", "load_rig"]
