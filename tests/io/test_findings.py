"""findings.json / findings.csv: written atomically, validated, read back to the same records."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from tests.fusion.test_machine_room import machine_room_case

from anomap.core.findings import AcousticSourceEstimate, Finding
from anomap.errors import FormatError, InputError
from anomap.fusion import FusionResult, Reflection, fuse
from anomap.io.findings import (
    CSV_COLUMNS,
    SCHEMA_VERSION,
    read_findings,
    read_findings_csv,
    write_findings,
)


@pytest.fixture(scope="module")
def result() -> FusionResult:
    case = machine_room_case()
    return fuse(
        case.points, thermal=case.thermal, acoustic=case.acoustic, acoustic_views=case.views
    )


def test_round_trip_gives_the_same_records(tmp_path: Path, result: FusionResult) -> None:
    json_path, csv_path = write_findings(tmp_path / "out", result.to_json())
    assert json_path.name == "findings.json" and csv_path.name == "findings.csv"
    assert sorted(p.name for p in json_path.parent.iterdir()) == ["findings.csv", "findings.json"]
    doc = read_findings(tmp_path / "out")
    assert doc.schema_version == SCHEMA_VERSION
    assert tuple(Finding.from_json(d) for d in doc.findings) == result.findings
    assert tuple(Reflection.from_json(d) for d in doc.reflections) == result.reflections
    assert (
        tuple(AcousticSourceEstimate.from_json(d) for d in doc.acoustic_sources) == result.sources
    )
    assert doc.extra["alarm_levels"] == {"thermal_c": 50.0, "acoustic_db": 50.0}
    assert doc.extra["config"]["coding"]["voxel_size_m"] == 0.01
    raw = json.loads(json_path.read_text())
    first = raw["findings"][0]
    for key in ("id", "level", "modalities", "center", "extent", "peak", "views", "low_confidence"):
        assert key in first
    assert raw["reflections"][0]["modalities"] == ["acoustic"]


def test_csv_has_one_row_per_finding(tmp_path: Path, result: FusionResult) -> None:
    write_findings(tmp_path / "run.json", result.to_json())  # a .json path: the CSV beside it
    rows = read_findings_csv(tmp_path / "run.json")
    assert len(rows) == len(result.findings) and tuple(rows[0]) == CSV_COLUMNS
    board = rows[0]
    assert board["modalities"] == "thermal;acoustic" and board["level"] == "alarm"
    assert float(board["thermal_peak_c"]) == pytest.approx(
        result.findings[0].stat("thermal").peak, rel=1e-5
    )
    assert board["low_confidence"] == "false"
    warning = next(r for r in rows if r["level"] == "warning")
    assert warning["acoustic_peak_db"] == "" and float(warning["contrast_c"]) > 10


def _doc(result: FusionResult) -> dict[str, Any]:
    return copy.deepcopy(result.to_json())


def test_change_findings_carry_kind_and_object_id_in_both_files(
    tmp_path: Path, result: FusionResult
) -> None:
    pts = result.findings[0].point_indices
    moved = Finding(
        1, "alarm", (), (1.0, 2.0, 3.0), result.findings[0].extent, (), 0.1, "box", 40, False,
        defect_class="deformation", measurements={"displacement_mm": 31.5}, kind="change",
        object_id=185, point_indices=pts,
    )  # fmt: skip
    doc = result.extended([moved]).to_json()
    write_findings(tmp_path, doc)
    (row,) = [r for r in read_findings_csv(tmp_path) if r["defect_class"] == "deformation"]
    assert row["object_id"] == "185" and row["displacement_mm"] == "31.5"
    back = read_findings(tmp_path)
    assert [f["kind"] for f in back.findings] == ["alarm"] * len(result.findings) + ["change"]
    assert Finding.from_json(back.findings[-1]).object_id == 185
    # a findings.json of before (schema_version 1 without kind and object_id) still reads
    old = copy.deepcopy(doc)
    for f in old["findings"]:
        f.pop("kind")
        if f.pop("object_id") is not None:
            f["measurements"]["object_id"] = 185.0
    write_findings(tmp_path / "old", old)
    assert read_findings_csv(tmp_path / "old")[-1]["object_id"] == "185"
    records = tuple(Finding.from_json(d) for d in read_findings(tmp_path / "old").findings)
    assert records[-1].kind == "change" and records[-1].object_id == 185
    assert records[:-1] == result.findings and {f.kind for f in records[:-1]} == {"alarm"}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["findings"][0].update(level="urgent"), "level"),
        (lambda d: d["findings"][0].update(kind="defect"), "kind defect with no defect_class"),
        (lambda d: d["findings"][0].update(kind="flaw"), "kind"),
        (lambda d: d["findings"][0].pop("center"), "center"),
        (lambda d: d["findings"][0]["peak"].pop("thermal"), "peak has"),
        (lambda d: d["findings"][1].update(id=d["findings"][0]["id"]), "ids repeat"),
        (lambda d: d["findings"][0].update(center=[0.0, float("nan"), 0.0]), "center"),
    ],
)
def test_malformed_documents_are_refused_and_nothing_is_written(
    tmp_path: Path, result: FusionResult, change: Any, message: str
) -> None:
    doc = _doc(result)
    change(doc)
    with pytest.raises(FormatError, match=message):
        write_findings(tmp_path, doc)
    assert not list(tmp_path.iterdir())


def test_reading_tells_what_is_wrong(tmp_path: Path, result: FusionResult) -> None:
    with pytest.raises(InputError, match="does not exist"):
        read_findings(tmp_path / "nowhere")
    (tmp_path / "findings.json").write_text("{not json")
    with pytest.raises(FormatError, match="not readable JSON"):
        read_findings(tmp_path)
    newer = {"schema_version": SCHEMA_VERSION + 1, "findings": []}
    (tmp_path / "findings.json").write_text(json.dumps(newer))
    with pytest.raises(FormatError, match="upgrade anomap"):
        read_findings(tmp_path)
    (tmp_path / "findings.json").write_text(json.dumps([1, 2]))
    with pytest.raises(FormatError, match="JSON object"):
        read_findings(tmp_path)
    # unknown keys a newer writer adds are kept, not refused
    doc = {"schema_version": 1, **_doc(result), "producer": "anomap 9"}
    doc["findings"][0]["inspector_note"] = "recheck"
    (tmp_path / "findings.json").write_text(json.dumps(doc))
    back = read_findings(tmp_path / "findings.json")
    assert back.extra["producer"] == "anomap 9" and back.findings[0]["inspector_note"] == "recheck"
    assert Finding.from_json(back.findings[0]) == result.findings[0]
