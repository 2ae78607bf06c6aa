"""``anomap inspect --masks``: defect masks of one camera onto the map, measured, as findings.

A 0.8 x 0.5 m "spall" is painted into the masks of the simulated machine room's colour camera:
each pixel whose ray meets the floor inside the rectangle and whose truth instance is the floor
is class 1. The pipeline must label it onto the map, cluster and measure it, and report it as
one confident defect finding at the rectangle, with its class, severity and measurements in
findings.json/.csv and its points in map.ply.

The area is *not* asserted at 2 %: the VLP-16 map holds the floor there at ~5-9 cm spacing with
gaps (the map, not the labeling, limits it); tests/quantify measures areas on maps of known
sampling, where the 2 % goal is tested.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tests.jobs.floor_masks import paint_masks

RECT_WORLD = (4.0, 4.8, 3.0, 3.5)  # x0, x1, y0, y1 on the floor (z = 0), world frame
FLOOR_ID = 1


def _paint_masks(sim: Path, out: Path) -> int:
    """Class masks of the rectangle for every colour image (named by stamp); returns how many
    show some of it."""
    x0, x1, y0, y1 = RECT_WORLD

    def select(p: np.ndarray, ahead: np.ndarray, inst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inside = ahead & (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
        cls = inside & (inst == FLOOR_ID)
        return cls, cls

    return paint_masks(sim, out, "spall", select)


@pytest.fixture(scope="module")
def inspected(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from anomap.jobs.inspect import DefectsConfig, InspectConfig, run_inspection
    from anomap.sim.simulate import SimConfig, simulate

    root = tmp_path_factory.mktemp("defects")
    sim = root / "sim"
    simulate(
        SimConfig(
            scene="machine_room",
            duration_s=12.0,
            scale=0.25,
            sensors=("lidar_vlp16", "rgb", "imu"),
        ),
        sim,
    )
    assert _paint_masks(sim, root / "masks") >= 5
    cfg = InspectConfig(
        defects=DefectsConfig(detector="masks", masks_path=root / "masks", class_names=("spall",)),
    )
    run_inspection(sim / "recording", sim / "rig.yaml", root / "out", config=cfg)
    return sim, root / "out"


@pytest.mark.slow
def test_a_painted_spall_is_one_measured_defect_finding(inspected: tuple[Path, Path]) -> None:
    from anomap.core.transforms import invert_T
    from anomap.io.findings import read_findings, read_findings_csv
    from anomap.io.pointcloud import read_point_cloud
    from anomap.io.trajectory import read_tum

    sim, out = inspected
    doc = read_findings(out)
    defects = [f for f in doc.findings if f["kind"] == "defect"]
    assert all(f["defect_class"] for f in defects)
    assert {f["kind"] for f in doc.findings} <= {"alarm", "defect"}
    confident = [f for f in defects if not f["low_confidence"]]
    assert len(confident) == 1, [(f["center"], f["point_count"]) for f in defects]
    f = confident[0]
    assert f["defect_class"] == "spall" and f["modalities"] == [] and f["severity"]
    # the rectangle's centre in the map frame (the base at the first sweep, level)
    T_map_world = invert_T(read_tum(sim / "truth" / "trajectory.tum").T_ref_body[0])
    x0, x1, y0, y1 = RECT_WORLD
    centre = T_map_world[:3, :3] @ [(x0 + x1) / 2, (y0 + y1) / 2, 0.0] + T_map_world[:3, 3]
    assert np.linalg.norm(np.asarray(f["center"]) - centre) < 0.3
    m = f["measurements"]
    # measured on what the map holds of it: inside the rectangle, never larger
    assert 0.0 < m["area_m2"] <= 0.4 * 1.05
    assert m["box_length_m"] <= 0.8 * 1.05 and m["max_extent_m"] <= np.hypot(0.8, 0.5) * 1.05
    # the CSV row and the map's fields carry it
    rows = {r["id"]: r for r in read_findings_csv(out)}
    assert rows[str(f["id"])]["defect_class"] == "spall"
    cloud = read_point_cloud(out / "map.ply")
    assert (cloud.fields["finding_id"] == f["id"]).sum() == f["point_count"]
    assert (cloud.fields["defect_class"][cloud.fields["finding_id"] == f["id"]] == 1).all()
    resolved = (out / "config.resolved.yaml").read_text()
    assert "detector: masks" in resolved
    assert json.loads((out / "findings.json").read_text())["schema_version"] == 1
