"""Synthetic captures for the change-detection tests: a wall, a floor plate and a box, seen by a
small pinhole depth camera with a co-located thermal image (all analytic, no simulator)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anomap.change.capture import Capture, pixel_rays_z1
from anomap.core.camera import PinholeCamera

W, H = 96, 72
WALL_ID, FLOOR_ID, BOX_ID, BAR_ID = 1, 2, 3, 4


def camera() -> PinholeCamera:
    return PinholeCamera.from_fov(W, H, hfov_deg=70.0, vfov_deg=55.0)


def _box_faces(center: np.ndarray, size: np.ndarray) -> list[tuple[np.ndarray, int, np.ndarray]]:
    """Axis-aligned box as 6 (point, axis, sign) faces."""
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = center.copy()
            p[axis] += sign * size[axis] / 2
            faces.append((p, axis, np.array([sign])))
    return faces


def render(
    *,
    box_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    bar: bool = False,
    flat_bar: bool = False,
    leak_c: float = 0.0,
    ambient_c: float = 24.0,
    humidity: float = 0.5,
    T_map_cam: np.ndarray | None = None,
    seed: int = 0,
    noise_m: float = 0.0,
) -> Capture:
    """One capture, camera at the map origin looking along +z (optical frame = map frame
    unless T_map_cam is given): wall at z = 3 m, floor plate y = 0.6 m (below), a 0.5 m box
    centred at (0, 0, 2) moved by ``box_offset_m``; ``bar``: a foreign bar at (0.6, 0.3, 2.2);
    ``flat_bar``: a 25 mm thick foreign plate lying on the wall at (-0.6, -0.3) (the seed's
    "extra steel bars" on a tile: within any depth tolerance of the surface it rests on);
    ``leak_c``: the box's left half that much colder."""
    cam = camera()
    rays = pixel_rays_z1(cam)
    T = np.eye(4) if T_map_cam is None else T_map_cam
    origin = T[:3, 3]
    dirs = rays @ T[:3, :3].T
    n = rays.shape[0]
    depth_t = np.full(n, np.inf)
    ids = np.zeros(n, dtype=np.int32)

    def hit_plane(
        axis: int, value: float, inst: int, bounds: tuple[tuple[float, float], ...]
    ) -> None:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (value - origin[axis]) / dirs[:, axis]
            p = origin + t[:, None] * dirs
        ok = t > 0
        for ax, (lo, hi) in enumerate(bounds):
            if ax != axis:
                ok &= (p[:, ax] >= lo) & (p[:, ax] <= hi)
        closer = ok & (t < depth_t)
        depth_t[closer] = t[closer]
        ids[closer] = inst

    big = (-10.0, 10.0)
    hit_plane(2, 3.0, WALL_ID, (big, big, big))
    hit_plane(1, 0.6, FLOOR_ID, (big, big, (0.0, 3.0)))
    c = np.array([0.0, 0.0, 2.0]) + np.asarray(box_offset_m)
    s = np.array([0.5, 0.5, 0.5])
    for p, axis, _ in _box_faces(c, s):
        bounds = tuple((c[a] - s[a] / 2, c[a] + s[a] / 2) for a in range(3))
        hit_plane(axis, float(p[axis]), BOX_ID, bounds)
    if bar:
        bc, bs = np.array([0.6, 0.3, 2.2]), np.array([0.4, 0.12, 0.12])
        for p, axis, _ in _box_faces(bc, bs):
            bounds = tuple((bc[a] - bs[a] / 2, bc[a] + bs[a] / 2) for a in range(3))
            hit_plane(axis, float(p[axis]), BAR_ID, bounds)
    if flat_bar:
        fc, fs = np.array([-0.6, -0.3, 3.0 - 0.0125]), np.array([0.6, 0.12, 0.025])
        for p, axis, _ in _box_faces(fc, fs):
            bounds = tuple((fc[a] - fs[a] / 2, fc[a] + fs[a] / 2) for a in range(3))
            hit_plane(axis, float(p[axis]), BAR_ID, bounds)
    # z-depth in the camera frame = ray parameter (rays have z = 1 in the camera frame)
    depth = depth_t.astype(np.float32)
    if noise_m:
        depth += np.random.default_rng(seed).normal(0.0, noise_m, n).astype(np.float32)
    depth[~np.isfinite(depth_t)] = np.nan
    pts = origin + depth_t[:, None] * dirs
    thermal = np.full(n, ambient_c, dtype=np.float32)
    thermal[ids == BOX_ID] = ambient_c + 8.0
    if leak_c:
        thermal[(ids == BOX_ID) & (pts[:, 0] < c[0])] += np.float32(leak_c)
    thermal += np.random.default_rng(seed + 1).normal(0.0, 0.03, n).astype(np.float32)
    return Capture(
        stamp_ns=seed,
        depth_m=depth.reshape(H, W),
        depth_camera=cam,
        rays_z1=rays,
        T_map_cam=T,
        thermal_c=thermal.reshape(H, W),
        temperature_c=ambient_c,
        humidity=humidity,
        instance_mask=ids.reshape(H, W),
        instance_labels={WALL_ID: "wall", FLOOR_ID: "floor_plate", BOX_ID: "box", BAR_ID: "bar"},
    )


def pose(dx: float = 0.0, dy: float = 0.0, yaw_deg: float = 0.0) -> np.ndarray:
    """A camera pose shifted in x/y and turned about the camera's y axis."""
    a = np.radians(yaw_deg)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    T[:3, 3] = [dx, dy, 0.0]
    return T


def red_box_model(folder: Path) -> Path:
    """The yaml of a tiny semantic ONNX model (written to ``folder``) that labels red pixels
    'box', at the captures' size; skips the test without ONNX Runtime."""
    import pytest

    pytest.importorskip("onnxruntime")
    from tests.detect.test_onnx import _red_conv_model

    _red_conv_model(folder / "red.onnx", w=W, h=H)
    spec = folder / "red.yaml"
    spec.write_text(
        f"model: red.onnx\noutput: semantic\nclass_names: [box]\ninput_size: [{W}, {H}]\n"
        "resize: stretch\n"
    )
    return spec
