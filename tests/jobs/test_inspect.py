"""``anomap inspect`` end to end on the simulated machine room (TA-Mapping's test field).

The room holds a hot, leaking test board (thermal + acoustic alarm), a hot silent radiator
(thermal), a loud cool manipulator (acoustic), a 40 °C display (at most a warning) and the floor
reflection of the leak (a reflection, never a finding). The truth (``truth/scene.json``) is in
the simulator's world frame; the map frame is the robot's base at the first sweep, so truth is
brought into the map by the first truth pose (the base starts level).
"""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from anomap.jobs.inspect import InspectionResult, run_inspection

#: The whole route (~40 s at 0.4 m/s) at half image resolution: every asset is seen.
DURATION_S = 40.0
SCALE = 0.5
TOLERANCE_M = 0.3


@pytest.fixture(scope="module")
def inspected(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, InspectionResult]:
    from anomap.sim.simulate import SimConfig, simulate

    root = tmp_path_factory.mktemp("machine_room")
    sim = root / "sim"
    simulate(SimConfig(scene="machine_room", duration_s=DURATION_S, scale=SCALE), sim)
    result = run_inspection(sim / "recording", sim / "rig.yaml", root / "out")
    return sim, result


def _truth_to_map(sim: Path) -> np.ndarray:
    from anomap.core.transforms import invert_T
    from anomap.io.trajectory import read_tum

    truth = read_tum(sim / "truth" / "trajectory.tum")
    out: np.ndarray = invert_T(truth.T_ref_body[0])
    return out


def _expected(sim: Path) -> list[dict[str, Any]]:
    scene = json.loads((sim / "truth" / "scene.json").read_text())
    T = _truth_to_map(sim)
    out = []
    for e in scene["metadata"]["expected_findings"]:
        p = T[:3, :3] @ np.asarray(e["position_m"]) + T[:3, 3]
        out.append(e | {"map_position": p})
    return out


@pytest.mark.slow
def test_outputs_are_complete_and_readable(inspected: tuple[Path, InspectionResult]) -> None:
    from anomap.io.findings import read_findings
    from anomap.io.pointcloud import read_point_cloud

    _, result = inspected
    out = result.out_dir
    cloud = read_point_cloud(out / "map.ply")
    for name in ("temperature_c", "spl_db", "thermal_alarm", "acoustic_alarm", "rgb"):
        assert name in cloud.fields, name
    assert cloud.fields["rgb"].dtype == np.uint8 and len(cloud) == result.map_points
    doc = read_findings(out)
    assert len(doc.findings) == len(result.findings.findings)
    assert "labeling:" in (out / "config.resolved.yaml").read_text()
    assert len((out / "trajectory.tum").read_text().splitlines()) > 100

    class Images(HTMLParser):
        def __init__(self) -> None:
            super().__init__()
            self.srcs: list[str] = []

        def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
            if tag == "img":
                self.srcs.append(dict(attrs).get("src") or "")

    page = Images()
    page.feed((out / "report.html").read_text())
    assert len(page.srcs) >= 2 + 3  # two overview renders, a thumbnail per alarm at least
    assert all(s.startswith("data:image/png;base64,") for s in page.srcs)


@pytest.mark.slow
def test_machine_room_findings_match_the_truth(inspected: tuple[Path, InspectionResult]) -> None:
    sim, result = inspected
    fused = result.findings
    expected = _expected(sim)
    alarms = [f for f in fused.findings if f.level == "alarm" and not f.low_confidence]
    report = [(f.id, f.modalities, np.round(f.center_m, 2).tolist()) for f in fused.findings]
    assert len(alarms) == 3, report
    matched: dict[str, int] = {}
    for e in (e for e in expected if e["kind"] == "alarm"):
        d = [np.linalg.norm(np.asarray(f.center_m) - e["map_position"]) for f in alarms]
        best = int(np.argmin(d))
        assert d[best] <= TOLERANCE_M, (e["id"], d, report)
        assert set(alarms[best].modalities) == set(e["modalities"]), (e["id"], report)
        matched[e["id"]] = alarms[best].id
    assert len(set(matched.values())) == 3, matched
    # the display: at most a warning
    display = next(e for e in expected if e["id"] == "display")
    near = [
        f
        for f in fused.findings
        if np.linalg.norm(np.asarray(f.center_m) - display["map_position"]) < 0.5
    ]
    assert all(f.level == "warning" for f in near), report
    # the floor reflection of the leak: reported as a reflection of the test board's finding
    assert fused.reflections, "no acoustic reflection reported"
    refl = next(e for e in expected if e["kind"] == "reflection")
    r = min(
        fused.reflections,
        key=lambda r: float(np.linalg.norm(np.asarray(r.position_m) - refl["map_position"])),
    )
    assert r.finding_id == matched["test_board"], (r, matched)
    assert r.mirrored_position_m is not None
