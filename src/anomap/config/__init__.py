"""Configuration: pydantic models (the rig, stage settings) and how they are loaded."""

from anomap.config.loading import load_rig
from anomap.config.rig import Rig, Sensor

__all__ = ["Rig", "Sensor", "load_rig"]
