"""Lists with filters, one record in full, the CSV export and IDs."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest
from tests.catalog.helpers import alarm, defect, make_output

from anomap.catalog.db import Catalog
from anomap.catalog.ingest import add_output
from anomap.catalog.lifecycle import set_status
from anomap.catalog.query import (
    EXPORT_CSV_COLUMNS,
    export_csv,
    export_json,
    list_records,
    parse_id,
    show_record,
)
from anomap.errors import CatalogError, InputError


@pytest.fixture
def filled(catalog: Catalog, tmp_path: Path) -> Catalog:
    north = make_output(tmp_path, "a", [alarm(1, [0, 0, 0]), defect(2, [4, 0, 0])])
    add_output(catalog, north, site="north")
    add_output(catalog, make_output(tmp_path, "b", [alarm(1, [9, 9, 0])], day=3), site="south")
    set_status(catalog, 1, "acknowledged", user="ana", comment="on it")
    return catalog


def test_lists_and_filters(filled: Catalog) -> None:
    assert [s["name"] for s in list_records(filled, "sites")] == ["north", "south"]
    assert [i["site"] for i in list_records(filled, "inspections")] == ["north", "south"]
    assert len(list_records(filled, "findings")) == 3
    assert [f["id"] for f in list_records(filled, "findings", site="north")] == [1, 2]
    assert [f["id"] for f in list_records(filled, "findings", status="acknowledged")] == [1]
    assert [f["id"] for f in list_records(filled, "findings", kind="defect")] == [2]
    with pytest.raises(InputError, match="--status"):
        list_records(filled, "findings", status="closed")
    with pytest.raises(InputError, match="--kind"):
        list_records(filled, "findings", kind="leak")
    with pytest.raises(CatalogError, match="no site 'west'"):
        list_records(filled, "findings", site="west")


def test_show_a_finding_an_inspection_a_site(filled: Catalog) -> None:
    f = show_record(filled, "F1")
    assert f["status"] == "acknowledged" and f["version"] == 2
    assert [a["to"] for a in f["audit"]] == ["new", "acknowledged"]
    assert f["observations"][0]["values"]["peak"] == {"thermal": 70.0}
    i = show_record(filled, "i2")
    assert i["site"] == "south" and "map.ply" in i["outputs"]
    assert show_record(filled, "S1")["findings"] == 2
    with pytest.raises(CatalogError, match="no inspection I9"):
        show_record(filled, "I9")


def test_ids() -> None:
    assert parse_id("12") == ("finding", 12)
    assert parse_id("f3") == ("finding", 3)
    assert parse_id("I7") == ("inspection", 7)
    with pytest.raises(InputError, match="catalog ID"):
        parse_id("x1")


def test_csv_export_is_one_row_per_observation(filled: Catalog) -> None:
    rows = list(csv.DictReader(io.StringIO(export_csv(export_json(filled)))))
    assert list(rows[0]) == list(EXPORT_CSV_COLUMNS)
    assert [(r["finding_id"], r["status"], r["site"]) for r in rows] == [
        ("1", "acknowledged", "north"),
        ("2", "new", "north"),
        ("3", "new", "south"),
    ]
    assert rows[0]["thermal_peak_c"] == "70"
    doc = export_json(filled, status="new")
    assert [len(i["findings"]) for i in doc["inspections"]] == [1, 1]
