"""Accuracy under randomised driver realism (sim/realism.py): ATE RMSE <= 3 cm.

The machine room walked at 1 m/s with a quarter-resolution VLP-16 whose driver stamps each sweep
at its END with Velodyne's float32 ``time`` relative to it (negative), publishes ring-major,
loses returns and a packet now and then, logs with jitter and bursts, beside a 400 Hz consumer
IMU with ~0.5 deg/s of turn-on gyro bias and a 3.4 ms clock offset (seed 22's profile). The
mapping reads and deskews it with no setting; bench/bench_mapping_matrix.py runs the matrix.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from anomap.jobs.map import run_mapping
from anomap.sim.platforms import PlatformConfig, laps
from anomap.sim.realism import DriverRealism
from anomap.sim.simulate import SimConfig, plan_inspection, resolve_config, simulate

SEED = 22


def test_randomised_driver_loop_within_3_cm(tmp_path: Path) -> None:
    import anomap.sim.scenes.machine_room as machine_room

    config = SimConfig(
        scene="machine_room",
        seed=SEED,
        sensors=("lidar_vlp16", "imu"),
        scale=0.25,
        duration_s=14.0,
        platform_params=PlatformConfig(ground_speed_m_s=1.0),
        realism=DriverRealism(mode="randomised"),
    )
    profile = plan_inspection(resolve_config(config), 0, ()).profile
    assert (profile.time_field, profile.stamp_at) == ("velodyne", "end")
    route = machine_room.route_waypoints
    out = tmp_path / "sim"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(machine_room, "route_waypoints", lambda scene: laps(route(scene), 25.0))
        simulate(config, out)
    truth = out / "truth" / "trajectory.tum"
    result = run_mapping(out / "recording", out / "rig.yaml", tmp_path / "map", truth_path=truth)
    assert result.quality["trajectory"]["ate"]["ate_m"] <= 0.03
