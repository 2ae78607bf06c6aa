"""Small inspect output folders written with io/'s writers (no pipeline run), and the database
fixture every catalog test runs on: SQLite, and PostgreSQL when ANOMAP_TEST_PG_URL is set."""

from __future__ import annotations

import itertools
import os
import secrets
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from anomap.io.findings import write_findings
from anomap.io.jsonfile import write_json

PG_ENV = "ANOMAP_TEST_PG_URL"
DAY_NS = 86_400 * 10**9
#: 2026-01-01 in ns since 1970 (wall-time stamps)
T0_NS = 1_767_225_600 * 10**9


def _box(c: Sequence[float]) -> dict[str, Any]:
    size = (0.2, 0.2, 0.1)
    corners = [
        [c[k] + s * size[k] / 2 for k, s in enumerate(signs)]
        for signs in itertools.product((-1.0, 1.0), repeat=3)
    ]
    return {
        "center": list(c),
        "axes": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        "size_m": list(size),
        "corners": corners,
    }


def alarm(fid: int, center: Sequence[float], peak_c: float = 70.0) -> dict[str, Any]:
    """A thermal alarm finding record (findings.json) at ``center`` (m)."""
    c = [float(v) for v in center]
    return {
        "id": fid,
        "kind": "alarm",
        "level": "alarm",
        "modalities": ["thermal"],
        "center": c,
        "extent": _box(c),
        "peak": {"thermal": peak_c},
        "mean": {"thermal": peak_c - 10.0},
        "unit": {"thermal": "degC"},
        "location": {"thermal": c},
        "peak_position": {"thermal": c},
        "peak_frame": {"thermal": 3},
        "points": {"thermal": 50},
        "views": {"thermal": 4},
        "frames": {"thermal": [1, 2, 3]},
        "point_count": 50,
        "area_m2": 0.04,
        "area_method": "hull",
        "low_confidence": False,
    }


def _no_modality(fid: int, center: Sequence[float]) -> dict[str, Any]:
    rec = alarm(fid, center)
    per_modality = ("peak", "mean", "unit", "location", "peak_position", "peak_frame")
    for k in (*per_modality, "points", "views", "frames"):
        rec[k] = {}
    rec["modalities"] = []
    return rec


def defect(fid: int, center: Sequence[float], cls: str = "crack") -> dict[str, Any]:
    """A measured defect finding record."""
    rec = _no_modality(fid, center)
    rec.update(kind="defect", level="warning", defect_class=cls, severity="minor")
    rec["measurements"] = {"length_m": 0.3}
    return rec


def change(fid: int, center: Sequence[float], object_id: int) -> dict[str, Any]:
    """A change finding record of object ``object_id``."""
    rec = _no_modality(fid, center)
    rec.update(kind="change", defect_class="deformation", object_id=object_id)
    rec["measurements"] = {"displacement_mm": 30.0, "probability": 0.9}
    return rec


def make_output(
    root: Path,
    name: str,
    findings: Sequence[dict[str, Any]],
    *,
    day: int = 0,
    thumbnails: bool = True,
    map_bytes: bytes = b"ply\nformat ascii 1.0\nend_header\n",
) -> Path:
    """An ``anomap inspect`` output folder: inspection.json, findings.json/.csv, rig.yaml,
    config.resolved.yaml, map.ply, report.html and a thumbnail per finding."""
    out = root / name
    out.mkdir(parents=True)
    write_findings(out, {"findings": list(findings), "reflections": []})
    manifest = {
        "schema_version": 1,
        "recording": str(root / f"rec_{name}"),
        "rig": None,
        "rig_copy": "rig.yaml",
        "recording_start_ns": T0_NS + day * DAY_NS,
        "recording_end_ns": T0_NS + day * DAY_NS + 60 * 10**9,
        "recording_duration_s": 60.0,
        "anomap_version": "0.1.0",
        "ran_utc": "2026-02-01T00:00:00Z",
        "findings": len(findings),
        "dropped_frames": [],
    }
    write_json(out / "inspection.json", manifest)
    (out / "rig.yaml").write_text("sensors: []\n")
    (out / "config.resolved.yaml").write_text("map: {}\n")
    (out / "map.ply").write_bytes(map_bytes)
    (out / "report.html").write_text(f"<html><body>{name}</body></html>\n")
    if thumbnails:
        (out / "thumbnails").mkdir()
        for f in findings:
            (out / "thumbnails" / f"finding_{f['id']}.png").write_bytes(
                b"\x89PNG" + name.encode() + bytes([f["id"]])
            )
    return out


def _pg_database(url: str) -> Iterator[str]:
    """A fresh database on the server of ``url``, dropped afterwards."""
    import psycopg
    from sqlalchemy.engine import make_url

    base = make_url(url)
    name = f"anomap_t_{secrets.token_hex(4)}"
    admin = base.set(drivername="postgresql").render_as_string(hide_password=False)
    with psycopg.connect(admin, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    try:
        yield base.set(database=name).render_as_string(hide_password=False)
    finally:
        with psycopg.connect(admin, autocommit=True) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@pytest.fixture(params=["sqlite", "postgresql"])
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A new empty catalog database: a SQLite file, or a new database on the PostgreSQL
    server of $ANOMAP_TEST_PG_URL (skipped, with the reason, when it is not set)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'catalog.db'}"
        return
    url = os.environ.get(PG_ENV)
    if not url:
        pytest.skip(f"{PG_ENV} is not set (scripts/pg-test-server.sh starts a server)")
    yield from _pg_database(url)
