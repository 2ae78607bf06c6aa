"""``anomap history``'s job: inspect output folders read in recording order, object tracks by
id, findings by position, history.json / history.html written."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from anomap.change.history import history_json, history_rows
from anomap.errors import InputError
from anomap.jobs.history import site_history, write_history

DAY_NS = 86_400 * 10**9


def _finding(fid: int, center: list[float], **extra: Any) -> dict[str, Any]:
    return {"id": fid, "level": "alarm", "modalities": [], "center": center, **extra}


def _inspection(
    root: Path,
    name: str,
    day: int,
    *,
    objects: list[dict[str, Any]] | None = None,
    findings: tuple[dict[str, Any], ...] = (),
) -> Path:
    """An inspect output folder as the pipeline writes it (the files history reads)."""
    out = root / name
    out.mkdir()
    manifest = {
        "schema_version": 1,
        "recording": str(root / f"rec_{name}"),
        "recording_start_ns": day * DAY_NS,
        "ran_utc": "2026-01-01T00:00:00Z",
    }
    (out / "inspection.json").write_text(json.dumps(manifest))
    (out / "findings.json").write_text(json.dumps({"findings": list(findings)}))
    if objects is not None:
        (out / "changes.json").write_text(json.dumps({"objects": objects}))
    return out


def _obj(oid: int, d_mm: float | None, dt_c: float | None, classes: list[str]) -> dict[str, Any]:
    return {
        "object_id": oid,
        "label": "pipe",
        "name": f"pipe_{oid}",
        "center": [1.0, 2.0, 3.0],
        "displacement_mm": d_mm,
        "displacement_corrected_mm": None if d_mm is None else max(d_mm - 8.0, 0.0),
        "delta_t_c": dt_c,
        "classes": classes,
    }


@pytest.mark.parametrize("written", ["now", "before kind"])
def test_history_shows_each_objects_trend_in_recording_order(tmp_path: Path, written: str) -> None:
    deform = _finding(3, [1.0, 2.0, 3.0], defect_class="deformation")
    if written == "now":
        deform.update(kind="change", object_id=7)
        deform["measurements"] = {"displacement_mm": 30.0, "probability": 0.9}
    else:  # findings.json before kind and object_id: the class and measurements tell
        deform["measurements"] = {"object_id": 7.0, "displacement_mm": 30.0, "probability": 0.9}
    hot = {"id": 1, "level": "alarm", "modalities": ["thermal"], "center": [4.0, 0.0, 1.0]}
    hot_later = dict(hot, center=[4.1, 0.0, 1.0], peak={"thermal": 71.0})
    hot = dict(hot, peak={"thermal": 65.0})
    # given out of order; the baseline (day 0) has no changes.json
    folders = [
        _inspection(tmp_path, "c", 20, objects=[_obj(7, 30.0, -0.1, ["deformation"])],
                    findings=(hot_later, deform)),
        _inspection(tmp_path, "a", 0, findings=(hot,)),
        _inspection(tmp_path, "b", 10, objects=[_obj(7, 12.0, 0.0, []), _obj(8, 9.0, -2.5, ["leakage"])]),
    ]  # fmt: skip
    h = site_history(folders)
    assert [i.out_dir.name for i in h.inspections] == ["a", "b", "c"]
    assert [i.compared for i in h.inspections] == [False, True, True]
    objects = {t.key: t for t in h.tracks if t.kind == "object"}
    pipe = objects["7"]
    assert pipe.points[0] is None
    assert [p.displacement_mm for p in pipe.points[1:]] == [12.0, 30.0]  # type: ignore[union-attr]
    assert pipe.points[2].probability == 0.9 and pipe.points[2].level == "alarm"  # type: ignore[union-attr]
    assert objects["8"].points[2] is None and objects["8"].flagged
    (place,) = [t for t in h.tracks if t.kind == "finding"]
    assert [p.value if p else None for p in place.points] == [65.0, None, 71.0]
    rows = history_rows(h)
    assert rows[0][:2] == ["object 7 pipe_7 (pipe)", "D mm"]
    assert rows[0][2:] == ["-", "12.0 (4.0)", "30.0 (22.0) [deformation]"]
    doc = history_json(h)
    assert doc["tracks"][0]["trend"][1]["displacement_mm"] == 12.0
    assert doc["tracks"][0]["trend"][0] is None
    paths = write_history(h, json_path=tmp_path / "h.json", html_path=tmp_path / "h.html")
    assert [p.name for p in paths] == ["h.json", "h.html"]
    page = (tmp_path / "h.html").read_text()
    assert page.count("<svg") >= 3 and "pipe_7" in page and "<script" not in page
    assert json.loads((tmp_path / "h.json").read_text())["schema_version"] == 1


def test_unreported_objects_are_left_out_unless_asked(tmp_path: Path) -> None:
    folders = [
        _inspection(tmp_path, "a", 0),
        _inspection(tmp_path, "b", 1, objects=[_obj(5, 3.0, 0.1, [])]),
    ]
    h = site_history(folders)
    assert history_rows(h) == []
    assert len(history_rows(h, all_tracks=True)) == 2  # D and ΔT


def test_a_folder_that_is_no_inspection_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"has no inspection\.json"):
        site_history([tmp_path])
    with pytest.raises(InputError, match="at least one"):
        site_history([])
