"""End to end: ``anomap inspect --masks`` with crack masks on the simulated machine room.

A 0.81 m "crack" is painted into the masks of the colour camera where the pixel's ray meets the
floor within 2 cm of a line (on the floor's truth instance), and the whole face of the
display (a 0.55 x 0.45 m object on a desk) is painted crack too. The crack screen must keep
the floor's line as one crack finding of about its length (its labels come in pieces that
quantify joins) and drop the display's blob, with
its reason in ``map.ply``'s ``defect_rejected``. Sim truth is read here only to paint masks.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tests.jobs.floor_masks import paint_masks

LINE_WORLD = ((4.00, 3.05), (4.75, 3.35))  # floor (z = 0), world frame
FLOOR_ID = 1
DISPLAY_ID = 16
HALF_WIDTH_M = 0.02  # the painted band: a detector's mask a few pixels wide


def _paint_masks(sim: Path, out: Path) -> int:
    """The floor's line and the display's face as crack, in every colour image's mask."""
    from anomap.quantify.synthetic import polyline_distance

    line = np.asarray(LINE_WORLD)

    def select(p: np.ndarray, ahead: np.ndarray, inst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        near = np.zeros(inst.shape[0], dtype=bool)
        k = np.flatnonzero(ahead & (inst == FLOOR_ID))
        near[k] = polyline_distance(p[k, :2], line) <= HALF_WIDTH_M
        return near | (inst == DISPLAY_ID), near

    return paint_masks(sim, out, "crack", select)


@pytest.mark.slow
def test_inspect_keeps_the_floor_crack_and_drops_the_blob(tmp_path: Path) -> None:
    from anomap.io.pointcloud import read_point_cloud
    from anomap.jobs.inspect import DefectsConfig, InspectConfig, run_inspection
    from anomap.quantify.support import REASONS
    from anomap.sim.simulate import SimConfig, simulate

    sim = tmp_path / "sim"
    simulate(
        SimConfig(
            scene="machine_room",
            duration_s=12.0,
            scale=0.5,
            sensors=("lidar_os1_32", "rgb", "imu"),
        ),
        sim,
    )
    assert _paint_masks(sim, tmp_path / "masks") >= 5
    cfg = InspectConfig(
        defects=DefectsConfig(
            detector="masks", masks_path=tmp_path / "masks", class_names=("crack",)
        )
    )
    out = tmp_path / "out"
    run_inspection(sim / "recording", sim / "rig.yaml", out, config=cfg)
    found = json.loads((out / "findings.json").read_text())["findings"]
    cracks = [f for f in found if f.get("defect_class") == "crack"]
    assert len(cracks) == 1
    true_length = float(np.linalg.norm(np.subtract(*LINE_WORLD)))
    # long by ~12 %: the labels smear past the ends (2 cm mask half-width, 2 cm hit radius,
    # the floor seen at grazing angles); the labeling's precision, not the measure's
    assert cracks[0]["measurements"]["length_m"] == pytest.approx(true_length, rel=0.2)
    cloud = read_point_cloud(out / "map.ply")
    rejected = cloud.fields["defect_rejected"]
    reasons = {REASONS[int(k) - 1] for k in np.unique(rejected) if k}
    assert reasons  # the display's blob (and label noise) dropped, with a reason
