"""Driver realism (sim/realism.py): every time-field convention and stamp reference written by
the recording writer reads back to the same per-point times, so deskewing gives the same points."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud
from anomap.core.records import ScanRecord
from anomap.io.recording import open_recording
from anomap.io.recording.encode import POINTCLOUD2
from anomap.io.recording.writer import open_writer
from anomap.sim.realism import (
    IDEAL,
    DriverProfile,
    DriverRealism,
    draw_profile,
    driver_sweep,
    log_times,
    time_layout,
)

STAMP = 1_700_000_000_123_456_789
SWEEP_NS = 99_800_000


def _sweep(n: int = 3000) -> PointCloud:
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, SWEEP_NS * 1e-9, n))
    az = -2 * np.pi * 10.0 * t
    ring = rng.integers(0, 16, n)
    el = np.radians(-15.0 + 2.0 * ring)
    r = rng.uniform(1.0, 8.0, n)
    pos = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1) * r[:, None]
    return PointCloud(
        pos.astype(np.float32).astype(np.float64),
        {
            "intensity": rng.uniform(0, 100, n).astype(np.float32),
            "ring": ring.astype(np.uint16),
            "time_offset_s": t.astype(np.float32),
        },
    )


def _deskew(points: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Points moved with a yaw of 1 rad/s and 1 m/s along x at their times ``a`` (s after
    STAMP)."""
    c, s = np.cos(a), np.sin(a)
    x = c * points[:, 0] - s * points[:, 1] + a
    y = s * points[:, 0] + c * points[:, 1]
    return np.stack([x, y, points[:, 2]], 1)


CASES = [
    ("velodyne", "start", "firing"),
    ("velodyne", "end", "ring_major"),
    ("ouster", "start", "ring_scrambled"),
    ("hesai", "start", "firing"),
    ("hesai", "end", "ring_scrambled"),
    ("livox", "start", "ring_major"),
]


@pytest.mark.parametrize(("convention", "stamp_at", "order"), CASES)
@pytest.mark.parametrize("nan_rows", [False, True])
def test_time_convention_round_trip(
    tmp_path: Path, convention: str, stamp_at: str, order: str, nan_rows: bool
) -> None:
    cloud = _sweep()
    profile = DriverProfile(
        stamp_at=stamp_at,  # type: ignore[arg-type]
        time_field=convention,  # type: ignore[arg-type]
        point_order=order,  # type: ignore[arg-type]
        extra_dropout=0.05,
        nan_rows=nan_rows,
        packet_loss_probability=1.0,
    )
    out = driver_sweep(
        cloud,
        STAMP,
        sweep_ns=SWEEP_NS,
        azimuth_span_s=0.1,
        profile=profile,
        rng=np.random.default_rng(1),
    )
    assert out is not None
    header, published, index = out
    assert header == STAMP + (SWEEP_NS if stamp_at == "end" else 0)
    assert (index < 0).any() == nan_rows
    path = tmp_path / "rec"
    with open_writer(path, format="ros2-sqlite3") as writer:
        writer.add_topic("/points", POINTCLOUD2, layout=time_layout(convention))  # type: ignore[arg-type]
        writer.write("/points", ScanRecord(header, "lidar", published), log_ns=header + 10**8)
    with open_recording(path) as rec:
        (message,) = list(rec.messages(["/points"]))
    back = message.record
    assert isinstance(back, ScanRecord)
    assert back.stamp_ns == header
    kept = index[index >= 0]
    assert len(back.cloud) == kept.size  # NaN rows dropped on reading
    want = np.asarray(cloud.fields["time_offset_s"], np.float64)[kept]
    got = (back.stamp_ns - STAMP) * 1e-9 + back.cloud.fields["time_offset_s"]
    # float32 seconds: 1e-8 s; uint32 ns: 1 ns; float64 absolute seconds: ~0.3 us
    np.testing.assert_allclose(got, want, atol=1e-6)
    if stamp_at == "end":
        assert float(back.cloud.fields["time_offset_s"].max()) <= 1e-6
    np.testing.assert_allclose(
        _deskew(back.cloud.positions, got),
        _deskew(cloud.positions[kept], want),
        atol=1e-5,
    )


def test_ideal_is_the_default_and_draws_nothing() -> None:
    assert draw_profile(DriverRealism(), np.random.default_rng(0)) == IDEAL
    assert IDEAL.ideal


def test_randomised_profiles_vary_by_seed() -> None:
    cfg = DriverRealism(mode="randomised")
    profiles = [draw_profile(cfg, np.random.default_rng([s, 0, 20])) for s in range(40)]
    assert len({p.time_field for p in profiles}) >= 3
    assert {p.stamp_at for p in profiles} == {"start", "end"}
    assert all(p.imu_rate_hz in cfg.imu_rates_hz for p in profiles)
    assert all(abs(p.imu_clock_offset_ns) <= 5_000_000 for p in profiles)


def test_log_times_stay_in_order_and_after_the_stamp() -> None:
    stamps = 10**18 + np.arange(0, 10**9, 5_000_000, dtype=np.int64)
    profile = DriverProfile(log_jitter_ms=5.0, log_burst_probability=0.05, log_burst_ms=150.0)
    logs = log_times(stamps, 1_000_000, profile=profile, rng=np.random.default_rng(0))
    assert np.all(np.diff(logs) > 0)
    assert np.all(logs >= stamps + 1_000_000)
    assert float(np.max(logs - stamps)) > 50e6  # a burst held some back


def test_dropped_sweep() -> None:
    profile = DriverProfile(dropped_sweep_probability=1.0)
    out = driver_sweep(
        _sweep(10),
        STAMP,
        sweep_ns=SWEEP_NS,
        azimuth_span_s=0.1,
        profile=profile,
        rng=np.random.default_rng(0),
    )
    assert out is None
