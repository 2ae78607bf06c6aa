"""``anomap calibrate thermal-offset``'s job (STF-Inspector Eq. 1–3) on a simulated recording of a
heated target."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from anomap.jobs.calibrate import calibrate_thermal_offset, write_offset_yaml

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
