"""Authentication and roles: every route of the OpenAPI schema refuses a request without a
token (401) and another site's objects (403/404); session cookies with CSRF; login rate limit;
secrets neither stored nor logged."""

from __future__ import annotations

import logging
import re
from typing import Any

import pytest
from sqlalchemy import select
from tests.api.conftest import World

from anomap.catalog.db import open_catalog
from anomap.catalog.models import ApiToken, Finding, Inspection, Site, User, WebhookDelivery
from anomap.catalog.webhooks import add_webhook

#: Routes anyone may call.
PUBLIC = {("POST", "/api/login")}
#: Routes without a path parameter, and the query that asks them for site b's objects.
SITE_B_QUERY = {
    ("GET", "/api/findings"): "site_id={b}",
    ("POST", "/api/uploads"): "site=b",
}
#: Routes without a path parameter that only ever show the caller's own things.
OWN = {("POST", "/api/logout"), ("GET", "/api/me"), ("GET", "/api/sites")}


def _routes(world: World) -> list[tuple[str, str]]:
    schema = world.client.get("/openapi.json").json()
    return [
        (method.upper(), path)
        for path, item in schema["paths"].items()
        for method in item
        if method in ("get", "post", "put", "patch", "delete")
    ]


def _site_b_ids(world: World) -> dict[str, Any]:
    with open_catalog(world.db, store_dir=world.store) as c, c.sessions() as s:
        site = s.scalar(select(Site).where(Site.name == "b"))
        assert site is not None
        f = s.scalar(select(Finding).where(Finding.site_id == site.id))
        i = s.scalar(select(Inspection).where(Inspection.site_id == site.id))
        assert f is not None and i is not None
        ids = {
            "site_id": site.id,
            "finding_id": f.id,
            "asset_id": f.asset_id,
            "inspection_id": i.id,
            "sha256": i.outputs["thumbnails/finding_1.png"],
            "path": "map.ply",
        }
    with open_catalog(world.db, store_dir=world.store) as c:
        hook = add_webhook(c, site.id, "http://127.0.0.1:9/hook", ["status"])
    ids["webhook_id"] = hook.id
    with open_catalog(world.db, store_dir=world.store) as c, c.writes.begin() as s:
        d = WebhookDelivery(webhook_id=hook.id, event="status", payload={}, status="dead")
        s.add(d)
        s.flush()
        ids["delivery_id"] = d.id
    return ids


def _call(world: World, method: str, url: str, headers: dict[str, str]) -> int:
    body: dict[str, Any] | None = None
    if method in ("POST", "PUT", "PATCH"):
        body = {
            "status": "acknowledged",
            "text": "x",
            "url": "http://127.0.0.1:9/",
            "events": ["status"],
        }
    if "/uploads" in url:
        r = world.client.post(url, headers=headers, files={"file": ("x.zip", b"PK")})
    else:
        r = world.client.request(method, url, headers={**headers, "If-Match": '"1"'}, json=body)
    return r.status_code


def test_every_route_needs_a_user_and_refuses_other_sites(world: World) -> None:
    ids = _site_b_ids(world)
    routes = _routes(world)
    assert len(routes) >= 18
    for method, path in routes:
        if (method, path) in PUBLIC:
            continue
        params = re.findall(r"{(\w+)}", path)
        url = path.format(**{p: ids[p] for p in params})
        if not params and (method, path) in SITE_B_QUERY:
            url += "?" + SITE_B_QUERY[(method, path)].format(b=ids["site_id"])
        elif not params:
            assert (method, path) in OWN, f"{method} {path}: add it to the walk's tables"
        assert _call(world, method, url, {}) == 401, (method, url)
        bad = {"Authorization": "Bearer anm_not-a-token"}
        assert _call(world, method, url, bad) == 401, (method, url)
        if params or (method, path) in SITE_B_QUERY:
            for name in ("ana", "ivo", "vic"):
                got = _call(world, method, url, world.auth(name))
                assert got in (403, 404), (name, method, url, got)


def test_openapi_docs_are_public(world: World) -> None:
    assert world.client.get("/docs").status_code == 200
    assert world.client.get("/openapi.json").json()["info"]["title"] == "anomap catalog API"


def test_lists_show_only_own_sites(world: World) -> None:
    sites = world.client.get("/api/sites", headers=world.auth("vic")).json()
    assert [s["name"] for s in sites] == ["a"]
    page = world.client.get("/api/findings", headers=world.auth("vic")).json()
    assert page["total"] == 2 and {f["site"] for f in page["findings"]} == {"a"}
    everything = world.client.get("/api/findings", headers=world.auth("boss")).json()
    assert everything["total"] == 3


def test_roles_are_checked_on_the_own_site(world: World) -> None:
    fid = world.client.get("/api/findings", headers=world.auth("vic")).json()["findings"][0]["id"]
    r = world.client.post(
        f"/api/findings/{fid}/status",
        json={"status": "acknowledged"},
        headers={**world.auth("vic"), "If-Match": '"1"'},
    )
    assert r.status_code == 403
    site = world.client.get("/api/sites", headers=world.auth("ivo")).json()[0]["id"]
    assert (
        world.client.get(f"/api/sites/{site}/webhooks", headers=world.auth("ivo")).status_code
        == 403
    )
    assert (
        world.client.get(f"/api/sites/{site}/webhooks", headers=world.auth("ana")).status_code
        == 200
    )


def test_tokens_are_kept_only_as_hashes(world: World) -> None:
    with open_catalog(world.db, store_dir=world.store) as c, c.sessions() as s:
        rows = list(s.scalars(select(ApiToken)))
        users = list(s.scalars(select(User)))
    stored = " ".join(f"{t.token_hash} {t.prefix}" for t in rows)
    for token in world.tokens.values():
        assert token not in stored
    vic = next(u for u in users if u.name == "vic")
    assert vic.password_hash is not None and vic.password_hash.startswith("$argon2id$")


def test_session_cookie_and_csrf(world: World, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    c = world.client
    r = c.post("/api/login", json={"name": "vic", "password": "vic-secret-1"})
    assert r.status_code == 200
    csrf = r.json()["csrf_token"]
    cookie = r.headers.get_list("set-cookie")
    session = next(h for h in cookie if h.startswith("anomap_session="))
    assert "HttpOnly" in session and "SameSite=strict" in session.replace("Strict", "strict")
    assert c.get("/api/me").json()["name"] == "vic"
    # a state-changing request with the cookie needs the CSRF token
    assert c.post("/api/logout").status_code == 403
    assert c.post("/api/logout", headers={"X-CSRF-Token": "wrong"}).status_code == 403
    assert c.post("/api/logout", headers={"X-CSRF-Token": csrf}).status_code == 204
    c.cookies.clear()
    assert c.get("/api/me").status_code == 401
    # a forged cookie is nobody
    c.cookies.set("anomap_session", session.split(";")[0].split("=", 1)[1][:-3] + "AAA")
    assert c.get("/api/me").status_code == 401
    c.cookies.clear()
    logged = caplog.text + " ".join(str(r.args) for r in caplog.records)
    assert "vic-secret-1" not in logged and csrf not in logged
    for token in world.tokens.values():
        assert token not in logged


def test_login_is_rate_limited(world: World) -> None:
    c = world.client
    codes = [
        c.post("/api/login", json={"name": "vic", "password": "wrong-password"}).status_code
        for _ in range(7)
    ]
    assert codes[:5] == [401] * 5
    assert codes[5:] == [429, 429]
    r = c.post("/api/login", json={"name": "vic", "password": "vic-secret-1"})
    assert r.status_code == 429 and int(r.headers["Retry-After"]) > 0


def test_token_only_user_cannot_log_in(world: World) -> None:
    r = world.client.post("/api/login", json={"name": "ivo", "password": "anything-at-all"})
    assert r.status_code == 401
