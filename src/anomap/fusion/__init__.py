"""Fusion: alarms per modality, the multi-sensor colour code, acoustic sources and reflections,
findings and repeatability (TA-Mapping Sec. 4.3–4.4, 5.4, 6; docs/findings.md).

The stage's entry point is :func:`fuse`: a labelled map in, a :class:`FusionResult` out (its
``to_json()`` is findings.json, its ``fields`` go into map.ply).
"""

from anomap.fusion.config import (
    AlarmConfig,
    CodingConfig,
    FindingsConfig,
    FusionConfig,
    ReflectionConfig,
    RepeatConfig,
    WarningConfig,
)
from anomap.fusion.findings import (
    Finding,
    FusionResult,
    ModalityStats,
    ModalityValues,
    OrientedBox,
    fuse,
)
from anomap.fusion.reflections import AcousticSourceEstimate, AcousticView, Reflection

__all__ = [
    "AcousticSourceEstimate",
    "AcousticView",
    "AlarmConfig",
    "CodingConfig",
    "Finding",
    "FindingsConfig",
    "FusionConfig",
    "FusionResult",
    "ModalityStats",
    "ModalityValues",
    "OrientedBox",
    "Reflection",
    "ReflectionConfig",
    "RepeatConfig",
    "WarningConfig",
    "fuse",
]
