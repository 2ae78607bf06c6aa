"""The finding records: kind and object id explicit, findings.json round trip (old files too),
Findings.extend, pca_box; and the rooms that use them depend on core, not on fusion."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from anomap.core.findings import (
    AcousticSourceEstimate,
    Finding,
    Findings,
    ModalityStats,
    OrientedBox,
    finding_kind,
    finding_object_id,
    pca_box,
)
from anomap.errors import InputError

SRC = Path(__file__).resolve().parents[2] / "src" / "anomap"
BOX = OrientedBox(
    (1.0, 2.0, 3.0), ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (0.4, 0.2, 0.1)
)


def _source() -> AcousticSourceEstimate:
    return AcousticSourceEstimate(
        1, (1.0, 2.0, 3.1), "direct", (4, 5, 6), 58.0, 0.2, 0.4, 70.0, 0.0, 0.01
    )


def alarm(fid: int = 1, points: tuple[int, ...] = ()) -> Finding:
    stats = (
        ModalityStats("thermal", 68.0, 60.0, (1.0, 2.0, 3.0), (1.0, 2.0, 3.0), 4, 12, 10, (4, 3)),
        ModalityStats(
            "acoustic", 58.7, 55.0, (1.0, 2.0, 3.1), (1.0, 2.0, 3.1), 7, 20, 10, (7, 6), _source()
        ),
    )
    return Finding(
        fid, "alarm", ("thermal", "acoustic"), (1.0, 2.0, 3.05), BOX, stats, 0.3, "hull", 32,
        False, point_indices=points, kind="alarm",
    )  # fmt: skip


def change(fid: int = 1, points: tuple[int, ...] = ()) -> Finding:
    return Finding(
        fid, "warning", (), (1.0, 2.0, 3.0), BOX, (), 0.08, "box", 500, True,
        confidence_notes=("object 7 'pipe_7' (pipe)",), defect_class="deformation",
        measurements={"baselines": 2.0, "displacement_mm": 31.5}, point_indices=points,
        kind="change", object_id=7,
    )  # fmt: skip


def defect(fid: int = 1, points: tuple[int, ...] = ()) -> Finding:
    return Finding(
        fid, "alarm", (), (1.0, 2.0, 3.0), BOX, (), 0.02, "defect:spall", 300, False,
        defect_class="spall", severity="medium", measurements={"area_m2": 0.02, "depth_m": 0.03},
        point_indices=points, kind="defect",
    )  # fmt: skip


@pytest.mark.parametrize("make", [alarm, change, defect])
def test_round_trip_keeps_kind_and_object_id(make: Any) -> None:
    f = make()
    record = f.to_json()
    assert record["kind"] == f.kind and record["object_id"] == f.object_id
    assert "object_id" not in record["measurements"]
    back = Finding.from_json(record)
    assert back == f
    assert back.kind == f.kind and back.object_id == f.object_id
    assert dict(back.measurements) == dict(f.measurements)


def _old(record: dict[str, Any]) -> dict[str, Any]:
    """The record as findings.json had it before kind and object_id (schema_version 1 too)."""
    old = dict(record)
    old.pop("kind")
    oid = old.pop("object_id")
    if oid is not None:
        old["measurements"] = {"object_id": float(oid), **old["measurements"]}
    return old


@pytest.mark.parametrize(
    ("make", "kind"), [(alarm, "alarm"), (change, "change"), (defect, "defect")]
)
def test_an_old_record_reads_with_the_inferred_kind_and_its_object_id(make: Any, kind: str) -> None:
    f = make()
    old = _old(f.to_json())
    assert finding_kind(old) == kind
    back = Finding.from_json(old)
    assert back.kind == kind and back == f
    assert back.object_id == f.object_id
    assert "object_id" not in back.measurements  # moved out of the measurements
    # read back and written again: the new format
    assert back.to_json() == f.to_json()


def test_kind_on_dicts_prefers_the_field_to_the_class() -> None:
    assert finding_kind({"kind": "defect", "defect_class": "leakage"}) == "defect"
    assert finding_kind({"defect_class": "leakage"}) == "change"  # old file
    assert finding_kind({"defect_class": "crack"}) == "defect"
    assert finding_kind({"modalities": ["thermal"]}) == "alarm"
    with pytest.raises(InputError, match="kind 'urgent'"):
        finding_kind({"id": 3, "kind": "urgent"})
    assert finding_object_id({"object_id": 7}) == 7
    assert finding_object_id({"measurements": {"object_id": 7.0}}) == 7
    assert finding_object_id({"measurements": {}}) is None and finding_object_id({}) is None


def test_a_finding_of_the_wrong_kind_is_refused() -> None:
    with pytest.raises(InputError, match="at least one modality"):
        dataclasses.replace(defect(), kind="alarm")
    with pytest.raises(InputError, match="needs its defect_class"):
        dataclasses.replace(change(), defect_class=None)
    with pytest.raises(InputError, match="not one of"):
        dataclasses.replace(alarm(), kind="hot")  # type: ignore[arg-type]


def test_extend_renumbers_after_the_existing_and_writes_finding_id() -> None:
    base = Findings.empty(10).extend([alarm(5, (0, 1, 2)), alarm(9, (3,))])
    assert [f.id for f in base] == [1, 2]
    assert base.finding_id.dtype == np.int32
    assert base.finding_id.tolist() == [1, 1, 1, 2, 0, 0, 0, 0, 0, 0]
    merged = base.extend([defect(1, (4, 5)), change(1, (5, 6, 7))])
    assert [(f.id, f.kind) for f in merged] == [
        (1, "alarm"),
        (2, "alarm"),
        (3, "defect"),
        (4, "change"),
    ]
    # the later finding wins a shared point; the earlier collection is unchanged
    assert merged.finding_id.tolist() == [1, 1, 1, 2, 3, 4, 4, 4, 0, 0]
    assert base.finding_id.tolist() == [1, 1, 1, 2, 0, 0, 0, 0, 0, 0] and len(base) == 2
    # point indices given beside the findings replace theirs
    given = base.extend([defect(1, (0,))], point_indices=[np.array([8, 9])])
    assert given.findings[-1].point_indices == (8, 9)
    assert given.finding_id.tolist()[7:] == [0, 3, 3]
    assert base.extend([]).finding_id.tolist() == base.finding_id.tolist()


def test_extend_refuses_points_off_the_map_and_ids_out_of_order() -> None:
    with pytest.raises(InputError, match="outside the map of 4 points"):
        Findings.empty(4).extend([alarm(1, (2, 4))])
    with pytest.raises(InputError, match="2 point index arrays for 1"):
        Findings.empty(4).extend([alarm()], point_indices=[[0], [1]])
    with pytest.raises(InputError, match=r"ids must be 1\.\.2"):
        Findings((alarm(1), alarm(3)), np.zeros(4, np.int32))
    with pytest.raises(InputError, match="integer array"):
        Findings((), np.zeros((2, 2)))


def test_pca_box_of_a_rotated_slab() -> None:
    rng = np.random.default_rng(0)
    local = rng.uniform([-0.5, -0.2, -0.01], [0.5, 0.2, 0.01], (4000, 3))
    a = np.radians(30)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    p = np.einsum("ij,kj->ki", R, local) + np.array([1.0, 2.0, 3.0])
    box = pca_box(p)
    np.testing.assert_allclose(box.size_m, [1.0, 0.4, 0.02], atol=0.02)
    np.testing.assert_allclose(box.center_m, [1, 2, 3], atol=0.01)
    axes = np.asarray(box.axes)
    np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    assert abs(axes[0] @ R[:, 0]) == pytest.approx(1.0, abs=1e-3)
    corners = box.corners()
    assert corners.shape == (8, 3)
    assert np.linalg.norm(corners - box.center_m, axis=1) == pytest.approx(
        np.sqrt(0.25 + 0.04 + 0.0001), abs=0.01
    )
    assert OrientedBox.from_json(box.to_json()) == box
    with pytest.raises(InputError, match="at least one point"):
        pca_box(np.zeros((0, 3)))


def _imports(folder: Path) -> dict[str, set[str]]:
    """Per module file under ``folder``: the anomap modules it imports (at any depth)."""
    out: dict[str, set[str]] = {}
    for path in sorted(folder.rglob("*.py")):
        names: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module)
        out[str(path.relative_to(SRC))] = {n for n in names if n.split(".")[0] == "anomap"}
    return out


def test_quantify_imports_no_fusion_module() -> None:
    found = {
        f: sorted(n for n in names if n.startswith("anomap.fusion"))
        for f, names in _imports(SRC / "quantify").items()
    }
    assert found and not any(found.values()), found


def test_core_imports_only_core_and_errors() -> None:
    bad = {
        f: sorted(n for n in names if not (n == "anomap.errors" or n.startswith("anomap.core")))
        for f, names in _imports(SRC / "core").items()
    }
    assert not any(bad.values()), bad


def test_the_old_import_paths_give_the_same_records() -> None:
    import anomap.fusion as fusion
    import anomap.fusion.findings as old
    import anomap.fusion.reflections as reflections

    assert old.Finding is Finding and old.ModalityStats is ModalityStats
    assert old.OrientedBox is OrientedBox and old.pca_box is pca_box
    assert reflections.AcousticSourceEstimate is AcousticSourceEstimate
    assert fusion.Finding is Finding and fusion.AcousticSourceEstimate is AcousticSourceEstimate
