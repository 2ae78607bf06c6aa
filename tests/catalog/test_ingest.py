"""Adding inspect output folders: round trip, idempotence, atomicity, concurrency, and a
finding seen again linked to the earlier one (on SQLite and PostgreSQL)."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import pytest
from sqlalchemy import func, select
from tests.catalog.helpers import alarm, change, defect, make_output

from anomap.catalog import ingest
from anomap.catalog.db import Catalog, open_catalog
from anomap.catalog.ingest import add_output, read_output
from anomap.catalog.lifecycle import set_status
from anomap.catalog.models import (
    AuditLog,
    Base,
    Blob,
    Finding,
    Inspection,
    Observation,
)
from anomap.catalog.query import export_json
from anomap.errors import InputError
from anomap.io.findings import read_findings


def _counts(catalog: Catalog) -> dict[str, int]:
    with catalog.sessions() as s:
        return {
            t.name: int(s.scalar(select(func.count()).select_from(t)) or 0)
            for t in Base.metadata.sorted_tables
        }


def test_add_then_export_gives_the_findings_of_findings_json(
    catalog: Catalog, tmp_path: Path
) -> None:
    records = [alarm(1, [1, 0, 0]), defect(2, [3, 0, 0]), change(3, [5, 0, 0], object_id=7)]
    out = make_output(tmp_path, "a", records)
    result = add_output(catalog, out, site="plant")
    assert result.added and result.new_findings == 3 and result.linked_findings == 0
    doc = export_json(catalog)
    (insp,) = doc["inspections"]
    assert insp["site"] == "plant"
    assert [f["record"] for f in insp["findings"]] == list(read_findings(out).findings)
    assert {f["status"] for f in insp["findings"]} == {"new"}
    # every file is in the store under its sha256, the thumbnails referenced by their finding
    assert set(insp["outputs"]) == {p for p, _, _ in read_output(out).files}
    for rel, sha in insp["outputs"].items():
        assert catalog.store.read_bytes(sha) == (out / rel).read_bytes()
    thumbs = {f["record"]["id"]: f["thumbnails"] for f in insp["findings"]}
    png = "thumbnails/finding_2.png"
    assert thumbs[2] == [{"path": png, "sha256": insp["outputs"][png]}]


def test_adding_twice_changes_nothing(catalog: Catalog, tmp_path: Path) -> None:
    out = make_output(tmp_path, "a", [alarm(1, [1, 0, 0])])
    first = add_output(catalog, out)
    before = _counts(catalog)
    blobs = sorted(catalog.store.names())
    again = add_output(catalog, out, site="another")
    assert not again.added and again.inspection_id == first.inspection_id
    assert again.site == "default"
    assert _counts(catalog) == before
    assert sorted(catalog.store.names()) == blobs


def test_a_failed_add_leaves_no_rows_and_no_blobs(
    catalog: Catalog, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    add_output(catalog, make_output(tmp_path, "a", [alarm(1, [1, 0, 0])]))
    before = _counts(catalog)
    blobs = sorted(catalog.store.names())

    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("injected failure mid-add")

    monkeypatch.setattr(ingest, "_link_findings", boom)
    out = make_output(tmp_path, "b", [alarm(1, [9, 0, 0])], map_bytes=b"another map")
    with pytest.raises(RuntimeError, match="injected"):
        add_output(catalog, out, site="new-site")
    assert _counts(catalog) == before
    assert sorted(catalog.store.names()) == blobs
    assert not any((catalog.store.root / "tmp").iterdir())


def test_a_finding_seen_again_is_the_earlier_one(catalog: Catalog, tmp_path: Path) -> None:
    a = make_output(tmp_path, "a", [alarm(1, [1, 0, 0]), change(2, [5, 0, 0], object_id=7)])
    # a day later: the alarm 10 cm away, the object's change elsewhere (it moved), a new defect
    b = make_output(
        tmp_path,
        "b",
        [alarm(1, [1.1, 0, 0], 75.0), change(2, [6, 0, 0], object_id=7), defect(3, [1, 0, 0])],
        day=1,
    )
    add_output(catalog, a)
    result = add_output(catalog, b)
    assert (result.new_findings, result.linked_findings) == (1, 2)
    with catalog.sessions() as s:
        findings = list(s.scalars(select(Finding).order_by(Finding.id)))
        assert [(f.kind, len(f.observations)) for f in findings] == [
            ("alarm", 2),
            ("change", 2),
            ("defect", 1),
        ]
        hot = findings[0]
        assert hot.x == pytest.approx(1.1)
        assert hot.first_inspection_id != hot.last_inspection_id
        assert [o.values["peak"]["thermal"] for o in hot.observations] == [70.0, 75.0]


def test_far_findings_are_new_and_a_resolved_one_seen_again_reopens(
    catalog: Catalog, tmp_path: Path
) -> None:
    add_output(catalog, make_output(tmp_path, "a", [alarm(1, [1, 0, 0])]))
    set_status(catalog, 1, "acknowledged", user="ana")
    set_status(catalog, 1, "in_work", user="ana")
    set_status(catalog, 1, "resolved", user="ana", comment="valve replaced")
    b = make_output(tmp_path, "b", [alarm(1, [1.05, 0, 0]), alarm(2, [4, 0, 0])], day=1)
    result = add_output(catalog, b)
    assert (result.new_findings, result.linked_findings) == (1, 1)
    with catalog.sessions() as s:
        assert s.get(Finding, 1).status == "new"  # type: ignore[union-attr]
        last = s.scalars(select(AuditLog).where(AuditLog.finding_id == 1).order_by(AuditLog.id))
        entry = list(last)[-1]
        assert (entry.user_name, entry.from_status, entry.to_status) == (
            "anomap",
            "resolved",
            "new",
        )


def test_not_an_inspect_output_is_refused(catalog: Catalog, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        add_output(catalog, tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="not an `anomap inspect` output"):
        add_output(catalog, tmp_path / "empty")
    assert _counts(catalog)["inspection"] == 0


def _add_in_process(url: str, store: str, out: str, site: str) -> int:
    with open_catalog(url, store_dir=Path(store)) as catalog:
        return add_output(catalog, out, site=site).inspection_id


def test_two_processes_adding_at_once_both_land(
    catalog: Catalog, db_url: str, tmp_path: Path
) -> None:
    outs = [
        make_output(
            tmp_path,
            f"run{k}",
            [alarm(1, [1 + 0.01 * k, 0, 0]), defect(2, [k, 5, 0])],
            day=k,
            map_bytes=b"map %d" % k,
        )
        for k in range(4)
    ]
    # two of them twice: the same content lands once
    jobs = [(db_url, str(catalog.store.root), str(o), "plant") for o in [*outs, outs[0], outs[1]]]
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        ids = pool.starmap(_add_in_process, jobs)
    assert len(set(ids)) == 4
    with catalog.sessions() as s:
        assert s.scalar(select(func.count()).select_from(Inspection)) == 4
        assert s.scalar(select(func.count()).select_from(Observation)) == 8
        # the alarm is one finding seen four times, whichever add came first
        alarms = list(s.scalars(select(Finding).where(Finding.kind == "alarm")))
        assert [len(f.observations) for f in alarms] == [4]
        shas = set(s.scalars(select(Blob.sha256)))
    assert shas == set(catalog.store.names())
    assert all(catalog.store.check(sha) is None for sha in shas)


@pytest.mark.slow
def test_a_real_inspect_output_is_added(catalog: Catalog, tmp_path: Path) -> None:
    from anomap.jobs.inspect import run_inspection
    from anomap.sim.simulate import SimConfig, simulate

    sim = tmp_path / "sim"
    simulate(SimConfig(scene="machine_room", duration_s=2.0, scale=0.25, format="folder"), sim)
    out = tmp_path / "out"
    run_inspection(sim / "recording", sim / "rig.yaml", out)
    result = add_output(catalog, out, site="machine-room")
    assert result.added
    (insp,) = export_json(catalog)["inspections"]
    assert [f["record"] for f in insp["findings"]] == list(read_findings(out).findings)
    assert {"map.ply", "report.html", "findings.json", "inspection.json"} <= set(insp["outputs"])
    assert insp["anomap_version"] and insp["rig_sha256"] == insp["outputs"]["rig.yaml"]
    assert not add_output(catalog, out).added


def test_two_processes_on_a_new_database_both_land(db_url: str, tmp_path: Path) -> None:
    """Neither process finds a schema: both migrate (one waits for the other) and add."""
    outs = [make_output(tmp_path, f"run{k}", [alarm(1, [k, 0, 0])], day=k) for k in range(2)]
    store = str(tmp_path / "store")
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        ids = pool.starmap(_add_in_process, [(db_url, store, str(o), "plant") for o in outs])
    assert sorted(ids) == [1, 2]
