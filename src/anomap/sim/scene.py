"""What a simulated site is: triangle-mesh objects with materials and surface temperatures,
thermal and visual surface patches (faults), sound sources, ambient conditions, and the truth
that tests and benchmarks check anomap's results against.

Scene builders (``sim/scenes/*.py``) make these records; sensor models (``sim/sensors/``)
render them with Open3D's ray caster. Everything is in the ``map`` frame, metres, °C.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

Texture = Literal["none", "concrete", "metal", "painted", "brick", "tile", "checker", "screen"]


@dataclass(frozen=True, slots=True)
class Material:
    """How a surface looks to each sensor.

    albedo_rgb: diffuse colour 0..1 (RGB camera); texture: procedural pattern on top of it,
        ``texture_scale_m`` its feature size and ``texture_contrast`` its relative amplitude.
    emissivity: long-wave IR emissivity (thermal camera: the radiance mixes surface and
        reflected temperature by it).
    lidar_reflectivity: 0..1, the LiDAR intensity (and return probability at range).
    depth_dropout: probability that an active depth camera (L515-like) returns nothing on this
        surface at normal incidence (dark, shiny, absorbing surfaces); grows with obliquity.
    """

    name: str
    albedo_rgb: tuple[float, float, float] = (0.6, 0.6, 0.6)
    texture: Texture = "none"
    texture_scale_m: float = 0.05
    texture_contrast: float = 0.15
    emissivity: float = 0.93
    lidar_reflectivity: float = 0.5
    depth_dropout: float = 0.0


@dataclass(frozen=True, slots=True)
class SurfacePatch:
    """A region of one object's surface whose temperature and/or colour differs: a hot spot,
    a wet patch, a subsurface defect's thermal footprint, a stain, a crack line.

    The region is the set of surface points within ``radius_m`` of ``center`` (shape "disk"),
    or inside ``polygon`` (K, 3), a planar polygon on the surface (shape "polygon"), or within
    ``width_m / 2`` of the polyline ``polygon`` (shape "polyline", for cracks).
    delta_t_c: added to the object's temperature inside; ``profile`` "uniform" or "gaussian"
        (sigma = radius / 2; for polygons a soft edge of ``edge_m``).
    rgb: colour inside (None keeps the material's), blended by ``rgb_alpha``.
    """

    object_id: int
    shape: Literal["disk", "polygon", "polyline"]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.0
    polygon: tuple[tuple[float, float, float], ...] = ()
    width_m: float = 0.0
    delta_t_c: float = 0.0
    profile: Literal["uniform", "gaussian"] = "uniform"
    edge_m: float = 0.0
    rgb: tuple[float, float, float] | None = None
    rgb_alpha: float = 1.0
    label: str = ""


@dataclass(frozen=True, slots=True)
class SceneObject:
    """One object: a closed or open triangle mesh in the map frame.

    vertices: (V, 3) float64; triangles: (F, 3) int32, counter-clockwise seen from outside
    (normals point out). ``instance_id`` > 0 is unique in the scene and is what instance masks
    and LiDAR labels carry; ``label`` is its class (``beam``, ``pipe``, ``duct``, ``wall``...).
    temperature_c: the surface temperature outside any patch.
    """

    instance_id: int
    name: str
    label: str
    vertices: FloatArray
    triangles: NDArray[np.int32]
    material: Material
    temperature_c: float

    @property
    def bounds(self) -> tuple[FloatArray, FloatArray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


@dataclass(frozen=True, slots=True)
class AcousticSource:
    """A sound source: SPL ``spl_db_at_1m`` (dB re 20 µPa at 1 m) at ``position`` in the
    camera's band, radiating into a cone around ``direction`` (``beam_half_angle_deg``;
    180 = omnidirectional). ``object_id`` is the object it belongs to (0 if none)."""

    position: tuple[float, float, float]
    spl_db_at_1m: float
    object_id: int = 0
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    beam_half_angle_deg: float = 180.0
    label: str = ""


@dataclass(frozen=True, slots=True)
class Defect:
    """Ground truth of a measurable defect (spall, crack, delamination, subsurface defect, pit).

    outline: (K, 3) polygon (or polyline for cracks) in the map frame on the surface.
    Measurements are None where they do not apply (a crack has no area in the seeds' sense).
    """

    defect_id: int
    kind: str
    object_id: int
    outline: tuple[tuple[float, float, float], ...]
    area_m2: float | None = None
    length_m: float | None = None
    width_m: float | None = None
    depth_m: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class FaultTruth:
    """A fault injected into the scene, as the change/fusion tests expect to find it.

    kind: ``displacement``, ``foreign_object``, ``water_leak``, ``hot_spot``, ``air_leak``,
    ``spall``, ``crack``, ``delamination``, ``subsurface``, ``narrow_pit``, ``wide_pit``.
    params: what the kind needs (``displacement_m``, ``delta_t_c``, ``wetting``, ...).
    """

    fault_id: int
    kind: str
    object_id: int
    position: tuple[float, float, float]
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Scene:
    """A whole site at one inspection state.

    ambient_temperature_c / ambient_humidity (0..1): what the rig's ambient sensors read.
    reflected_temperature_c: the apparent temperature of the surroundings that surfaces
        reflect (thermal camera).
    lamp_rgb: the onboard lamp's intensity for the RGB camera (light from the camera's own
        position; there is no other light in a plenum or under a bridge), 0..
    bounds_m: (min xyz, max xyz) of the region a platform may move in.
    """

    name: str
    objects: tuple[SceneObject, ...]
    patches: tuple[SurfacePatch, ...] = ()
    sources: tuple[AcousticSource, ...] = ()
    defects: tuple[Defect, ...] = ()
    faults: tuple[FaultTruth, ...] = ()
    ambient_temperature_c: float = 21.0
    ambient_humidity: float = 0.45
    reflected_temperature_c: float = 21.0
    lamp_rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    bounds_m: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (-5.0, -5.0, 0.0),
        (5.0, 5.0, 3.0),
    )
    #: free-form facts of the builder (state index in a series, parameters) for truth files
    metadata: dict[str, Any] = field(default_factory=dict)

    def object(self, instance_id: int) -> SceneObject:
        for obj in self.objects:
            if obj.instance_id == instance_id:
                return obj
        msg = f"scene {self.name!r} has no object with instance id {instance_id}"
        raise KeyError(msg)

    def labels(self) -> dict[int, str]:
        return {o.instance_id: o.label for o in self.objects}

    def __post_init__(self) -> None:
        ids = [o.instance_id for o in self.objects]
        if len(set(ids)) != len(ids) or min(ids, default=1) <= 0:
            msg = f"scene {self.name!r}: instance ids must be unique and > 0"
            raise ValueError(msg)
