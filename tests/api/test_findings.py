"""Reading and changing findings: filters, ETag/If-Match (one of two concurrent changes wins,
the other gets 409, nothing lost), comments, an asset's history, blobs, work orders."""

from __future__ import annotations

import csv
import io
import threading
from typing import Any

from tests.api.conftest import World


def _findings(world: World, who: str = "boss", **params: Any) -> dict[str, Any]:
    r = world.client.get("/api/findings", params=params, headers=world.auth(who))
    assert r.status_code == 200, r.text
    return r.json()


def _site(world: World, name: str) -> int:
    sites = world.client.get("/api/sites", headers=world.auth("boss")).json()
    return next(s["id"] for s in sites if s["name"] == name)


def test_filters(world: World) -> None:
    a = _site(world, "a")
    assert _findings(world, site_id=a)["total"] == 2
    assert [f["kind"] for f in _findings(world, site_id=a, kind="defect")["findings"]] == ["defect"]
    assert _findings(world, status="acknowledged")["total"] == 0
    # site a: days 0 and 7 of 2026-01; site b: day 3
    assert (
        _findings(world, since="2026-01-03T00:00:00Z", until="2026-01-05T00:00:00Z")["total"] == 1
    )
    assert _findings(world, since="2026-01-06T00:00:00Z")["total"] == 2
    box = _findings(world, bbox="-1,-1,0,1,1,2")["findings"]
    assert [f["kind"] for f in box] == ["alarm"] and box[0]["site"] == "a"
    page = _findings(world, limit=1, offset=1)
    assert page["total"] == 3 and len(page["findings"]) == 1
    bad = world.client.get("/api/findings", params={"bbox": "1,2,3"}, headers=world.auth("boss"))
    assert bad.status_code == 400
    bad = world.client.get("/api/findings", params={"status": "nope"}, headers=world.auth("boss"))
    assert bad.status_code == 400


def test_status_change_needs_if_match(world: World) -> None:
    fid = _findings(world, "ivo")["findings"][0]["id"]
    r = world.client.get(f"/api/findings/{fid}", headers=world.auth("ivo"))
    etag = r.headers["ETag"]
    url = f"/api/findings/{fid}/status"
    body = {"status": "acknowledged", "comment": "on it"}
    assert world.client.post(url, json=body, headers=world.auth("ivo")).status_code == 428
    ok = world.client.post(url, json=body, headers={**world.auth("ivo"), "If-Match": etag})
    assert ok.status_code == 200 and ok.json()["status"] == "acknowledged"
    assert ok.headers["ETag"] != etag
    stale = world.client.post(
        url, json={"status": "in_work"}, headers={**world.auth("ivo"), "If-Match": etag}
    )
    assert stale.status_code == 409
    illegal = world.client.post(
        url,
        json={"status": "resolved"},
        headers={**world.auth("ivo"), "If-Match": ok.headers["ETag"]},
    )
    assert illegal.status_code == 409 and "in_work" in illegal.json()["detail"]


def test_two_clients_one_wins(world: World) -> None:
    for round_ in range(4):
        fid = _findings(world, "ivo", status="new")["findings"][0]["id"]
        etag = world.client.get(f"/api/findings/{fid}", headers=world.auth("ivo")).headers["ETag"]
        barrier = threading.Barrier(2)
        codes: dict[str, int] = {}

        def change(
            who: str,
            to: str,
            fid: int = fid,
            etag: str = etag,
            barrier: threading.Barrier = barrier,
            codes: dict[str, int] = codes,
        ) -> None:
            barrier.wait()
            r = world.client.post(
                f"/api/findings/{fid}/status",
                json={"status": to, "comment": who},
                headers={**world.auth(who), "If-Match": etag},
            )
            codes[who] = r.status_code

        threads = [
            threading.Thread(target=change, args=("ivo", "acknowledged")),
            threading.Thread(target=change, args=("ana", "false_alarm")),
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert sorted(codes.values()) == [200, 409], (round_, codes)
        winner = next(w for w, c in codes.items() if c == 200)
        detail = world.client.get(f"/api/findings/{fid}", headers=world.auth("ivo")).json()
        assert detail["status"] == {"ivo": "acknowledged", "ana": "false_alarm"}[winner]
        changes = [a for a in detail["audit"] if a["from"] is not None]
        assert [a["user"] for a in changes] == [winner]  # nothing lost, nothing doubled
        if detail["status"] == "acknowledged":
            # back to new for the next round is not a step: take the other finding
            world.client.post(
                f"/api/findings/{fid}/status",
                json={"status": "false_alarm"},
                headers={**world.auth("ana"), "If-Match": f'"{detail["version"]}"'},
            )
        if not _findings(world, "ivo", status="new")["total"]:
            break


def test_comments_keep_the_version(world: World) -> None:
    fid = _findings(world, "ivo")["findings"][0]["id"]
    before = world.client.get(f"/api/findings/{fid}", headers=world.auth("ivo"))
    r = world.client.post(
        f"/api/findings/{fid}/comments", json={"text": "hot spot, check"}, headers=world.auth("ivo")
    )
    assert r.status_code == 201 and r.json()["comment"] == "hot spot, check"
    after = world.client.get(f"/api/findings/{fid}", headers=world.auth("ivo"))
    assert after.headers["ETag"] == before.headers["ETag"]
    assert after.json()["audit"][-1]["comment"] == "hot spot, check"
    viewer = world.client.post(
        f"/api/findings/{fid}/comments", json={"text": "x"}, headers=world.auth("vic")
    )
    assert viewer.status_code == 403


def test_asset_history_and_blobs(world: World) -> None:
    alarm = _findings(world, "vic", kind="alarm")["findings"][0]
    hist = world.client.get(f"/api/assets/{alarm['asset_id']}/history", headers=world.auth("vic"))
    points = hist.json()["points"]
    assert [p["values"]["peak"]["thermal"] for p in points] == [70.0, 80.0]
    detail = world.client.get(f"/api/findings/{alarm['id']}", headers=world.auth("vic")).json()
    thumb = detail["observations"][-1]["thumbnails"][0]
    r = world.client.get(f"/api/blobs/{thumb['sha256']}", headers=world.auth("vic"))
    assert r.status_code == 200 and r.content.startswith(b"\x89PNG")
    assert r.headers["content-type"] == "image/png"
    assert world.client.get("/api/blobs/" + "0" * 64, headers=world.auth("vic")).status_code == 404
    insp = world.client.get(
        f"/api/inspections/{alarm['last_inspection_id']}", headers=world.auth("vic")
    )
    assert "map.ply" in insp.json()["outputs"]
    ply = world.client.get(
        f"/api/inspections/{alarm['last_inspection_id']}/files/map.ply", headers=world.auth("vic")
    )
    assert ply.status_code == 200 and ply.content.startswith(b"ply")
    html = world.client.get(
        f"/api/inspections/{alarm['last_inspection_id']}/files/report.html",
        headers=world.auth("vic"),
    )
    assert html.headers["content-security-policy"] == "sandbox"
    missing = world.client.get(
        f"/api/inspections/{alarm['last_inspection_id']}/files/nope.txt", headers=world.auth("vic")
    )
    assert missing.status_code == 404


def test_work_orders(world: World) -> None:
    a = _site(world, "a")
    orders = world.client.get(f"/api/sites/{a}/work-orders", headers=world.auth("vic")).json()
    assert [o["priority"] for o in orders] == [1, 2]
    first = orders[0]
    assert first["due"] == "2026-01-15"  # the last inspection (2026-01-08) + 7 days
    assert first["link"].endswith(f"/api/findings/{first['work_order_id'][1:]}")
    assert first["evidence"] and "/api/blobs/" in first["evidence"][0]
    r = world.client.get(f"/api/sites/{a}/work-orders?format=csv", headers=world.auth("vic"))
    assert r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert [row["work_order_id"] for row in rows] == [o["work_order_id"] for o in orders]
    assert rows[0]["location"].startswith("a x=")


def test_small_blobs_sent_whole_have_the_streamed_headers(world: World) -> None:
    """A thumbnail is read in one piece; a Range request streams it: same bytes, same headers
    (type, ETag, caching, nosniff, sandbox)."""
    alarm = _findings(world, "vic", kind="alarm")["findings"][0]
    detail = world.client.get(f"/api/findings/{alarm['id']}", headers=world.auth("vic")).json()
    sha = detail["observations"][-1]["thumbnails"][0]["sha256"]
    whole = world.client.get(f"/api/blobs/{sha}", headers=world.auth("vic"))
    ranged = world.client.get(
        f"/api/blobs/{sha}", headers={**world.auth("vic"), "Range": "bytes=0-"}
    )
    assert ranged.status_code in (200, 206) and ranged.content == whole.content
    for name in (
        "content-type",
        "etag",
        "cache-control",
        "x-content-type-options",
        "content-security-policy",
        "content-length",
        "last-modified",
    ):
        assert whole.headers[name] == ranged.headers[name], name
    assert whole.headers["etag"] == f'"{sha}"'
    assert world.client.get(f"/api/blobs/{sha}").status_code == 401


def test_finding_page_matches_the_finding(world: World) -> None:
    """The list's plain rows are the same JSON as one finding's own fields."""
    page = _findings(world, "ana")
    assert page["total"] == len(page["findings"]) > 0
    for row in page["findings"]:
        one = world.client.get(f"/api/findings/{row['id']}", headers=world.auth("ana")).json()
        assert {k: one[k] for k in row} == row
    past = _findings(world, "ana", offset=len(page["findings"]) + 5)
    assert past["total"] == page["total"] and past["findings"] == []
    assert _findings(world, "ana", bbox="100,100,100,101,101,101")["total"] == 0
