"""Fusion: alarms per modality, the multi-sensor colour code, acoustic sources and reflections,
findings and repeatability (TA-Mapping Sec. 4.3–4.4, 5.4, 6; docs/findings.md).

The stage's entry point is :func:`fuse`: a labelled map in, a :class:`FusionResult` out (its
``to_json()`` is findings.json, its ``fields`` go into map.ply).
"""

# the records are anomap.core.findings'; exported here too
from anomap.core.findings import AcousticSourceEstimate, Finding, ModalityStats, OrientedBox
from anomap.fusion.config import (
    AlarmConfig,
    CodingConfig,
    FindingsConfig,
    FusionConfig,
    ReflectionConfig,
    RepeatConfig,
    WarningConfig,
)
from anomap.fusion.findings import FusionResult, ModalityValues, fuse
from anomap.fusion.reflections import AcousticView, Reflection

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
