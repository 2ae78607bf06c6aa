"""Thermal–colour offset calibration (STF-Inspector Eq. 1–3), the kernels: synthetic images (the
job on a simulated recording: tests/jobs/test_calibrate.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anomap.errors import CalibrationError
from anomap.rig.thermal_offset import (
    estimate_offset,
    fit_baseline_and_offset,
    ideal_thermal_pixels,
    map_color_to_thermal,
    target_blob,
)

K_C = np.array([[685.0, 0.0, 480.0], [0.0, 685.0, 270.0], [0.0, 0.0, 1.0]])
K_T = np.array([[147.0, 0.0, 80.0], [0.0, 147.0, 60.0], [0.0, 0.0, 1.0]])


def _disk(
    shape: tuple[int, int], uv: np.ndarray, r: float, inside: float, out: float
) -> np.ndarray:
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    # anti-aliased disk: 3x3 supersampling, so the centroid is sub-pixel exact
    acc = np.zeros(shape)
    for dy in (-1 / 3, 0.0, 1 / 3):
        for dx in (-1 / 3, 0.0, 1 / 3):
            acc += ((xx + dx - uv[0]) ** 2 + (yy + dy - uv[1]) ** 2 <= r * r) / 9.0
    return out + (inside - out) * acc


def test_eq1_maps_a_point_through_the_stereo_geometry() -> None:
    # a point at X, z in the colour frame; the thermal camera L to its left (colour at +L in
    # the thermal frame): u_T = f_T (X + L) / z + c_T
    X, Y, z, L = 0.2, -0.1, 1.5, 0.06
    uv_c = np.array([[K_C[0, 0] * X / z + K_C[0, 2], K_C[1, 1] * Y / z + K_C[1, 2]]])
    uv_t = ideal_thermal_pixels(uv_c, [z], K_color=K_C, K_thermal=K_T, baseline_m=(L, 0.0))
    assert uv_t[0, 0] == pytest.approx(K_T[0, 0] * (X + L) / z + K_T[0, 2])
    assert uv_t[0, 1] == pytest.approx(K_T[1, 1] * Y / z + K_T[1, 2])
    shifted = map_color_to_thermal(
        uv_c, [z], K_color=K_C, K_thermal=K_T, baseline_m=(L, 0.0), offset_px=(2.0, -1.0)
    )
    assert shifted - uv_t == pytest.approx(np.array([[2.0, -1.0]]))


def test_offset_recovered_from_synthetic_heated_target_images() -> None:
    rng = np.random.default_rng(3)
    L = (0.06, 0.0)
    C_true = np.array([-2.6, 1.4])  # θ ≈ 1.0° and −0.5°
    uv_c_all, uv_t_all, z_all = [], [], []
    for z in (0.8, 1.2, 1.8, 2.5):
        target_c = np.array([480.0, 270.0]) + rng.uniform(-100, 100, 2)
        truth_t = map_color_to_thermal(
            target_c[None], [z], K_color=K_C, K_thermal=K_T, baseline_m=L, offset_px=C_true
        )[0]
        color = _disk((540, 960), target_c, 0.05 * K_C[0, 0] / z, 20.0, 200.0)
        color += rng.normal(0, 2.0, color.shape)
        thermal = _disk((120, 160), truth_t, 0.05 * K_T[0, 0] / z, 45.0, 22.0)
        thermal += rng.normal(0, 0.05, thermal.shape)
        bc = target_blob(color, polarity="dark")
        bt = target_blob(thermal, polarity="bright")
        assert bc is not None and bt is not None
        assert np.abs(bc.uv - target_c).max() < 0.05
        assert np.abs(bt.uv - truth_t).max() < 0.15
        uv_c_all.append(bc.uv)
        uv_t_all.append(bt.uv)
        z_all.append(z)
    fit = estimate_offset(uv_c_all, uv_t_all, z_all, K_color=K_C, K_thermal=K_T, baseline_m=L)
    assert fit.offset_px == pytest.approx(C_true, abs=0.15)
    assert fit.theta_deg[0] == pytest.approx(-math.degrees(math.atan(C_true[0] / 147.0)), abs=0.1)
    both = fit_baseline_and_offset(uv_c_all, uv_t_all, z_all, K_color=K_C, K_thermal=K_T)
    assert both.baseline_m[0] == pytest.approx(0.06, abs=0.004)
    assert both.offset_px == pytest.approx(C_true, abs=0.3)


def test_baseline_fit_needs_two_distances() -> None:
    with pytest.raises(CalibrationError, match="two or more distances"):
        fit_baseline_and_offset([[900, 500]], [[80, 60]], [1.0], K_color=K_C, K_thermal=K_T)


def test_no_target_in_a_flat_image() -> None:
    assert target_blob(np.full((40, 50), 3.0)) is None
