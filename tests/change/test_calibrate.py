"""Thermal–colour offset calibration (STF-Inspector Eq. 1–3): synthetic images and the simulator."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from anomap.change.calibrate import (
    calibrate_thermal_offset,
    estimate_offset,
    fit_baseline_and_offset,
    ideal_thermal_pixels,
    map_color_to_thermal,
    target_blob,
    write_offset_yaml,
)
from anomap.errors import CalibrationError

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


# ----------------------------------------------------------------------------------------------
# the simulator: a heated dark plate on a light wall, the rig's real mounting (+ a mount error)


def _target_recording(out: Path, *, theta_deg: float) -> tuple[Path, Path, float]:
    """A stop-and-capture recording of a heated plate at 0.9, 1.3 and 1.8 m; the thermal
    camera turned by ``theta_deg`` about its y axis (the seed's installation error θ).
    Returns the folder, the rig and f_T."""
    from anomap.sim import geometry as geo
    from anomap.sim.platforms import PlatformConfig, stop_and_capture
    from anomap.sim.rigs import RigConfig, build_sim_rig
    from anomap.sim.scene import Material, Scene, SceneObject
    from anomap.sim.simulate import InspectionPlan, SimConfig, write_inspection

    wall_v, wall_t = geo.box((3.0, 0.0, 1.5), (0.05, 4.0, 3.0))
    plate_v, plate_t = geo.box((2.9725, 0.0, 1.5), (0.005, 0.16, 0.16))
    light = Material("wall", (0.8, 0.8, 0.78), "none", emissivity=0.95)
    dark = Material("target", (0.05, 0.05, 0.05), "none", emissivity=0.95)
    scene = Scene(
        name="calibration_target",
        objects=(
            SceneObject(1, "wall", "wall", wall_v, wall_t.astype(np.int32), light, 22.0),
            SceneObject(2, "plate", "target", plate_v, plate_t.astype(np.int32), dark, 45.0),
        ),
        ambient_temperature_c=22.0,
        reflected_temperature_c=22.0,
        bounds_m=((-1.0, -2.0, 0.0), (3.0, 2.0, 3.0)),
    )
    rig = build_sim_rig(
        ("rgb", "depth_l515", "thermal_lepton"),
        "stop_and_capture",
        RigConfig(),
        scale=0.25,
        mast_height_m=1.5,
    )
    th = rig.sensor("thermal")
    a = math.radians(theta_deg)
    R = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    T = th.T_base_sensor.copy()
    T[:3, :3] = T[:3, :3] @ R
    rig = dataclasses.replace(
        rig,
        sensors=tuple(
            dataclasses.replace(s, T_base_sensor=T) if s.name == "thermal" else s
            for s in rig.sensors
        ),
    )
    # a thin plate: a thick one shows its sides differently to the two cameras (a ~0.3 px
    # bias); the hub 0.9–1.8 m from the plate's face, level, looking along +x, a little
    # off-axis in y
    points = np.array(
        [[2.97 - 0.05 - d, y, 0.0] for d, y in ((0.9, 0.05), (1.3, -0.1), (1.8, 0.2))]
    )
    cfg = PlatformConfig(captures_per_point=1, shift_m=0.0, shift_yaw_deg=0.0, mast_jitter_m=0.0)
    platform = stop_and_capture(points, cfg, rng=np.random.default_rng(0))
    config = SimConfig(scene="plenum", format="folder", scale=0.25)
    plan = InspectionPlan(
        config,
        0,
        (),
        scene,
        platform,
        rig,
        1_700_000_000_000_000_000,
        round(platform.duration_s * 1e9),
    )
    write_inspection(plan, out)
    assert th.camera is not None
    return out / "recording", out / "rig.yaml", float(th.camera.K[0, 0])


def test_offset_from_simulated_recording_matches_mount_truth(tmp_path: Path) -> None:
    theta_deg = 1.5
    rec, rig, f_t = _target_recording(tmp_path / "sim", theta_deg=theta_deg)
    cal = calibrate_thermal_offset(rec, rig)
    assert cal.fit.n_pairs == 3
    # the rig's real baseline: the thermal camera 6 cm left of the colour camera (sim/rigs.py)
    assert cal.fit.baseline_m[0] == pytest.approx(0.06, abs=1e-3)
    # Eq. 3: C = −f_T tan θ
    expected = -f_t * math.tan(math.radians(theta_deg))
    # (a 64 x 48 thermal image at this scale: centroids good to a few tenths of a pixel; at
    # full scale, 160 x 120, C_u = -3.95 px against -3.86, docs/change-data.md)
    assert cal.fit.offset_px[0] == pytest.approx(expected, abs=0.5)
    assert cal.fit.offset_px[1] == pytest.approx(0.0, abs=0.5)
    assert cal.fit.theta_deg[0] == pytest.approx(theta_deg, abs=0.5)
    assert all(abs(p.target_temperature_c - 45.0) < 3.0 for p in cal.pairs)
    zs = sorted(p.z_m for p in cal.pairs)
    assert zs == pytest.approx([0.9, 1.3, 1.8], abs=0.03)
    out = write_offset_yaml(tmp_path / "offset.yaml", cal)
    assert "offset_px" in out.read_text()
    both = calibrate_thermal_offset(rec, rig, fit="baseline_and_offset")
    assert both.fit.baseline_m[0] == pytest.approx(0.06, abs=0.02)
