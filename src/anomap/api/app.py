"""The FastAPI app over the catalog (docs/api.md): ``create_app(db_url, store)``.

Every route but /api/login (and /docs, /openapi.json) needs a user (auth.py): 401 without
one. A user sees the sites they have a role on (viewer < inspector < admin; an admin of every
site sees all): another site's objects are 404, a role too low for the step is 403. Finding
status changes are optimistic: GET gives ``ETag: "VERSION"``, the change needs
``If-Match: "VERSION"`` (428 without it, 409 when someone changed it since).
"""

# no `from __future__ import annotations`: FastAPI reads the routes' annotations, which name
# the closure's own User dependency

import dataclasses
import datetime as dt
import mimetypes
import os
import tempfile
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from email.utils import formatdate
from pathlib import Path as FilePath
from typing import Annotated, Any, Literal

import anyio.to_thread
from fastapi import Depends, FastAPI, Header, HTTPException, Path, Query, Request, Response
from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse
from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from anomap.api.auth import (
    CSRF_COOKIE,
    SESSION_COOKIE,
    SESSION_S,
    RateLimit,
    Sessions,
    TokenCache,
    authenticate,
    cached_user,
)
from anomap.api.schemas import (
    AddOut,
    AssetHistory,
    AuditOut,
    CommentIn,
    DeliveryOut,
    FindingDetail,
    FindingOut,
    FindingPage,
    InspectionDetail,
    InspectionOut,
    LoginIn,
    LoginOut,
    Me,
    Problem,
    SiteOut,
    StatusIn,
    WebhookIn,
    WebhookOut,
    WorkOrder,
)
from anomap.api.upload import MAX_BYTES, unpack_zip, write_parts
from anomap.api.webhooks import Worker
from anomap.catalog.db import open_catalog
from anomap.catalog.ingest import add_output, check_options, read_output
from anomap.catalog.lifecycle import add_comment, set_status
from anomap.catalog.models import Asset, Finding, Inspection, Site, Webhook, WebhookDelivery
from anomap.catalog.query import _iso, finding_json, inspection_json, show_record, site_json
from anomap.catalog.search import (
    FindingFilter,
    asset_history,
    blob_path,
    find_findings,
    work_orders,
    work_orders_csv,
)
from anomap.catalog.users import Principal, by_password
from anomap.catalog.webhooks import add_webhook, deliveries, retry
from anomap.errors import ConflictError, InputError, TransitionError
from anomap.jobs.serve import SERVE_DB_ENV, SERVE_KEY_ENV

#: Blobs up to this size are read and sent in one piece (a thumbnail: no file-streaming
#: threads); larger ones, and Range requests, are streamed (FileResponse).
SMALL_BLOB = 256 * 1024
#: The routes' threads when the engine's pool does not say how many connections it keeps.
DEFAULT_THREADS = 8
#: A row id (the databases' integer columns are 32-bit).
MAX_ID = 2**31 - 1
Id = Annotated[int, Path(ge=1, le=MAX_ID)]
NOT_FOUND: dict[int | str, dict[str, Any]] = {
    404: {"model": Problem, "description": "not there, or not yours to see"}
}
AUTH: dict[int | str, dict[str, Any]] = {
    401: {"model": Problem},
    403: {"model": Problem},
    **NOT_FOUND,
}


def _problem(status: int, detail: str) -> JSONResponse:
    return JSONResponse({"detail": detail}, status_code=status)


def _etag(version: int) -> str:
    return f'"{version}"'


def _if_match(value: str | None) -> int:
    if value is None or not value.strip():
        raise HTTPException(428, 'send If-Match: "VERSION" (the ETag of GET /api/findings/{id})')
    text = value.strip().removeprefix("W/").strip('"')
    if not text.isdigit():
        raise HTTPException(400, f"If-Match {value[:40]!r} is not a finding's ETag")
    return int(text)


def _bbox(text: str | None) -> tuple[float, float, float, float, float, float] | None:
    if text is None:
        return None
    try:
        v = [float(p) for p in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 6 or any(v[k] > v[k + 3] for k in range(3)) or any(x != x for x in v):
        raise HTTPException(400, "bbox is min_x,min_y,min_z,max_x,max_y,max_z (m), min <= max")
    return (v[0], v[1], v[2], v[3], v[4], v[5])


def create_app(
    db_url: str | None = None,
    store: FilePath | None = None,
    *,
    webhooks: bool = False,
    webhook_poll_s: float = 1.0,
    webhook_backoff_s: float = 10.0,
    session_key: bytes | None = None,
    login_limit: RateLimit | None = None,
    max_upload_bytes: int = MAX_BYTES,
    token_cache_s: float = 5.0,
    threads: int | None = None,
) -> FastAPI:
    """The API over the catalog at ``db_url`` (db.py's resolve_url) with its store folder
    ``store`` (default beside the database). ``webhooks``: run the delivery worker while the
    app runs (``anomap serve`` does); ``token_cache_s``: how long a token's user and roles
    are remembered (auth.py's TokenCache); ``threads``: how many requests touch the database
    at once (the routes' thread pool; default: the connections the engine's pool keeps, so
    that no request opens and closes a connection of its own)."""
    catalog = open_catalog(db_url, store_dir=store)
    sessions = Sessions(session_key) if session_key else Sessions()
    limiter = login_limit or RateLimit()
    token_cache = TokenCache(token_cache_s)
    worker = Worker(catalog, poll_s=webhook_poll_s, base_s=webhook_backoff_s) if webhooks else None

    pool_size = getattr(catalog.engine.pool, "size", None)
    n_threads = threads or (pool_size() if callable(pool_size) else 0) or DEFAULT_THREADS

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        anyio.to_thread.current_default_thread_limiter().total_tokens = n_threads
        if worker is not None:
            worker.start()
        try:
            yield
        finally:
            if worker is not None:
                worker.stop()
            catalog.close()

    app = FastAPI(
        title="anomap catalog API",
        version="1",
        description="Sites, inspections and findings of the anomap catalog (docs/api.md).",
        lifespan=lifespan,
    )
    app.state.catalog = catalog

    @app.exception_handler(ConflictError)
    def _conflict(_r: Request, err: ConflictError) -> JSONResponse:
        return _problem(409, str(err))

    @app.exception_handler(TransitionError)
    def _transition(_r: Request, err: TransitionError) -> JSONResponse:
        return _problem(409, str(err))

    @app.exception_handler(InputError)
    def _input(_r: Request, err: InputError) -> JSONResponse:
        return _problem(400, str(err))

    async def user(request: Request) -> Principal:
        # a remembered token on the event loop; anything else (a database lookup) in a thread
        cached = cached_user(request, token_cache)
        if cached is not None:
            return cached
        return await run_in_threadpool(authenticate, request, catalog, sessions, token_cache)

    User = Annotated[Principal, Depends(user)]

    def site_of(session: Session, site_id: int, who: Principal, role: str) -> Site:
        site = session.get(Site, site_id)
        if site is None or not who.can(site.id, "viewer"):
            raise HTTPException(404, f"no site {site_id}")
        if not who.can(site.id, role):
            raise HTTPException(403, f"you need the {role} role on site {site.name}")
        return site

    def finding_of(session: Session, finding_id: int, who: Principal, role: str) -> Finding:
        f = session.get(Finding, finding_id)
        if f is None or not who.can(f.site_id, "viewer"):
            raise HTTPException(404, f"no finding {finding_id}")
        if not who.can(f.site_id, role):
            raise HTTPException(403, f"you need the {role} role on this finding's site")
        return f

    # -- sign in ------------------------------------------------------------------------------

    @app.post(
        "/api/login",
        response_model=LoginOut,
        responses={401: {"model": Problem}, 429: {"model": Problem}},
    )
    def login(body: LoginIn, request: Request, response: Response) -> LoginOut:
        """Sign in with a password: a session cookie (HttpOnly, SameSite=Strict) and its CSRF
        token (send it as X-CSRF-Token on state-changing requests). Rate-limited."""
        client = request.client.host if request.client else "-"
        wait = limiter.hit(f"ip:{client}", f"name:{body.name}")
        if wait > 0:
            raise HTTPException(
                429, "too many sign-in attempts; wait", {"Retry-After": str(int(wait) + 1)}
            )
        with catalog.sessions() as session:
            who = by_password(session, body.name, body.password)
        if who is None:
            raise HTTPException(401, "wrong name or password")
        cookie, csrf = sessions.make(who.user_id)
        secure = request.url.scheme == "https"
        response.set_cookie(
            SESSION_COOKIE,
            cookie,
            max_age=SESSION_S,
            httponly=True,
            samesite="strict",
            secure=secure,
            path="/",
        )
        response.set_cookie(
            CSRF_COOKIE,
            csrf,
            max_age=SESSION_S,
            httponly=False,
            samesite="strict",
            secure=secure,
            path="/",
        )
        return LoginOut(name=who.name, csrf_token=csrf)

    @app.post("/api/logout", status_code=204, responses=AUTH)
    def logout(who: User, response: Response) -> Response:
        """Drop the session cookies."""
        del who
        out = Response(status_code=204)
        out.delete_cookie(SESSION_COOKIE, path="/")
        out.delete_cookie(CSRF_COOKIE, path="/")
        return out

    @app.get("/api/me", response_model=Me, responses=AUTH)
    def me(who: User) -> Me:
        return Me(
            id=who.user_id,
            name=who.name,
            is_admin=who.is_admin,
            roles={str(k): v for k, v in who.roles.items()},
        )

    # -- read ---------------------------------------------------------------------------------

    @app.get("/api/sites", response_model=list[SiteOut], responses=AUTH)
    def sites(who: User) -> list[dict[str, Any]]:
        """The sites you have a role on."""
        allowed = who.sites()
        with catalog.sessions() as session:
            rows = session.scalars(select(Site).order_by(Site.id))
            return [site_json(session, s) for s in rows if allowed is None or s.id in allowed]

    @app.get("/api/sites/{site_id}", response_model=SiteOut, responses=AUTH)
    def site(site_id: Id, who: User) -> dict[str, Any]:
        with catalog.sessions() as session:
            return site_json(session, site_of(session, site_id, who, "viewer"))

    @app.get("/api/sites/{site_id}/inspections", response_model=list[InspectionOut], responses=AUTH)
    def inspections(site_id: Id, who: User) -> list[dict[str, Any]]:
        """The site's inspections, oldest first."""
        with catalog.sessions() as session:
            s = site_of(session, site_id, who, "viewer")
            q = (
                select(Inspection)
                .where(Inspection.site_id == s.id)
                .order_by(Inspection.date, Inspection.id)
            )
            return [inspection_json(i) for i in session.scalars(q)]

    @app.get("/api/inspections/{inspection_id}", response_model=InspectionDetail, responses=AUTH)
    def inspection(inspection_id: Id, who: User) -> dict[str, Any]:
        """One inspection: its files (path -> sha256) and its findings."""
        with catalog.sessions() as session:
            i = session.get(Inspection, inspection_id)
            if i is None or not who.can(i.site_id, "viewer"):
                raise HTTPException(404, f"no inspection {inspection_id}")
        return show_record(catalog, f"I{inspection_id}")

    @app.get("/api/findings", response_model=FindingPage, responses=AUTH)
    def findings(
        who: User,
        site_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
        status: str | None = None,
        kind: str | None = None,
        since: Annotated[
            dt.datetime | None, Query(description="seen in an inspection on or after")
        ] = None,
        until: Annotated[dt.datetime | None, Query(description="... and before")] = None,
        bbox: Annotated[
            str | None, Query(description="min_x,min_y,min_z,max_x,max_y,max_z (m)")
        ] = None,
        limit: Annotated[int, Query(ge=1, le=1000)] = 100,
        offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    ) -> Any:
        """Findings of your sites, filtered, by id, a page at a time."""
        box = _bbox(bbox)
        allowed = who.sites()
        if site_id is not None and allowed is not None and site_id not in allowed:
            raise HTTPException(404, f"no site {site_id}")
        flt = FindingFilter(
            site_ids=None if site_id is None else frozenset({site_id}),
            status=status,
            kind=kind,
            since=since,
            until=until,
            bbox=box,
        )
        with catalog.sessions() as session:
            total, rows = find_findings(session, allowed, flt, limit=limit, offset=offset)
        # the rows are FindingOut's shape already (tests/api/test_schema.py checks them):
        # sent as they are, not validated again by the response model
        return JSONResponse({"total": total, "limit": limit, "offset": offset, "findings": rows})

    @app.get("/api/findings/{finding_id}", response_model=FindingDetail, responses=AUTH)
    def finding(finding_id: Id, who: User, response: Response) -> dict[str, Any]:
        """A finding with its observations and audit log; ETag: its version."""
        with catalog.sessions() as session:
            finding_of(session, finding_id, who, "viewer")
        out = show_record(catalog, f"F{finding_id}")
        response.headers["ETag"] = _etag(out["version"])
        return out

    @app.get("/api/assets/{asset_id}/history", response_model=AssetHistory, responses=AUTH)
    def history(asset_id: Id, who: User) -> dict[str, Any]:
        """The asset's observations over time (values, measurements, level)."""
        with catalog.sessions() as session:
            a = session.get(Asset, asset_id)
            if a is None or not who.can(a.site_id, "viewer"):
                raise HTTPException(404, f"no asset {asset_id}")
            points = asset_history(session, a.id)
            return {
                "asset_id": a.id,
                "site_id": a.site_id,
                "kind": a.kind,
                "label": a.label,
                "points": points,
            }

    @app.get(
        "/api/blobs/{sha256}",
        response_class=FileResponse,
        responses={200: {"content": {"application/octet-stream": {}}}, **AUTH},
    )
    def blob(request: Request, sha256: str, who: User) -> Response:
        """A file of an inspection of your sites (thumbnails, map, report) by its sha256."""
        if len(sha256) != 64 or any(c not in "0123456789abcdef" for c in sha256):
            raise HTTPException(404, "no such blob")
        with catalog.sessions() as session:
            name = blob_path(session, sha256, who.sites())
        return send_blob(sha256, name, ranged="range" in request.headers)

    @app.get(
        "/api/inspections/{inspection_id}/files/{path:path}",
        response_class=FileResponse,
        responses={200: {"content": {"application/octet-stream": {}}}, **AUTH},
    )
    def inspection_file(request: Request, inspection_id: Id, path: str, who: User) -> Response:
        """A file of an inspection by its path in the output folder (map.ply, report.html,
        thumbnails/finding_3.png)."""
        with catalog.sessions() as session:
            i = session.get(Inspection, inspection_id)
            if i is None or not who.can(i.site_id, "viewer"):
                raise HTTPException(404, f"no inspection {inspection_id}")
            sha = i.outputs.get(path)
        if not isinstance(sha, str):
            raise HTTPException(404, f"inspection {inspection_id} has no file {path[:200]!r}")
        return send_blob(sha, path, ranged="range" in request.headers)

    def send_blob(sha256: str, name: str | None, *, ranged: bool = False) -> Response:
        path = catalog.store.path(sha256)
        if name is None or not path.is_file():
            raise HTTPException(404, "no such blob")
        kind = mimetypes.guess_type(name)[0] or "application/octet-stream"
        headers = {
            "ETag": f'"{sha256}"',
            "Cache-Control": "private, max-age=31536000, immutable",
            "X-Content-Type-Options": "nosniff",
            "Content-Security-Policy": "sandbox",
        }
        if not ranged:
            # a small file (a thumbnail) in one read, here in the route's thread
            with path.open("rb") as fh:
                stat = os.fstat(fh.fileno())
                data = fh.read(SMALL_BLOB + 1) if stat.st_size <= SMALL_BLOB else None
            if data is not None and len(data) <= SMALL_BLOB:
                headers["Last-Modified"] = formatdate(stat.st_mtime, usegmt=True)
                headers["Accept-Ranges"] = "bytes"
                return Response(data, media_type=kind, headers=headers)
        return FileResponse(path, media_type=kind, headers=headers)

    # -- write --------------------------------------------------------------------------------

    @app.post(
        "/api/findings/{finding_id}/status",
        response_model=FindingOut,
        responses={**AUTH, 409: {"model": Problem}, 428: {"model": Problem}},
    )
    def change_status(
        finding_id: Id,
        body: StatusIn,
        who: User,
        response: Response,
        if_match: Annotated[str | None, Header(description='"VERSION": the ETag you read')] = None,
    ) -> dict[str, Any]:
        """Move the finding to ``status`` (inspector). 409: someone changed it since your
        ETag, or the step is not allowed; 428: no If-Match."""
        with catalog.sessions() as session:
            finding_of(session, finding_id, who, "inspector")
        version = _if_match(if_match)
        f, _ = set_status(
            catalog,
            finding_id,
            body.status,
            user=who.name,
            comment=body.comment,
            expected_version=version,
        )
        response.headers["ETag"] = _etag(f.version)
        with catalog.sessions() as session:
            s = session.get(Site, f.site_id)
        return finding_json(f, s.name if s else "")

    @app.post(
        "/api/findings/{finding_id}/comments",
        status_code=201,
        response_model=AuditOut,
        responses=AUTH,
    )
    def comment(finding_id: Id, body: CommentIn, who: User) -> dict[str, Any]:
        """Comment on the finding (inspector); its status and version stay."""
        with catalog.sessions() as session:
            finding_of(session, finding_id, who, "inspector")
        e = add_comment(catalog, finding_id, user=who.name, text=body.text)
        return {
            "user": e.user_name,
            "at_utc": _iso(e.at_utc),
            "from": e.from_status,
            "to": e.to_status,
            "comment": e.comment,
        }

    upload_body = {
        "requestBody": {
            "required": True,
            "content": {
                "multipart/form-data": {
                    "schema": {
                        "type": "object",
                        "required": ["file"],
                        "properties": {
                            "file": {
                                "type": "array",
                                "items": {"type": "string", "format": "binary"},
                            }
                        },
                    }
                }
            },
        }
    }

    @app.post(
        "/api/uploads",
        status_code=201,
        response_model=AddOut,
        responses={**AUTH, 400: {"model": Problem}},
        openapi_extra=upload_body,
    )
    async def upload(
        request: Request, who: User, site: Annotated[str, Query(min_length=1, max_length=200)]
    ) -> dict[str, Any]:
        """Add an output folder (``catalog add``): one zip as ``file``, or its files as
        ``file`` parts named by their paths. Inspector on the site (a new site: an admin).
        The body is read only after the caller is known."""
        name = check_options(site, 0.25)
        with catalog.sessions() as session:
            s = session.scalar(select(Site).where(Site.name == name))
        if s is None and not who.is_admin:
            raise HTTPException(
                404 if not who.roles else 403, f"no site {name!r}; an admin makes new sites"
            )
        if s is not None and not who.can(s.id, "viewer"):
            raise HTTPException(404, f"no site {name!r}")
        if s is not None and not who.can(s.id, "inspector"):
            raise HTTPException(403, f"you need the inspector role on site {name}")
        form = await request.form(max_files=100_000, max_fields=100, max_part_size=max_upload_bytes)
        parts = [v for k, v in form.multi_items() if k == "file" and isinstance(v, UploadFile)]
        if not parts:
            raise HTTPException(
                400, "send the folder as multipart 'file' parts (one zip, or its files)"
            )
        return await run_in_threadpool(_add_upload, parts, name)

    def _add_upload(parts: list[UploadFile], site_name: str) -> dict[str, Any]:
        with tempfile.TemporaryDirectory(prefix="anomap-upload-") as tmp:
            dest = FilePath(tmp) / "out"
            dest.mkdir()
            first = parts[0].filename or ""
            if len(parts) == 1 and first.lower().endswith(".zip"):
                folder = unpack_zip(parts[0].file, dest, max_bytes=max_upload_bytes)
            else:
                folder = write_parts(
                    [(p.filename or "", p.file) for p in parts], dest, max_bytes=max_upload_bytes
                )
            read = read_output(folder)
            r = add_output(catalog, read, site=site_name, source=f"upload:{first}")
        return dataclasses.asdict(r)

    # -- work orders, webhooks (admins) -------------------------------------------------------

    @app.get(
        "/api/sites/{site_id}/work-orders",
        response_model=list[WorkOrder],
        responses={**AUTH, 200: {"content": {"text/csv": {}}}},
    )
    def orders(
        request: Request, site_id: Id, who: User, format: Literal["json", "csv"] = "json"
    ) -> Any:
        """The site's open findings as CMMS work orders (JSON or CSV)."""
        with catalog.sessions() as session:
            s = site_of(session, site_id, who, "viewer")
            rows = work_orders(session, s.id, base_url=str(request.base_url))
        if format == "csv":
            return PlainTextResponse(work_orders_csv(rows), media_type="text/csv")
        return rows

    def hook_json(h: Webhook, secret: bool = False) -> dict[str, Any]:
        return {
            "id": h.id,
            "site_id": h.site_id,
            "url": h.url,
            "events": list((h.events or {}).get("events", [])),
            "active": h.active,
            "secret": h.secret if secret else None,
        }

    @app.get("/api/sites/{site_id}/webhooks", response_model=list[WebhookOut], responses=AUTH)
    def hooks(site_id: Id, who: User) -> list[dict[str, Any]]:
        with catalog.sessions() as session:
            s = site_of(session, site_id, who, "admin")
            return [
                hook_json(h)
                for h in session.scalars(
                    select(Webhook).where(Webhook.site_id == s.id).order_by(Webhook.id)
                )
            ]

    @app.post(
        "/api/sites/{site_id}/webhooks", status_code=201, response_model=WebhookOut, responses=AUTH
    )
    def new_hook(site_id: Id, body: WebhookIn, who: User) -> dict[str, Any]:
        """Subscribe a URL to the site's events (admin); the signing secret is shown once."""
        with catalog.sessions() as session:
            site_of(session, site_id, who, "admin")
        return hook_json(add_webhook(catalog, site_id, body.url, body.events), secret=True)

    @app.delete("/api/webhooks/{webhook_id}", status_code=204, responses=AUTH)
    def drop_hook(webhook_id: Id, who: User) -> Response:
        """Stop a webhook (admin of its site); its deliveries stay listed."""
        with catalog.writes.begin() as session:
            h = session.get(Webhook, webhook_id)
            if h is None or not who.can(h.site_id, "viewer"):
                raise HTTPException(404, f"no webhook {webhook_id}")
            if not who.can(h.site_id, "admin"):
                raise HTTPException(403, "you need the admin role on the webhook's site")
            h.active = False
        return Response(status_code=204)

    def delivery_json(d: WebhookDelivery) -> dict[str, Any]:
        return {
            "id": d.id,
            "webhook_id": d.webhook_id,
            "event": d.event,
            "status": d.status,
            "attempts": d.attempts,
            "next_attempt_utc": _iso(d.next_attempt_utc),
            "last_error": d.last_error,
            "created_utc": _iso(d.created_utc),
            "payload": d.payload,
        }

    @app.get("/api/sites/{site_id}/deliveries", response_model=list[DeliveryOut], responses=AUTH)
    def site_deliveries(
        site_id: Id, who: User, status: Literal["pending", "delivered", "dead"] | None = None
    ) -> list[dict[str, Any]]:
        """The site's webhook deliveries (admin); ``status=dead``: the dead-letter list."""
        with catalog.sessions() as session:
            s = site_of(session, site_id, who, "admin")
            return [delivery_json(d) for d, _ in deliveries(session, {s.id}, status)]

    @app.post("/api/deliveries/{delivery_id}/retry", response_model=DeliveryOut, responses=AUTH)
    def retry_delivery(delivery_id: Id, who: User) -> dict[str, Any]:
        """Queue a dead delivery again (admin of its site)."""
        with catalog.sessions() as session:
            d = session.get(WebhookDelivery, delivery_id)
            h = session.get(Webhook, d.webhook_id) if d is not None else None
            if d is None or h is None or not who.can(h.site_id, "viewer"):
                raise HTTPException(404, f"no delivery {delivery_id}")
            if not who.can(h.site_id, "admin"):
                raise HTTPException(403, "you need the admin role on the webhook's site")
        return delivery_json(retry(catalog, delivery_id))

    return app


def app_from_env() -> FastAPI:
    """``anomap serve --workers N``'s app factory (uvicorn imports it in each worker): the
    catalog at ``$ANOMAP_SERVE_DB`` (else the default), with the webhook worker, signing
    session cookies with ``$ANOMAP_SERVE_SESSION_KEY`` (hex; else a key of its own)."""
    key = os.environ.get(SERVE_KEY_ENV)
    return create_app(
        os.environ.get(SERVE_DB_ENV) or None,
        webhooks=True,
        session_key=bytes.fromhex(key) if key else None,
    )
