"""Acoustic camera (beamforming microphone array): an SPL image with direct sources and their
first-order reflections.

Each sound source reaches the array along its direct path, unless something occludes it, and
off every large flat wall, floor or ceiling by the image-source method (Allen & Berkley 1979,
"Image method for efficiently simulating small-room acoustics", JASA 65(4)): the source is
mirrored in the reflector's plane, and the mirror image is heard from the direction of the
reflection point when the camera→image ray meets that plane on the reflector's own surface,
unoccluded, and the source sees the reflection point too. Levels fall off as a point source
in the free field, ``L = L_1m − 20 log10(r / 1 m)`` (spherical spreading), with ``r`` the
unfolded path length; a reflection loses ``reflection_loss_db`` more.

A delay-and-sum array of aperture D blurs a point source into a main lobe of half-power width
≈ 1.02 λ / D rad (the Airy pattern of a filled circular aperture; e.g. Christensen & Hald,
"Beamforming", Brüel & Kjær Technical Review 1, 2004), evaluated at the band's geometric centre
frequency. The lobe is modelled as a Gaussian in angle of that FWHM (σ = FWHM / 2.355);
side lobes are not modelled. Energies add: ``L = 10 log10(Σ 10^(L_i / 10))`` over the
``noise_floor_db`` background, then ``noise_db`` of Gaussian jitter per pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel, PinholeCamera
from anomap.core.transforms import invert_T
from anomap.errors import InputError
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import AcousticSource, Scene
from anomap.sim.sensors._common import as_T, pixel_rays

FloatArray = NDArray[np.float64]

SPEED_OF_SOUND_M_S = 343.0  # dry air at 20 °C


@dataclass(frozen=True, slots=True)
class AcousticModel:
    """An acoustic camera.

    width, height, hfov_deg, vfov_deg: the SPL image's pinhole (``camera()``).
    band_hz: the analysed band (lo, hi); the PSF is evaluated at sqrt(lo · hi).
    aperture_m: the array's diameter D (main-lobe width ≈ 1.02 λ / D).
    noise_floor_db: background level of an empty scene; noise_db: per-pixel 1σ jitter.
    reflector_labels: object labels whose large planar faces reflect (image sources);
        min_reflector_area_m2: smaller planar faces are ignored.
    reflection_loss_db: level lost at each reflection (absorption + scattering).
    cone_rejection_db: level lost outside a source's radiation cone.
    occlusion_tolerance_m: a source within this of the first surface on its line of sight
        counts as visible (sources sit on surfaces: a leak on a wall).
    """

    name: str
    width: int = 64
    height: int = 48
    hfov_deg: float = 90.0
    vfov_deg: float = 51.0
    band_hz: tuple[float, float] = (5000.0, 10000.0)
    aperture_m: float = 0.4
    noise_floor_db: float = 20.0
    noise_db: float = 0.5
    reflector_labels: tuple[str, ...] = ("wall", "floor", "ceiling")
    min_reflector_area_m2: float = 1.0
    reflection_loss_db: float = 3.0
    cone_rejection_db: float = 20.0
    occlusion_tolerance_m: float = 0.05
    frame_rate_hz: float = 2.0

    def __post_init__(self) -> None:
        lo, hi = self.band_hz
        if not 0 < lo <= hi or self.aperture_m <= 0:
            msg = f"acoustic {self.name!r}: need 0 < band lo <= hi and aperture_m > 0"
            raise InputError(msg)

    def camera(self) -> PinholeCamera:
        """The ideal pinhole of this model's image size and field of view."""
        return PinholeCamera.from_fov(
            self.width, self.height, hfov_deg=self.hfov_deg, vfov_deg=self.vfov_deg
        )

    @property
    def psf_sigma_rad(self) -> float:
        """1σ angular width of the main lobe (Gaussian of FWHM 1.02 λ / D)."""
        f = math.sqrt(self.band_hz[0] * self.band_hz[1])
        fwhm = 1.02 * (SPEED_OF_SOUND_M_S / f) / self.aperture_m
        return fwhm / (2.0 * math.sqrt(2.0 * math.log(2.0)))


#: Sorama L642v+ as set in TA-Mapping Sec. 3.1: 90° × 51° FOV, 5–10 kHz band. The 64 × 48 image
#: is the sample rig's; the 0.4 m aperture is an assumption (main lobe ≈ 7° FWHM at 7.07 kHz).
SORAMA_L642 = AcousticModel("Sorama L642v+")


@dataclass(frozen=True, slots=True)
class AcousticPeak:
    """Where a source (or one of its mirror images) appears: the truth of an SPL image.

    source_index: index into ``scene.sources``; kind: "direct" or "reflection".
    level_db: its level at the camera (before the PSF and the floor).
    position_map: (3,) the source, or its mirror image, map frame.
    direction_cam: (3,) unit direction from the camera, optical frame; uv: (2,) its pixel
        (NaN if the model cannot project it); in_image: uv falls on the image.
    reflector: -1 for direct; else the index of the reflecting plane in
        :func:`reflector_planes`; reflection_point_map: (3,) where the path meets it (NaN
        for direct).
    """

    source_index: int
    kind: Literal["direct", "reflection"]
    level_db: float
    position_map: FloatArray
    direction_cam: FloatArray
    uv: FloatArray
    in_image: bool
    reflector: int
    reflection_point_map: FloatArray


@dataclass(frozen=True, slots=True)
class ReflectorPlane:
    """A large planar face of a reflecting object: ``normal · x = offset``.

    instance_id: its object; triangles: (K,) indices of the object's triangles on it.
    """

    instance_id: int
    normal: FloatArray
    offset: float
    area_m2: float
    triangles: NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class AcousticImage:
    """spl_db: (H, W) float32 SPL image; peaks: every audible direct and reflected path."""

    spl_db: NDArray[np.float32]
    peaks: tuple[AcousticPeak, ...]


def reflector_planes(
    scene: Scene, *, labels: tuple[str, ...], min_area_m2: float
) -> tuple[ReflectorPlane, ...]:
    """Planar faces of the objects labelled ``labels`` of at least ``min_area_m2``: triangles
    grouped by their plane (unit normal to 1e-4, offset to 1 mm)."""
    planes: list[ReflectorPlane] = []
    for obj in scene.objects:
        if obj.label not in labels or len(obj.triangles) == 0:
            continue
        v = np.asarray(obj.vertices, dtype=np.float64)
        f = np.asarray(obj.triangles, dtype=np.int64)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        good = area2 > 0
        n = np.zeros_like(cross)
        n[good] = cross[good] / area2[good, None]
        d = np.einsum("ij,ij->i", n, a)
        key = np.concatenate([np.rint(n * 1e4), np.rint(d * 1e3)[:, None]], axis=1)
        _, group = np.unique(key, axis=0, return_inverse=True)
        group = group.reshape(-1)
        for g in range(int(group.max()) + 1 if group.size else 0):
            tri = np.flatnonzero((group == g) & good)
            area = 0.5 * float(area2[tri].sum())
            if tri.size == 0 or area < min_area_m2:
                continue
            normal = n[tri].mean(axis=0)
            normal /= np.linalg.norm(normal)
            planes.append(
                ReflectorPlane(obj.instance_id, normal, float(np.mean(d[tri])), area, tri)
            )
    return tuple(planes)


def _cone_loss_db(src: AcousticSource, toward: FloatArray, model: AcousticModel) -> float:
    if src.beam_half_angle_deg >= 180.0:
        return 0.0
    axis = np.asarray(src.direction, dtype=np.float64)
    axis /= max(float(np.linalg.norm(axis)), 1e-12)
    u = toward / max(float(np.linalg.norm(toward)), 1e-12)
    angle = math.degrees(math.acos(float(np.clip(axis @ u, -1.0, 1.0))))
    return 0.0 if angle <= src.beam_half_angle_deg else model.cone_rejection_db


def _seen(
    camera: CameraModel, T_cam_map: FloatArray, p_map: FloatArray
) -> tuple[FloatArray, FloatArray, bool]:
    """Unit direction (optical frame) to ``p_map`` (3,), its pixel and whether it is inside."""
    p_cam = T_cam_map[:3, :3] @ p_map + T_cam_map[:3, 3]
    direction = p_cam / np.linalg.norm(p_cam)
    uv, valid = camera.project(direction[None, :])
    return direction, uv[0], bool(valid[0])


def acoustic_peaks(
    raycaster: SceneRaycaster,
    scene: Scene,
    camera: CameraModel,
    T_map_cam: ArrayLike,
    model: AcousticModel,
) -> tuple[AcousticPeak, ...]:
    """Every direct and first-order reflected path from ``scene.sources`` to the camera
    (deterministic, no noise), in source order, direct first."""
    T = as_T(T_map_cam, "T_map_cam")
    T_cam_map = invert_T(T)
    c = T[:3, 3]
    planes = reflector_planes(
        scene, labels=model.reflector_labels, min_area_m2=model.min_reflector_area_m2
    )
    tol = model.occlusion_tolerance_m
    nan3 = np.full(3, np.nan)
    peaks: list[AcousticPeak] = []
    for k, src in enumerate(scene.sources):
        s = np.asarray(src.position, dtype=np.float64)
        dist = float(np.linalg.norm(s - c))
        if dist > 0 and bool(raycaster.visible(c, s[None, :], tolerance_m=tol)[0]):
            level = src.spl_db_at_1m - 20.0 * math.log10(max(dist, 0.1))
            level -= _cone_loss_db(src, c - s, model)
            direction, uv, inside = _seen(camera, T_cam_map, s)
            peaks.append(AcousticPeak(k, "direct", level, s, direction, uv, inside, -1, nan3))
        for j, plane in enumerate(planes):
            hs = float(plane.normal @ s - plane.offset)
            hc = float(plane.normal @ c - plane.offset)
            # Both on the same side, and the source not on the plane itself (no mirror).
            if abs(hs) < 1e-3 or hs * hc <= 0:
                continue
            image = s - 2.0 * hs * plane.normal
            path = image - c
            length = float(np.linalg.norm(path))
            t_plane = hc / (hc - float(plane.normal @ image - plane.offset))
            q = c + t_plane * path
            hit = raycaster.cast(c, path[None, :])
            on_face = (
                int(hit.instance_id[0]) == plane.instance_id
                and int(hit.triangle_id[0]) in set(plane.triangles.tolist())
                and abs(float(hit.range_m[0]) - t_plane * length) < tol
            )
            if not on_face or not bool(raycaster.visible(s, q[None, :], tolerance_m=tol)[0]):
                continue
            level = src.spl_db_at_1m - 20.0 * math.log10(max(length, 0.1))
            level -= model.reflection_loss_db + _cone_loss_db(src, q - s, model)
            direction, uv, inside = _seen(camera, T_cam_map, image)
            peaks.append(AcousticPeak(k, "reflection", level, image, direction, uv, inside, j, q))
    return tuple(peaks)


def render_acoustic(
    raycaster: SceneRaycaster,
    scene: Scene,
    camera: CameraModel,
    T_map_cam: ArrayLike,
    model: AcousticModel,
    rng: np.random.Generator,
) -> AcousticImage:
    """One SPL image (dB re 20 µPa) of ``model`` through ``camera`` (e.g. ``model.camera()``)
    at ``T_map_cam``: every peak of :func:`acoustic_peaks` blurred by the array's PSF, over the
    noise floor. rng: the per-pixel jitter."""
    T = as_T(T_map_cam, "T_map_cam")
    peaks = acoustic_peaks(raycaster, scene, camera, T, model)
    rays, valid = pixel_rays(camera)
    rays = np.where(valid[:, None], rays, np.nan)
    power = np.full(rays.shape[0], 10.0 ** (model.noise_floor_db / 10.0))
    sigma = model.psf_sigma_rad
    for pk in peaks:
        cos = np.clip(np.einsum("ij,j->i", rays, pk.direction_cam), -1.0, 1.0)
        angle = np.arccos(np.nan_to_num(cos, nan=-1.0))
        power += 10.0 ** (pk.level_db / 10.0) * np.exp(-0.5 * (angle / sigma) ** 2)
    spl = 10.0 * np.log10(power) + model.noise_db * rng.standard_normal(power.size)
    return AcousticImage(spl.astype(np.float32).reshape(camera.height, camera.width), peaks)
