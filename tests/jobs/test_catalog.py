"""``anomap catalog``'s jobs and commands end to end (SQLite, and PostgreSQL when set)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.catalog.helpers import alarm, db_url, defect, make_output

from anomap.cli.main import main
from anomap.errors import CatalogIntegrityError, TransitionError
from anomap.jobs.catalog import (
    run_catalog_add,
    run_catalog_export,
    run_catalog_init,
    run_catalog_list,
    run_catalog_status,
    run_catalog_verify,
)

__all__ = ["db_url"]


@pytest.fixture
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    path = tmp_path / "store"
    monkeypatch.setenv("ANOMAP_STORE", str(path))
    return path


def test_init_add_status_export_verify(db_url: str, store: Path, tmp_path: Path) -> None:
    assert "ready (schema 0001)" in run_catalog_init(db_url).text()
    out = make_output(tmp_path, "a", [alarm(1, [0, 0, 0]), defect(2, [3, 0, 0])])
    added = run_catalog_add(out, site="plant", db=db_url)
    assert "2 new findings" in added.text() and added.to_json()["added"]
    assert "already" in run_catalog_add(out, db=db_url).text()
    assert "F1  plant  alarm" in run_catalog_list(db=db_url).text()
    status = run_catalog_status("F1", "acknowledged", user="ana", comment="ok", db=db_url)
    assert status.text() == "F1: new -> acknowledged by ana (version 2)\n"
    with pytest.raises(TransitionError, match="not resolved"):
        run_catalog_status("F2", "resolved", user="ana", db=db_url)
    written = run_catalog_export(format="csv", out=tmp_path / "e.csv", db=db_url)
    assert written.text() == f"wrote {tmp_path / 'e.csv'}\n"
    assert (tmp_path / "e.csv").read_text().count("\n") == 3
    doc = json.loads(run_catalog_export(db=db_url).text())
    assert [f["status"] for f in doc["inspections"][0]["findings"]] == ["acknowledged", "new"]
    assert "store ok: 9 blobs" in run_catalog_verify(db=db_url).text()


def test_verify_names_a_corrupted_blob(db_url: str, store: Path, tmp_path: Path) -> None:
    out = make_output(tmp_path, "a", [alarm(1, [0, 0, 0])])
    run_catalog_add(out, db=db_url)
    sha = json.loads(run_catalog_export(db=db_url).text())["inspections"][0]["outputs"]["map.ply"]
    blob = store / sha[:2] / sha[2:4] / sha
    blob.chmod(0o644)
    blob.write_bytes(b"bit rot")
    with pytest.raises(CatalogIntegrityError, match=f"blob {sha} is corrupt") as err:
        run_catalog_verify(db=db_url)
    assert err.value.exit_code == 3


def test_the_commands(
    db_url: str, store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = make_output(tmp_path, "a", [alarm(1, [0, 0, 0])])
    assert main(["catalog", "init", "--db", db_url]) == 0
    assert main(["catalog", "add", str(out), "--site", "plant", "--db", db_url, "--json"]) == 0
    assert json.loads(capsys.readouterr().out.split("\n", 1)[1])["inspection_id"] == 1
    assert main(["catalog", "list", "sites", "--db", db_url]) == 0
    assert "S1  plant  1 inspections, 1 findings" in capsys.readouterr().out
    assert main(["catalog", "status", "F1", "in_work", "--user", "ana", "--db", db_url]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "anomap: error: finding F1 is new; it can go to acknowledged or false_alarm, not in_work"
    )
    assert main(["catalog", "show", "F1", "--db", db_url]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "new"
    assert main(["catalog", "verify", "--db", db_url]) == 0


def test_merge_and_split_from_the_command_line(
    db_url: str, store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = make_output(tmp_path, "a", [alarm(1, [0, 0, 0]), alarm(2, [5, 0, 0])])
    assert main(["catalog", "add", str(out), "--db", db_url]) == 0
    capsys.readouterr()
    assert main(["catalog", "merge", "A1", "A2", "--user", "ana", "--db", db_url]) == 0
    assert capsys.readouterr().out == "F2 merged into A1 by ana\n"
    assert main(["catalog", "split", "A1", "F2", "--user", "ana", "--db", db_url, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {
        "op": "split",
        "target_id": 3,
        "findings": [2],
        "user": "ana",
    }
    # a finding's ID where an asset's belongs: one line, exit 2
    assert main(["catalog", "merge", "A1", "F2", "--user", "ana", "--db", db_url]) == 2
    assert capsys.readouterr().err.strip() == "anomap: error: 'F2' is not an asset ID; give A4"
