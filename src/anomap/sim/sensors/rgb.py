"""Colour camera lit by the robot's own lamp: shading, auto-exposure, sensor noise, gamma.

In a plenum, a garage soffit or a furnace pit the only light is the platform's lamp, mounted
at the camera. The irradiance of a surface point at range r with incidence cosine cos θ is
``lamp_rgb · cos θ / r²`` (a point source's inverse-square law), plus a small ``ambient``
term so surfaces seen edge-on are not pitch black; the linear signal is
``reflectance × irradiance × gain``. Auto-exposure picks the gain that puts a percentile of the
frame's luminance at a target level, as camera AE loops do. Noise is photon shot noise
(Gaussian approximation of Poisson, σ² = signal · full-well⁻¹ in full-scale units) plus read
noise, then the sRGB-like gamma and 8-bit quantisation.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel, PinholeCamera
from anomap.errors import InputError
from anomap.sim import _parallel, _vec, surface
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Scene
from anomap.sim.sensors._common import CameraView, cast_camera

FloatArray = NDArray[np.float64]

#: Pixels per block of the per-pixel shading: its (B, 3) temporaries (768 kB) stay in cache
#: instead of streaming 50 MB arrays of a 1080p frame through memory per operation.
_BLOCK = 1 << 15

#: Rec. 709 luminance weights (for auto-exposure).
_LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


@dataclass(frozen=True, slots=True)
class RgbModel:
    """A colour camera with an onboard lamp.

    width, height, hfov_deg, vfov_deg: the default pinhole (``camera()``).
    auto_exposure: gain from ``ae_percentile`` of the luminance → ``ae_target`` (0..1 linear);
        otherwise ``gain`` (linear full-scale units per unit reflected irradiance).
    ambient: irradiance added everywhere (units of ``scene.lamp_rgb`` at 1 m; 0.002 equals the
        lamp at 22 m: a dark site).
    full_well_e: electrons at full scale (shot noise); read_noise_e: electrons rms.
    gamma: output encoding ``v = linear^(1/gamma)``.
    """

    name: str
    width: int = 1920
    height: int = 1080
    hfov_deg: float = 70.0
    vfov_deg: float = 43.0
    auto_exposure: bool = True
    ae_percentile: float = 95.0
    ae_target: float = 0.7
    gain: float = 1.0
    max_gain: float = 1e4
    ambient: float = 0.002
    full_well_e: float = 6000.0
    read_noise_e: float = 3.0
    gamma: float = 2.2
    frame_rate_hz: float = 30.0

    def __post_init__(self) -> None:
        if not 0 < self.ae_percentile <= 100 or not 0 < self.ae_target <= 1:
            msg = f"rgb {self.name!r}: ae_percentile must be in (0, 100], ae_target in (0, 1]"
            raise InputError(msg)

    def camera(self) -> PinholeCamera:
        """The ideal pinhole of this model's resolution and field of view."""
        return PinholeCamera.from_fov(
            self.width, self.height, hfov_deg=self.hfov_deg, vfov_deg=self.vfov_deg
        )


#: The L515's colour camera (datasheet: 1920 × 1080, 70° × 43°, 30 Hz; STF-Inspector Table 1).
#: Full well and read noise are typical of a 1.4 µm CMOS pixel (assumption: ~6000 e⁻, 3 e⁻).
L515_RGB = RgbModel("Intel RealSense L515 RGB")
#: FLIR Blackfly S 3.2 MP with the 2.7 mm-class wide lens's central crop is Charron et al.'s SLAM
#: camera; the inspection camera there is 50.8° × 38.6° (Charron et al. Table 1), here at
#: 2048 × 1536.
BLACKFLY_INSPECTION = RgbModel(
    "FLIR Blackfly S inspection",
    width=2048,
    height=1536,
    hfov_deg=50.8,
    vfov_deg=38.6,
    full_well_e=10500.0,
    read_noise_e=2.5,
)


@dataclass(frozen=True, slots=True)
class RgbImage:
    """One colour frame and its truth.

    rgb: (H, W, 3) uint8, rgb8 order. instance_id: (H, W) int32 (0: nothing hit).
    reflectance: (H, W, 3) float32 true diffuse reflectance 0..1 (albedo × texture × patch
        colours; NaN where nothing is hit). gain: the exposure gain used.
    """

    rgb: NDArray[np.uint8]
    instance_id: NDArray[np.int32]
    reflectance: NDArray[np.float32]
    gain: float


def render_rgb(
    raycaster: SceneRaycaster,
    scene: Scene,
    camera: CameraModel,
    T_map_cam: ArrayLike,
    model: RgbModel,
    rng: np.random.Generator,
) -> RgbImage:
    """One frame of ``model`` through ``camera`` (e.g. ``model.camera()``) at ``T_map_cam``,
    lit by ``scene.lamp_rgb`` at the camera centre. rng: shot and read noise."""
    n_pixels = camera.width * camera.height
    # The frame's shot/read noise does not depend on the scene: draw it (one call) on another
    # core while the frame is cast and shaded. float32 like the rest of the exposure chain.
    noise = _parallel.background(lambda: rng.standard_normal((n_pixels, 3), dtype=np.float32))
    # Unrefined: Embree's hit distances (~1e-6 relative, µm) are far finer than anything the
    # shading resolves (textures, patch edges at mm to cm); the normals are exact either way.
    view = cast_camera(raycaster, camera, T_map_cam, refine=False)
    n = view.hits.range_m.size
    radiance, reflectance, gain = _shade(scene, view, model)
    z = noise.result()
    if z.shape != (n, 3):  # cast_camera casts every pixel: width × height rays
        msg = f"drew noise for {n_pixels} pixels, but the camera cast {n}"
        raise RuntimeError(msg)
    lut = _gamma_lut(model.gamma)
    encoded = np.empty((n, 3), dtype=np.uint8)
    gain32 = np.float32(gain)
    full_well = np.float32(model.full_well_e)
    read_var = np.float32((model.read_noise_e / model.full_well_e) ** 2)

    def expose(sl: slice) -> None:
        # signal = clip(radiance · gain, 0); noisy = clip(signal + σ z, 0, 1), in place.
        signal = radiance[sl] * gain32
        np.clip(signal, 0.0, None, out=signal)
        # Shot noise (variance = signal / full well, in full-scale units) and read noise.
        sigma = signal / full_well
        sigma += read_var
        np.sqrt(sigma, out=sigma)
        noisy = z[sl]
        noisy *= sigma
        noisy += signal
        np.clip(noisy, 0.0, 1.0, out=noisy)
        # Gamma through a 16-bit lookup table: a power per channel of a 1080p frame costs
        # more than the rest of the shading, and 16 bits of linear signal round to the same
        # 8-bit codes.
        noisy *= np.float32(65535.0)
        np.rint(noisy, out=noisy)
        np.take(lut, noisy.astype(np.int32), out=encoded[sl])

    _parallel.for_blocks(expose, n, _BLOCK)
    shape = (view.height, view.width)
    return RgbImage(
        rgb=encoded.reshape((*shape, 3)),
        instance_id=view.hits.instance_id.reshape(shape),
        reflectance=reflectance.reshape((*shape, 3)),
        gain=float(gain),
    )


def _shade(
    scene: Scene, view: CameraView, model: RgbModel
) -> tuple[NDArray[np.float32], NDArray[np.float32], float]:
    """Linear radiance (N, 3) and true reflectance (N, 3, NaN for a miss) of every pixel of
    ``view`` (read-only float32), and the auto-exposure (or fixed) gain."""
    hits = view.hits
    n = hits.range_m.size
    hit = hits.hit
    # Shade the hit pixels only; when every pixel hits (a closed room) there is nothing to
    # gather or scatter. np.take: ~2x faster than fancy indexing for (N, 3) rows.
    idx = None if hit.all() else np.flatnonzero(hit)

    def at_hits(a: NDArray[Any]) -> NDArray[Any]:
        return a if idx is None else np.take(a, idx, axis=0)

    normal = at_hits(hits.normal)
    refl_hit = surface.surface_rgb(scene, at_hits(hits.instance_id), at_hits(hits.point), normal)
    dirs = at_hits(view.dirs_map)
    r = at_hits(hits.range_m)
    m = r.size
    lamp = np.asarray(scene.lamp_rgb, dtype=np.float32)[None, :]
    ambient = np.float32(model.ambient)
    # Geometry (cos θ / r²) in float64, then light and exposure in float32: the output is an
    # 8-bit code through a 16-bit table, far coarser than float32's 6e-8 (the same model in
    # fewer bytes and SIMD lanes twice as wide).
    reflectance_hit = np.empty((m, 3), dtype=np.float32)
    radiance_hit = np.empty((m, 3), dtype=np.float32)
    luma_hit = np.empty(m, dtype=np.float32)

    def light(sl: slice) -> None:
        geo = np.abs(_vec.dot_rows(normal[sl], dirs[sl]))
        rr = r[sl] * r[sl]
        np.maximum(rr, 1e-6, out=rr)
        geo /= rr
        irradiance = lamp * geo.astype(np.float32)[:, None]
        irradiance += ambient
        refl = reflectance_hit[sl]
        refl[...] = refl_hit[sl]
        np.multiply(refl, irradiance, out=radiance_hit[sl])
        # luminance, as _vec.dot_vec sums it (float32)
        rad, lum = radiance_hit[sl], luma_hit[sl]
        np.multiply(rad[:, 0], _LUMA[0], out=lum)
        lum += rad[:, 2] * np.float32(_LUMA[2])
        lum += rad[:, 1] * np.float32(_LUMA[1])

    # Per block of pixels (see _BLOCK): the same arithmetic, in cache, on all cores.
    _parallel.for_blocks(light, m, _BLOCK)
    if idx is None:
        radiance, reflectance, luma = radiance_hit, reflectance_hit, luma_hit
    else:
        radiance = np.zeros((n, 3), dtype=np.float32)
        radiance[idx] = radiance_hit
        reflectance = np.full((n, 3), np.nan, dtype=np.float32)
        reflectance[idx] = reflectance_hit
        luma = np.zeros(n, dtype=np.float32)  # a miss is black
        luma[idx] = luma_hit
    if model.auto_exposure:
        level = float(np.percentile(luma, model.ae_percentile)) if n else 0.0
        gain = min(model.ae_target / level, model.max_gain) if level > 0 else model.max_gain
    else:
        gain = model.gain
    radiance.flags.writeable = False
    reflectance.flags.writeable = False
    return radiance, reflectance, float(gain)


@functools.lru_cache(maxsize=8)
def _gamma_lut(gamma: float) -> NDArray[np.uint8]:
    """8-bit code of each 16-bit linear level, ``round(255 · level^(1/gamma))`` (read-only)."""
    lut = np.rint(255.0 * np.linspace(0.0, 1.0, 65536) ** (1.0 / gamma)).astype(np.uint8)
    lut.flags.writeable = False
    return lut
