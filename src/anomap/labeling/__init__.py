"""Labeling: images onto the map, occlusion-correct, and multi-view fusion per point.

- :func:`project_image_to_points` (project.py): which map points one image labels, from which
  pixel (modes ``zbuffer`` fast, ``exact`` reference, ``projection`` without occlusion);
  :func:`sample_image` gives their values.
- Accumulators (fusion.py): :class:`ScalarAccumulator` (max / mean / count / frame of max),
  :class:`ClassAccumulator` (log-odds or vote, with negative evidence), :class:`ColorAccumulator`
  (finest view), updated frame by frame in O(points) memory.
- :func:`label_stream` (stream.py): a recording's camera stream at the interpolated trajectory,
  fused into a :class:`FusedField`.
- :class:`LabelingConfig` (config.py): the stage's settings.

Heavy imports (scipy, cv2) happen inside the functions that use them.
"""

from anomap.labeling.config import FusionConfig, KeyframeConfig, LabelingConfig, ProjectionConfig
from anomap.labeling.fusion import (
    ClassAccumulator,
    ClassField,
    ColorAccumulator,
    ColorField,
    ScalarAccumulator,
    ScalarField,
)
from anomap.labeling.project import (
    Projection,
    ProjectionMode,
    pixel_rays,
    project_image_to_points,
    sample_image,
)
from anomap.labeling.stream import FusedField, label_stream
from anomap.labeling.values import image_values, thermal_celsius

__all__ = [
    "ClassAccumulator",
    "ClassField",
    "ColorAccumulator",
    "ColorField",
    "FusedField",
    "FusionConfig",
    "KeyframeConfig",
    "LabelingConfig",
    "Projection",
    "ProjectionConfig",
    "ProjectionMode",
    "ScalarAccumulator",
    "ScalarField",
    "image_values",
    "label_stream",
    "pixel_rays",
    "project_image_to_points",
    "sample_image",
    "thermal_celsius",
]
