"""Accuracy on a simulated 25 m loop in a room: ATE RMSE <= 5 cm after refinement.

The machine room of the simulator (TA-Mapping's lab: machines, cabinets, a test board) walked by
the ground robot around its 15 m route and on, 25 m in all, so the second lap revisits the first.
A VLP-16 at a quarter of its azimuth samples and 1 m/s keep the test short; the bench
(bench/bench_mapping.py) runs the full sensor at walking pace.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from anomap.jobs.map import run_mapping
from anomap.mapping.config import MapConfig, MapJobConfig
from anomap.sim.platforms import laps

LOOP_M = 25.0


@pytest.fixture(scope="module")
def loop_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import anomap.sim.scenes.machine_room as machine_room
    from anomap.sim.platforms import PlatformConfig
    from anomap.sim.simulate import SimConfig, simulate

    route = machine_room.route_waypoints
    out = tmp_path_factory.mktemp("loop") / "sim"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(machine_room, "route_waypoints", lambda scene: laps(route(scene), LOOP_M))
        config = SimConfig(
            scene="machine_room",
            sensors=("lidar_vlp16", "imu"),
            scale=0.25,
            platform_params=PlatformConfig(ground_speed_m_s=1.0),
        )
        simulate(config, out)
    return out


def test_ate_after_refinement_on_a_25_m_loop(loop_recording: Path, tmp_path: Path) -> None:
    truth = loop_recording / "truth" / "trajectory.tum"
    result = run_mapping(
        loop_recording / "recording",
        loop_recording / "rig.yaml",
        tmp_path / "map",
        config=MapJobConfig(map=MapConfig(voxel_size_m=0.05)),
        truth_path=truth,
    )
    quality = json.loads((tmp_path / "map" / "quality.json").read_text())
    path = np.linalg.norm(np.diff(result.trajectory.T_ref_body[:, :3, 3], axis=0), axis=1).sum()
    assert path == pytest.approx(LOOP_M, abs=1.5)
    assert quality["run"]["refinement"]["loop_closures"] >= 10
    assert quality["trajectory"]["ate"]["ate_m"] <= 0.05
