"""Thermal camera: radiometry, NETD noise, quantisation, truth per pixel, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anomap.sim import surface
from anomap.sim.raycast import SceneRaycaster
from anomap.sim.scene import Scene
from anomap.sim.sensors.thermal import (
    A70,
    KELVIN_OFFSET,
    LEPTON_35,
    XT2_640,
    apparent_temperature_k,
    render_thermal,
)

from .conftest import CABINET_ID, R_MAP_CAM_PLUS_X, ROOM_ID, pose

T_CAM = pose(R_MAP_CAM_PLUS_X, (0.0, 0.0, 1.2))


def test_presets() -> None:
    assert (LEPTON_35.width, LEPTON_35.height) == (160, 120)
    assert (A70.width, A70.height, A70.hfov_deg, A70.vfov_deg) == (640, 480, 51.0, 39.0)
    assert (XT2_640.width, XT2_640.height) == (640, 512)
    assert all(m.netd_k <= 0.05 for m in (LEPTON_35, A70, XT2_640))


def test_pixels_match_their_objects_truth(raycaster: SceneRaycaster, scene: Scene) -> None:
    camera = LEPTON_35.camera()
    img = render_thermal(raycaster, scene, camera, T_CAM, LEPTON_35, np.random.default_rng(0))
    assert img.centikelvin.dtype == np.uint16 and img.centikelvin.shape == (120, 160)
    # Recover each pixel's hit point to exclude the hot-spot patch.
    rays = camera.unproject(
        np.stack(np.meshgrid(np.arange(160.0), np.arange(120.0)), -1).reshape(-1, 2)
    )[0]
    hits = raycaster.cast(T_CAM[:3, 3], rays @ T_CAM[:3, :3].T)
    np.testing.assert_array_equal(hits.instance_id.reshape(120, 160), img.instance_id)
    patch = surface.in_patch(scene, hits.instance_id, hits.point).reshape(120, 160)
    room = (img.instance_id == ROOM_ID) & ~patch  # ε = 1 surface
    assert room.sum() > 10000 and patch.sum() > 50
    np.testing.assert_allclose(img.apparent_k[room], 20.0 + KELVIN_OFFSET, rtol=0, atol=1e-9)
    assert np.abs(img.temperature_k - img.apparent_k).max() <= 3 * LEPTON_35.netd_k
    assert (
        0.8 * LEPTON_35.netd_k < (img.temperature_k - img.apparent_k).std() < 1.2 * LEPTON_35.netd_k
    )
    np.testing.assert_array_equal(
        img.centikelvin, np.rint(img.temperature_k * 100).astype(np.uint16)
    )
    # The hot spot is up to 15 K warmer; the true surface temperature is kept per pixel.
    assert img.apparent_k[patch].max() == pytest.approx(35.0 + KELVIN_OFFSET, abs=0.5)
    np.testing.assert_allclose(img.surface_temperature_c[room], 20.0)


def test_low_emissivity_reflects_the_surroundings(raycaster: SceneRaycaster, scene: Scene) -> None:
    T = pose(R_MAP_CAM_PLUS_X, (0.5, 1.0, 0.5))  # facing the cabinet's -x face
    img = render_thermal(
        raycaster, scene, LEPTON_35.camera(), T, LEPTON_35, np.random.default_rng(1)
    )
    cab = img.instance_id == CABINET_ID
    assert cab.sum() > 1000
    expected = (0.3 * (35 + KELVIN_OFFSET) ** 4 + 0.7 * (18 + KELVIN_OFFSET) ** 4) ** 0.25
    np.testing.assert_allclose(img.apparent_k[cab], expected, rtol=1e-12)
    assert expected < 30 + KELVIN_OFFSET  # a shiny warm cabinet looks cold
    # A camera set to the cabinet's emissivity (and the right reflected temperature) reads it.
    set_right = dataclasses.replace(LEPTON_35, camera_emissivity=0.3)
    img2 = render_thermal(
        raycaster, scene, LEPTON_35.camera(), T, set_right, np.random.default_rng(1)
    )
    np.testing.assert_allclose(img2.apparent_k[cab], 35 + KELVIN_OFFSET, rtol=1e-12)


def test_apparent_temperature_formula() -> None:
    t = apparent_temperature_k(np.array([300.0, 350.0]), np.array([1.0, 0.5]), 290.0)
    np.testing.assert_allclose(t, [300.0, ((350.0**4 + 290.0**4) / 2) ** 0.25])


def test_same_seed_same_frame(raycaster: SceneRaycaster, scene: Scene) -> None:
    cam = LEPTON_35.camera()
    a = render_thermal(raycaster, scene, cam, T_CAM, LEPTON_35, np.random.default_rng(5))
    b = render_thermal(raycaster, scene, cam, T_CAM, LEPTON_35, np.random.default_rng(5))
    np.testing.assert_array_equal(a.temperature_k, b.temperature_k)
    np.testing.assert_array_equal(a.centikelvin, b.centikelvin)
