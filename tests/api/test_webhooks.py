"""Webhooks: queued in the change's transaction, POSTed signed (HMAC-SHA256 over timestamp and
body) to a receiver on loopback, retried with backoff, dead letters listed for admins."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from tests.api.conftest import World, build
from tests.catalog.helpers import alarm, make_output

from anomap.api.app import create_app
from anomap.api.webhooks import run_once
from anomap.catalog.db import Catalog, open_catalog
from anomap.catalog.ingest import add_output
from anomap.catalog.models import WebhookDelivery
from anomap.catalog.webhooks import backoff_s, sign, verify


class Receiver:
    """A loopback HTTP server that records each POST; the first ``fail`` answers are 500."""

    def __init__(self, fail: int = 0) -> None:
        self.got: list[dict[str, Any]] = []
        self.fail = fail
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers["Content-Length"]))
                if outer.fail > 0:
                    outer.fail -= 1
                    self.send_response(500)
                else:
                    outer.got.append({"headers": dict(self.headers), "body": body})
                    self.send_response(204)
                self.end_headers()

            def log_message(self, *args: object) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/hook"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def receiver() -> Iterator[Receiver]:
    r = Receiver()
    yield r
    r.close()


def _catalog(world: World) -> Catalog:
    return open_catalog(world.db, store_dir=world.store)


def _site_a(world: World) -> int:
    return int(world.client.get("/api/sites", headers=world.auth("ana")).json()[0]["id"])


def _hook(world: World, url: str, events: list[str]) -> dict[str, Any]:
    r = world.client.post(
        f"/api/sites/{_site_a(world)}/webhooks",
        json={"url": url, "events": events},
        headers=world.auth("ana"),
    )
    assert r.status_code == 201, r.text
    return dict(r.json())


def _acknowledge(world: World, etag: str | None = None) -> Any:
    fid = world.client.get("/api/findings?status=new", headers=world.auth("ivo")).json()[
        "findings"
    ][0]["id"]
    if etag is None:
        etag = world.client.get(f"/api/findings/{fid}", headers=world.auth("ivo")).headers["ETag"]
    return world.client.post(
        f"/api/findings/{fid}/status",
        json={"status": "acknowledged"},
        headers={**world.auth("ivo"), "If-Match": etag},
    )


def test_signed_delivery(world: World, receiver: Receiver) -> None:
    hook = _hook(world, receiver.url, ["status"])
    assert hook["secret"]
    listed = world.client.get(
        f"/api/sites/{_site_a(world)}/webhooks", headers=world.auth("ana")
    ).json()
    assert listed[0]["secret"] is None  # shown once
    assert _acknowledge(world).status_code == 200
    assert _acknowledge(world, etag='"99"').status_code == 409  # refused: nothing queued
    with _catalog(world) as c:
        with c.sessions() as s:
            assert len(list(s.scalars(select(WebhookDelivery)))) == 1
        assert run_once(c) == 1
        assert run_once(c) == 0
    (got,) = receiver.got
    h = got["headers"]
    assert verify(
        hook["secret"],
        h["X-Anomap-Timestamp"],
        got["body"],
        h["X-Anomap-Signature"],
        now=time.time(),
    )
    assert not verify(
        "other", h["X-Anomap-Timestamp"], got["body"], h["X-Anomap-Signature"], now=time.time()
    )
    old = time.time() + 3600
    assert not verify(
        hook["secret"], h["X-Anomap-Timestamp"], got["body"], h["X-Anomap-Signature"], now=old
    )
    doc = json.loads(got["body"])
    assert doc["event"] == "status" and doc["data"]["to"] == "acknowledged"
    assert doc["data"]["user"] == "ivo"


def test_retries_then_dead_letter(world: World) -> None:
    failing = Receiver(fail=100)
    try:
        _hook(world, failing.url, ["status"])
        assert _acknowledge(world).status_code == 200
        with _catalog(world) as c:
            with c.writes.begin() as s:
                d = s.scalars(select(WebhookDelivery)).one()
                did = d.id
            for _ in range(3):
                with c.writes.begin() as s:  # due now (the test does not wait for the backoff)
                    d = s.get(WebhookDelivery, did)
                    assert d is not None and d.status == "pending"
                    d.next_attempt_utc = d.created_utc
                run_once(c, max_attempts=3)
    finally:
        failing.close()
    site = _site_a(world)
    dead = world.client.get(
        f"/api/sites/{site}/deliveries?status=dead", headers=world.auth("ana")
    ).json()
    assert [(d["id"], d["attempts"], d["last_error"]) for d in dead] == [(did, 3, "HTTP 500")]
    assert (
        world.client.get(f"/api/sites/{site}/deliveries", headers=world.auth("vic")).status_code
        == 403
    )
    again = world.client.post(f"/api/deliveries/{did}/retry", headers=world.auth("ana"))
    assert again.status_code == 200 and again.json()["status"] == "pending"
    assert [backoff_s(n, 10.0) for n in (1, 2, 3)] == [10.0, 20.0, 40.0]


def test_new_alarm_event_and_worker_thread(db_url: str, tmp_path: Any, receiver: Receiver) -> None:
    store, tokens = build(db_url, tmp_path)
    app = create_app(db_url, store, webhooks=True, webhook_poll_s=0.05)
    with TestClient(app) as client:
        auth = {"Authorization": f"Bearer {tokens['ana']}"}
        site = client.get("/api/sites", headers=auth).json()[0]["id"]
        r = client.post(
            f"/api/sites/{site}/webhooks",
            json={"url": receiver.url, "events": ["alarm"]},
            headers=auth,
        )
        secret = r.json()["secret"]
        with open_catalog(db_url, store_dir=store) as c:
            out = make_output(tmp_path / "more", "a9", [alarm(1, [7.0, 7.0, 1.0])], day=30)
            add_output(c, out, site="a")
        for _ in range(400):  # the worker polls every 0.05 s
            if receiver.got:
                break
            time.sleep(0.05)
    (got,) = receiver.got
    doc = json.loads(got["body"])
    assert doc["event"] == "alarm" and doc["data"]["site"] == "a"
    ts = got["headers"]["X-Anomap-Timestamp"]
    assert got["headers"]["X-Anomap-Signature"] == sign(secret, int(ts), got["body"])
