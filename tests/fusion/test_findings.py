"""Findings from per-point fields: one place, all its modalities; boxes, areas, confidence."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anomap.core.findings import Finding, pca_box
from anomap.errors import InputError
from anomap.fusion import FusionConfig, ModalityValues, fuse
from anomap.fusion.findings import projected_area_m2


def test_projected_area_of_a_rotated_slab() -> None:
    # pca_box itself: tests/core/test_findings.py
    rng = np.random.default_rng(0)
    local = rng.uniform([-0.5, -0.2, -0.01], [0.5, 0.2, 0.01], (4000, 3))
    a = np.radians(30)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    p = np.einsum("ij,kj->ki", R, local) + np.array([1.0, 2.0, 3.0])
    box = pca_box(p)
    hull = projected_area_m2(p, box, voxel_size_m=0.01, mode="hull")
    voxel = projected_area_m2(p, box, voxel_size_m=0.01, mode="voxel")
    assert hull == pytest.approx(0.4, rel=0.03)
    assert voxel < 0.7 * hull  # one random point per cm² fills 63 % of the 1 cm squares
    grid = board(0.005)[:40000]  # a dense grid fills them all
    assert projected_area_m2(grid, pca_box(grid), voxel_size_m=0.01, mode="voxel") == pytest.approx(
        projected_area_m2(grid, pca_box(grid), voxel_size_m=0.01, mode="hull"), rel=0.05
    )
    one = projected_area_m2(p[:1], pca_box(p[:1]), voxel_size_m=0.01)
    assert one == pytest.approx(1e-4)


def board(spacing: float = 0.01) -> np.ndarray:
    x, z = np.meshgrid(np.arange(0, 2, spacing), np.arange(0, 1, spacing))
    return np.column_stack([x.ravel(), np.zeros(x.size), z.ravel()])


def fields(p: np.ndarray) -> tuple[ModalityValues, ModalityValues]:
    """A hot (70 °C) spot next to a leak (60 dB) at x = 0.4, a leak alone (58 dB) at x = 1.5,
    a tiny hot point at x = 1.0; 22 °C, 30 dB elsewhere."""
    n = len(p)
    t = np.full(n, 22.0)
    s = np.full(n, 30.0)
    d = lambda x, z: np.hypot(p[:, 0] - x, p[:, 2] - z)  # noqa: E731
    t[d(0.4, 0.6) < 0.05] = 70.0
    s[d(0.45, 0.45) < 0.15] = 60.0
    s[d(1.5, 0.5) < 0.1] = 58.0
    t[d(1.0, 0.2) < 0.005] = 55.0
    count = np.full(n, 6)
    frame = np.arange(n) % 6
    return ModalityValues(t, t, count, frame), ModalityValues(s, s - 3, count, frame)


def test_one_place_with_two_alarms_is_one_finding() -> None:
    p = board()
    thermal, acoustic = fields(p)
    result = fuse(p, thermal=thermal, acoustic=acoustic)
    alarms = [f for f in result.findings if f.level == "alarm"]
    assert [f.modalities for f in alarms] == [("thermal", "acoustic"), ("acoustic",), ("thermal",)]
    assert [f.id for f in result.findings] == list(range(1, len(result.findings) + 1))
    assert {f.kind for f in result.findings} == {"alarm"}  # warnings too: the fusion's
    both, leak, tiny = alarms
    assert both.stat("thermal").peak == 70.0 and both.stat("acoustic").peak == 60.0
    assert both.stat("thermal").points == int((thermal.max > 50).sum() - (thermal.max == 55).sum())
    assert both.stat("acoustic").mean == 60.0 and both.stat("acoustic").frames
    assert both.stat("thermal").views == 6 and not both.low_confidence
    assert np.linalg.norm(np.asarray(leak.center_m) - [1.5, 0, 0.5]) < 0.02
    assert leak.area_m2 == pytest.approx(np.pi * 0.1**2, rel=0.1)
    assert tiny.low_confidence and "points" in tiny.confidence_notes[0]
    fid = result.fields["finding_id"]
    assert set(np.unique(fid).tolist()) == {0, 1, 2, 3}
    assert fid.dtype == np.int32 and result.fields["rgb"].shape == (len(p), 3)
    common = result.fields["common_alarm"].astype(bool)
    assert common.any() and set(fid[common].tolist()) == {both.id}
    assert not result.reflections and not result.sources


def test_extended_adds_findings_after_the_fusions_and_on_the_map() -> None:
    p = board()
    thermal, acoustic = fields(p)
    result = fuse(p, thermal=thermal, acoustic=acoustic)
    k = len(result.findings)
    free = np.flatnonzero(result.fields["finding_id"] == 0)[:5]
    spall = Finding(
        99, "alarm", (), (0.0, 0.0, 0.0), pca_box(p[free]), (), 0.01, "defect:spall", 5, True,
        defect_class="spall", point_indices=tuple(int(i) for i in free), kind="defect",
    )  # fmt: skip
    more = result.extended([spall])
    assert [f.id for f in more.findings] == list(range(1, k + 2))
    assert more.findings[-1].kind == "defect" and more.findings[:k] == result.findings
    fid = more.fields["finding_id"]
    assert fid.dtype == np.int32 and (fid[free] == k + 1).all()
    assert (np.delete(fid, free) == np.delete(result.fields["finding_id"], free)).all()
    assert (result.fields["finding_id"][free] == 0).all()  # the result itself is unchanged
    assert more.fields["rgb"] is result.fields["rgb"]


def test_few_views_make_a_finding_low_confidence() -> None:
    p = board()
    _, acoustic = fields(p)
    few = ModalityValues(acoustic.max, None, np.full(len(p), 2), None)
    result = fuse(p, thermal=None, acoustic=few)
    assert all(f.modalities == ("acoustic",) for f in result.findings)
    assert all(f.low_confidence for f in result.findings)
    assert all(f.stat("acoustic").peak_frame is None for f in result.findings)
    strict = FusionConfig.model_validate({"findings": {"min_views": 2}})
    assert not any(f.low_confidence for f in fuse(p, acoustic=few, config=strict).findings)


def test_alarm_levels_are_the_configs() -> None:
    p = board()
    thermal, acoustic = fields(p)
    high = FusionConfig.model_validate({"alarms": {"thermal_alarm_c": 80, "acoustic_alarm_db": 59}})
    result = fuse(p, thermal=thermal, acoustic=acoustic, config=high)
    assert [f.modalities for f in result.findings if f.level == "alarm"] == [("acoustic",)]
    # the 70 °C spot is far above its 22 °C wall: a warning under an 80 °C alarm
    warnings = [f for f in result.findings if f.level == "warning"]
    warning = max(warnings, key=lambda f: f.point_count)
    assert warnings[0] is warning  # the largest contrast first
    assert warning.stat("thermal").peak == 70.0 and warning.contrast_c == pytest.approx(48.0)


def test_finding_json_round_trip() -> None:
    p = board()
    thermal, acoustic = fields(p)
    for f in fuse(p, thermal=thermal, acoustic=acoustic).findings:
        text = json.dumps(f.to_json(), allow_nan=False)
        back = Finding.from_json(json.loads(text))
        assert back == f and back.point_indices == ()
    with pytest.raises(InputError, match="malformed"):
        Finding.from_json({"id": 3, "level": "alarm"})


def test_inputs_are_checked() -> None:
    p = board(0.1)
    with pytest.raises(InputError, match="label this map"):
        fuse(p, thermal=ModalityValues(np.zeros(3)))
    with pytest.raises(InputError, match="count"):
        ModalityValues(np.zeros(3), count=np.zeros(2))
    assert fuse(p).findings == ()
    cloud_fields = {"spl_db_max": np.full(len(p), 60.0), "acoustic_count": np.full(len(p), 5)}
    v = ModalityValues.from_fields(cloud_fields, "acoustic")
    assert v.count is not None and v.frame_of_max is None and v.mean is None
    with pytest.raises(InputError, match="temperature_c_max"):
        ModalityValues.from_fields(cloud_fields, "thermal")
    named = ModalityValues.from_fields({"T": np.zeros(len(p))}, "thermal", names={"max": "T"})
    assert len(named) == len(p)


def look_at(center: np.ndarray, target: np.ndarray) -> np.ndarray:
    z = (target - center) / np.linalg.norm(target - center)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = center
    return T


def test_a_hot_spot_beside_a_leak_is_one_finding_even_where_the_blob_stops_short() -> None:
    from anomap.core.camera import PinholeCamera
    from anomap.fusion import AcousticView

    p = board()
    leak, relay = np.array([1.0, 0.0, 0.45]), np.array([1.0, 0.0, 0.7])  # 0.25 m apart
    n = len(p)
    t = np.where(np.linalg.norm(p - relay, axis=1) < 0.03, 68.0, 22.0)
    s = np.where(np.linalg.norm(p - leak, axis=1) < 0.1, 58.0, 30.0)  # a 0.12 m gap to the relay
    frame = np.zeros(n, dtype=np.int64)
    thermal = ModalityValues(t, t, np.full(n, 5), frame)
    acoustic = ModalityValues(s, s, np.full(n, 5), frame)
    camera = PinholeCamera.from_fov(64, 48, hfov_deg=90.0, vfov_deg=51.0)
    views = []
    for k, x in enumerate(np.linspace(-1.0, 3.0, 6)):
        T = look_at(np.array([x, 3.0, 0.7]), np.array([1.0, 0.0, 0.6]))
        p_cam = np.linalg.inv(T)[:3, :3] @ leak + np.linalg.inv(T)[:3, 3]
        uv, ok = camera.project(p_cam[None, :])
        assert ok[0]
        views.append(AcousticView(k, T, camera, peaks_uv=uv, peaks_db=np.array([58.0])))
    together = fuse(p, thermal=thermal, acoustic=acoustic, acoustic_views=views)
    (one,) = together.findings
    assert one.modalities == ("thermal", "acoustic")
    source = one.stat("acoustic").source
    assert source is not None and np.linalg.norm(np.asarray(source.position_m) - leak) < 0.02
    assert np.linalg.norm(np.asarray(one.stat("acoustic").location_m) - leak) < 0.02
    apart = fuse(p, thermal=thermal, acoustic=acoustic)  # no views: no source to tie them
    assert sorted(f.modalities for f in apart.findings) == [("acoustic",), ("thermal",)]
