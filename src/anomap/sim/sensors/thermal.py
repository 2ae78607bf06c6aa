"""Radiometric thermal camera: apparent temperature per pixel, NETD noise, centikelvin output.

Radiometry (broadband): a surface of emissivity ε at T_s, reflecting surroundings at T_refl,
sends ``W = ε σ T_s⁴ + (1 − ε) σ T_refl⁴`` (Stefan–Boltzmann law, σ = 5.670e-8 W m⁻² K⁻⁴;
e.g. Vollmer & Möllmann, "Infrared Thermal Imaging", 2nd ed., Sec. 1.3 and 2.3). A radiometric
camera set to emissivity ε_c and reflected temperature T_rc inverts the same equation:
``T_app = ((W/σ − (1 − ε_c) T_rc⁴) / ε_c)^(1/4)``. With ε_c = 1 (the default) it reports the
blackbody-equivalent temperature of the radiance, which is what the seeds' cameras export.
Real cameras integrate Planck's law over 7.5–14 µm, not T⁴; for ε = 1, or ε_c = ε and
T_rc = T_refl, both give the surface temperature exactly, and elsewhere the broadband law
slightly overstates the reflected part. The atmosphere is taken as transparent (indoor
ranges of a few metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel, PinholeCamera
from anomap.errors import InputError
from anomap.sim import surface
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Scene
from anomap.sim.sensors._common import cast_camera, truncated_normal

FloatArray = NDArray[np.float64]

KELVIN_OFFSET = 273.15


@dataclass(frozen=True, slots=True)
class ThermalModel:
    """A radiometric LWIR camera.

    width, height, hfov_deg, vfov_deg: the default pinhole (TA-Mapping Eq. 4), see ``camera()``.
    netd_k: noise-equivalent temperature difference, the 1σ temporal noise per pixel (K),
        drawn from a Gaussian truncated at ``noise_clip_sigma`` σ.
    camera_emissivity: the emissivity the camera is set to (1.0: blackbody-equivalent).
    reflected_temperature_setting_c: the reflected temperature it is set to; None: the
        scene's ``reflected_temperature_c`` (a correctly set camera).
    bias_k: a systematic offset (the datasheet accuracy, e.g. ±2 K, is a bound on it; 0 by
        default so truth tests see only NETD).
    resolution_k: output quantisation (centikelvin: 0.01 K, FLIR/Lepton TLinear).
    """

    name: str
    width: int
    height: int
    hfov_deg: float
    vfov_deg: float
    netd_k: float
    camera_emissivity: float = 1.0
    reflected_temperature_setting_c: float | None = None
    bias_k: float = 0.0
    noise_clip_sigma: float = 3.0
    resolution_k: float = 0.01
    frame_rate_hz: float = 9.0

    def __post_init__(self) -> None:
        if not 0.0 < self.camera_emissivity <= 1.0:
            msg = f"thermal {self.name!r}: camera_emissivity must be in (0, 1]"
            raise InputError(msg)
        if self.netd_k < 0:
            msg = f"thermal {self.name!r}: netd_k must be >= 0"
            raise InputError(msg)

    def camera(self) -> PinholeCamera:
        """The ideal pinhole of this model's resolution and field of view."""
        return PinholeCamera.from_fov(
            self.width, self.height, hfov_deg=self.hfov_deg, vfov_deg=self.vfov_deg
        )


#: FLIR Lepton 3.5 (datasheet 500-0771-01): 160 × 120, 57° HFOV (VFOV from the 4:3 pixel
#: grid: 2 atan(0.75 tan 28.5°) = 44.3°), NETD < 50 mK, 8.7 Hz; STF-Inspector Table 1.
LEPTON_35 = ThermalModel("FLIR Lepton 3.5", 160, 120, 57.0, 44.3, netd_k=0.05, frame_rate_hz=8.7)
#: FLIR A70 with the 51° lens: 640 × 480, 51° × 39° (TA-Mapping Sec. 3.1), NETD < 45 mK
#: (FLIR A50/A70 datasheet), 30 Hz; 2 K accuracy (TA-Mapping) left to ``bias_k``.
A70 = ThermalModel("FLIR A70 51°", 640, 480, 51.0, 39.0, netd_k=0.045, frame_rate_hz=30.0)
#: DJI Zenmuse XT2, 13 mm lens: 640 × 512, 45° × 37°, NETD 50 mK (IR-SfM Sec. 3).
XT2_640 = ThermalModel(
    "DJI Zenmuse XT2 640 13 mm", 640, 512, 45.0, 37.0, netd_k=0.05, frame_rate_hz=30.0
)


@dataclass(frozen=True, slots=True)
class ThermalImage:
    """One thermal frame and its truth, (H, W) row-major.

    temperature_k: float64 apparent temperature with noise and bias, before quantisation.
    apparent_k: float64 noise-free apparent temperature (what an ideal camera with this
        model's settings reports).
    centikelvin: uint16 ``round(temperature_k · 100)`` (the 16UC1 image a writer stores).
    instance_id: int32 object seen by each pixel (0: nothing; the pixel then sees the
        surroundings at the reflected temperature).
    surface_temperature_c: float64 true surface temperature (NaN where nothing is hit).
    emissivity: float64 the seen surface's emissivity (NaN where nothing is hit).
    """

    temperature_k: FloatArray
    apparent_k: FloatArray
    centikelvin: NDArray[np.uint16]
    instance_id: NDArray[np.int32]
    surface_temperature_c: FloatArray
    emissivity: FloatArray


def apparent_temperature_k(
    surface_temperature_k: ArrayLike,
    emissivity: ArrayLike,
    reflected_temperature_k: float,
    *,
    camera_emissivity: float = 1.0,
    reflected_setting_k: float | None = None,
) -> FloatArray:
    """Temperature a radiometric camera reports for a grey surface (module docstring).

    surface_temperature_k, emissivity: (N,) or any shape (broadcast). Returns float64.
    """
    T_s = np.asarray(surface_temperature_k, dtype=np.float64)
    eps = np.asarray(emissivity, dtype=np.float64)
    T_r4 = float(reflected_temperature_k) ** 4
    W = eps * T_s**4 + (1.0 - eps) * T_r4
    T_rc = reflected_temperature_k if reflected_setting_k is None else reflected_setting_k
    W_obj = (W - (1.0 - camera_emissivity) * float(T_rc) ** 4) / camera_emissivity
    out: FloatArray = np.sign(W_obj) * np.abs(W_obj) ** 0.25
    return out


def render_thermal(
    raycaster: SceneRaycaster,
    scene: Scene,
    camera: CameraModel,
    T_map_cam: ArrayLike,
    model: ThermalModel,
    rng: np.random.Generator,
) -> ThermalImage:
    """One frame of ``model`` through ``camera`` (e.g. ``model.camera()``) at ``T_map_cam``.

    raycaster: the scene's geometry; scene: temperatures, patches and emissivities (it may
    differ from the raycaster's scene in those only). One ray per pixel centre (no optical
    blur). rng: the NETD noise; the same state gives identical frames.
    """
    view = cast_camera(raycaster, camera, T_map_cam)
    hits = view.hits
    hit = hits.hit
    t_refl_k = scene.reflected_temperature_c + KELVIN_OFFSET
    idx = np.flatnonzero(hit)
    n = hits.range_m.size
    t_surf_c = np.full(n, np.nan)
    eps = np.full(n, np.nan)
    ids = np.take(hits.instance_id, idx)  # np.take: faster than fancy indexing, same values
    t_surf_c[idx] = surface.surface_temperature_c(scene, ids, np.take(hits.point, idx, axis=0))
    eps[idx] = surface.emissivity(scene, ids)
    # A pixel that sees nothing sees the surroundings: a blackbody at the reflected temperature.
    apparent = apparent_temperature_k(
        np.where(hit, t_surf_c + KELVIN_OFFSET, t_refl_k),
        np.where(hit, eps, 1.0),
        t_refl_k,
        camera_emissivity=model.camera_emissivity,
        reflected_setting_k=(
            None
            if model.reflected_temperature_setting_c is None
            else model.reflected_temperature_setting_c + KELVIN_OFFSET
        ),
    )
    noisy = (
        apparent + model.bias_k + model.netd_k * truncated_normal(rng, n, model.noise_clip_sigma)
    )
    quantised_k = np.rint(noisy / model.resolution_k) * model.resolution_k
    ck = np.clip(np.rint(quantised_k * 100.0), 0, np.iinfo(np.uint16).max)
    shape = (view.height, view.width)
    return ThermalImage(
        temperature_k=noisy.reshape(shape),
        apparent_k=apparent.reshape(shape),
        centikelvin=ck.astype(np.uint16).reshape(shape),
        instance_id=hits.instance_id.reshape(shape),
        surface_temperature_c=t_surf_c.reshape(shape),
        emissivity=eps.reshape(shape),
    )
