"""Uploading an output folder (= ``catalog add``): a zip or its files as parts; idempotent;
bad archives refused without a trace."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

from sqlalchemy import func, select
from tests.api.conftest import World
from tests.catalog.helpers import alarm, make_output

from anomap.catalog.db import open_catalog
from anomap.catalog.models import Inspection


def zip_folder(folder: Path, top: str | None = "out") -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                rel = p.relative_to(folder).as_posix()
                z.write(p, f"{top}/{rel}" if top else rel)
    return buf.getvalue()


def _count(world: World) -> int:
    with open_catalog(world.db, store_dir=world.store) as c, c.sessions() as s:
        return int(s.scalar(select(func.count()).select_from(Inspection)) or 0)


def test_zip_upload_is_catalog_add(world: World) -> None:
    out = make_output(world.root / "new", "a3", [alarm(1, [0.0, 0.0, 1.0], 90.0)], day=14)
    data = zip_folder(out)
    before = _count(world)
    r = world.client.post(
        "/api/uploads?site=a", files={"file": ("a3.zip", data)}, headers=world.auth("ivo")
    )
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["added"] and body["linked_findings"] == 1 and body["new_findings"] == 0
    assert _count(world) == before + 1
    again = world.client.post(
        "/api/uploads?site=a",
        files={"file": ("a3.zip", zip_folder(out, None))},
        headers=world.auth("ivo"),
    )
    assert again.status_code == 201 and not again.json()["added"]
    assert _count(world) == before + 1


def test_parts_upload(world: World) -> None:
    out = make_output(world.root / "new", "a4", [alarm(1, [5.0, 5.0, 1.0])], day=21)
    files = [
        ("file", (p.relative_to(out).as_posix(), p.read_bytes()))
        for p in sorted(out.rglob("*"))
        if p.is_file()
    ]
    r = world.client.post("/api/uploads?site=a", files=files, headers=world.auth("ana"))
    assert r.status_code == 201, r.text
    assert r.json()["new_findings"] == 1


def test_bad_uploads_leave_no_trace(world: World) -> None:
    before = _count(world)
    blobs = sorted(p.name for p in world.store.rglob("*") if p.is_file())
    auth = world.auth("ivo")
    bad = world.client.post(
        "/api/uploads?site=a", files={"file": ("x.zip", b"not a zip")}, headers=auth
    )
    assert bad.status_code == 400 and "zip" in bad.json()["detail"]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("../escape.txt", "x")
    evil = world.client.post(
        "/api/uploads?site=a", files={"file": ("e.zip", buf.getvalue())}, headers=auth
    )
    assert evil.status_code == 400 and "relative path" in evil.json()["detail"]
    empty = io.BytesIO()
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "x")
    r = world.client.post(
        "/api/uploads?site=a", files={"file": ("r.zip", empty.getvalue())}, headers=auth
    )
    assert r.status_code == 400 and "inspect" in r.json()["detail"]
    assert not (world.root / "escape.txt").exists()
    assert _count(world) == before
    assert sorted(p.name for p in world.store.rglob("*") if p.is_file()) == blobs


def test_upload_roles(world: World) -> None:
    out = make_output(world.root / "new", "c1", [alarm(1, [0.0, 0.0, 1.0])])
    data = {"file": ("c1.zip", zip_folder(out))}
    assert (
        world.client.post("/api/uploads?site=a", files=data, headers=world.auth("vic")).status_code
        == 403
    )
    assert world.client.post(
        "/api/uploads?site=c", files=data, headers=world.auth("ana")
    ).status_code in (403, 404)
    r = world.client.post("/api/uploads?site=c", files=data, headers=world.auth("boss"))
    assert r.status_code == 201 and r.json()["site"] == "c"
