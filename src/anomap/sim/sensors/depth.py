"""Active depth camera (Intel RealSense L515-like): z-depth per pixel with range-dependent
noise and drop-outs.

The L515 is a time-of-flight LiDAR camera: it measures the range along each pixel's ray, so
the noise is drawn along the ray and the image holds the z coordinate of the noisy point in
the optical frame (``depth = range · ray_z``), as ``/camera/depth/image_rect_raw`` does. A pixel
with no return is NaN here; a writer converts to 16UC1 millimetres with 0 for no return
(the ROS convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel, PinholeCamera
from anomap.errors import InputError
from anomap.sim import _vec, surface
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Scene
from anomap.sim.sensors._common import cast_camera, truncated_normal

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class DepthModel:
    """A depth camera.

    width, height, hfov_deg, vfov_deg: the default pinhole (``camera()``).
    range_min_m, range_max_m: no return outside (the range along the ray).
    sigma_a_m, sigma_b_per_m: 1σ range noise ``σ(r) = a + b r²``, drawn from a Gaussian
        truncated at ``noise_clip_sigma`` σ.
    cos_cutoff: no return where the incidence cosine is below it; between ``cos_cutoff`` and
        ``cos_full`` the drop-out probability falls linearly from 1 to the material's.
        Combined: ``p = 1 − (1 − material.depth_dropout) · (1 − p_obliquity)``.
    """

    name: str
    width: int = 640
    height: int = 480
    hfov_deg: float = 70.0
    vfov_deg: float = 55.0
    range_min_m: float = 0.25
    range_max_m: float = 4.0
    sigma_a_m: float = 0.0015
    sigma_b_per_m: float = 0.00015
    noise_clip_sigma: float = 3.0
    cos_cutoff: float = 0.2
    cos_full: float = 0.4
    frame_rate_hz: float = 30.0

    def __post_init__(self) -> None:
        if not 0 <= self.range_min_m < self.range_max_m:
            msg = f"depth {self.name!r}: need 0 <= range_min_m < range_max_m"
            raise InputError(msg)
        if not 0 <= self.cos_cutoff < self.cos_full <= 1:
            msg = f"depth {self.name!r}: need 0 <= cos_cutoff < cos_full <= 1"
            raise InputError(msg)

    def camera(self) -> PinholeCamera:
        """The ideal pinhole of this model's resolution and field of view."""
        return PinholeCamera.from_fov(
            self.width, self.height, hfov_deg=self.hfov_deg, vfov_deg=self.vfov_deg
        )

    def sigma_m(self, range_m: ArrayLike) -> FloatArray:
        """1σ range noise (m) at ``range_m`` (any shape)."""
        r = np.asarray(range_m, dtype=np.float64)
        out: FloatArray = self.sigma_a_m + self.sigma_b_per_m * r * r
        return out


#: Intel RealSense L515 depth (datasheet 0.7): 640 × 480, 70° × 55° FOV, 30 Hz; range
#: 0.25–9 m, used here 0.25–4 m as STF-Inspector Sec. 2.1 does for dense, accurate points; accuracy
#: "~5 mm to ~14 mm through 9 m" fitted by σ = 1.5 mm + 0.15 mm/m² · r² (1.65 mm at 1 m,
#: 3.9 mm at 4 m, 13.7 mm at 9 m).
L515 = DepthModel("Intel RealSense L515")


@dataclass(frozen=True, slots=True)
class DepthImage:
    """One depth frame and its truth, (H, W) row-major.

    depth_m: float32 z of the measured point in the optical frame, NaN for no return.
    depth_true_m: float64 noise-free z of the hit (NaN where nothing is hit, even if the
        sensor dropped it).
    range_true_m: float64 noise-free range along the pixel's ray (inf where nothing is hit).
    instance_id: int32 object seen by each pixel (also where the return was dropped;
        0: nothing hit).
    """

    depth_m: NDArray[np.float32]
    depth_true_m: FloatArray
    range_true_m: FloatArray
    instance_id: NDArray[np.int32]


def render_depth(
    raycaster: SceneRaycaster,
    scene: Scene,
    camera: CameraModel,
    T_map_cam: ArrayLike,
    model: DepthModel,
    rng: np.random.Generator,
) -> DepthImage:
    """One depth frame of ``model`` through ``camera`` (e.g. ``model.camera()``) at
    ``T_map_cam`` (4, 4). scene: materials (drop-out); rng: noise and drop-outs.

    Back-projection of a valid pixel (u, v): ``p_cam = ray(u, v) · depth / ray_z`` with
    ``ray = camera.unproject``; it lies within ``noise_clip_sigma · σ(range)`` of the surface.
    """
    view = cast_camera(raycaster, camera, T_map_cam)
    hits = view.hits
    n = hits.range_m.size
    noise = truncated_normal(rng, n, model.noise_clip_sigma)
    drop_u = rng.random(n)
    r = hits.range_m
    ray_z = view.rays_cam[:, 2]
    cos_inc = np.abs(_vec.dot_rows(hits.normal, view.dirs_map))
    p_mat = np.nan_to_num(surface.depth_dropout(scene, hits.instance_id), nan=1.0)
    p_obl = np.clip((model.cos_full - cos_inc) / (model.cos_full - model.cos_cutoff), 0.0, 1.0)
    p_drop = 1.0 - (1.0 - p_mat) * (1.0 - p_obl)
    ok = hits.hit & (r >= model.range_min_m) & (r <= model.range_max_m) & (drop_u >= p_drop)
    with np.errstate(invalid="ignore"):
        r_meas = r + model.sigma_m(r) * noise
        depth = np.where(ok, r_meas * ray_z, np.nan)
        depth_true = np.where(hits.hit, r * ray_z, np.nan)
    shape = (view.height, view.width)
    return DepthImage(
        depth_m=depth.astype(np.float32).reshape(shape),
        depth_true_m=depth_true.reshape(shape),
        range_true_m=r.reshape(shape),
        instance_id=hits.instance_id.reshape(shape),
    )
