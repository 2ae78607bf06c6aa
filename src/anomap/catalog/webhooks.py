"""Webhooks (docs/api.md): a site's subscriptions and the delivery queue.

Events (``EVENTS``): ``alarm`` (a new finding at level alarm, on ``catalog add``) and
``status`` (a finding's status changed). :func:`enqueue` adds one ``webhook_delivery`` row per
subscribed webhook in the caller's session, so the event is queued in the same transaction as
the change (both land or neither). A worker (api/webhooks.py) :func:`claim`\\s due rows (a
lease: ``next_attempt_utc`` moved ahead, so a crash mid-delivery delivers again later: at
least once), POSTs them signed (:func:`sign`) and records the outcome (:func:`finish`):
delivered, or retried after ``BACKOFF_BASE_S * 2**(attempts-1)`` (at most ``BACKOFF_MAX_S``)
until ``MAX_ATTEMPTS``, then ``dead`` (listed for the site's admins).

Signature: ``X-Anomap-Signature: sha256=HEX`` with HEX = HMAC-SHA256(secret,
``"{timestamp}.{body}"``) and ``X-Anomap-Timestamp`` the Unix time of the attempt; a receiver
refuses a timestamp older than ``REPLAY_WINDOW_S`` (:func:`verify`) and a delivery id
(``X-Anomap-Delivery``) it has seen.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import json
import secrets
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from anomap.catalog.db import Catalog
from anomap.catalog.models import Webhook, WebhookDelivery
from anomap.errors import CatalogError, InputError

EVENTS = ("alarm", "status")
MAX_ATTEMPTS = 8
BACKOFF_BASE_S = 10.0
BACKOFF_MAX_S = 3600.0
#: How long a claimed delivery is held before another attempt may take it (s).
LEASE_S = 60.0
#: A receiver refuses a signature whose timestamp is older (or further ahead) than this (s).
REPLAY_WINDOW_S = 300


@dataclass(frozen=True, slots=True)
class Claimed:
    """A delivery taken by a worker: what to POST where, signed with ``secret``."""

    id: int
    url: str
    secret: str
    event: str
    payload: dict[str, Any]
    attempts: int


def body_bytes(delivery_id: int, event: str, payload: Mapping[str, Any]) -> bytes:
    doc = {"delivery": delivery_id, "event": event, "data": dict(payload)}
    return json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()


def sign(secret: str, timestamp: int, body: bytes) -> str:
    """``sha256=HEX``: HMAC-SHA256 of ``"{timestamp}." + body`` by ``secret``."""
    mac = hmac.new(secret.encode(), f"{timestamp}.".encode() + body, hashlib.sha256)
    return "sha256=" + mac.hexdigest()


def verify(
    secret: str,
    timestamp: str,
    body: bytes,
    signature: str,
    *,
    now: float,
    window_s: float = REPLAY_WINDOW_S,
) -> bool:
    """What a receiver checks: the signature, and that the timestamp is within the window."""
    try:
        ts = int(timestamp)
    except ValueError:
        return False
    if abs(now - ts) > window_s:
        return False
    return hmac.compare_digest(sign(secret, ts, body), signature)


def check_events(events: Sequence[str]) -> list[str]:
    bad = [e for e in events if e not in EVENTS]
    if bad or not events:
        msg = f"webhook events {list(events)!r}: give one or more of {', '.join(EVENTS)}"
        raise InputError(msg)
    return sorted(set(events))


def check_url(url: str) -> str:
    if not (url.startswith(("http://", "https://"))) or len(url) > 2000:
        msg = f"webhook url {url[:80]!r} must be an http:// or https:// URL"
        raise InputError(msg)
    return url


def add_webhook(
    catalog: Catalog, site_id: int, url: str, events: Sequence[str], secret: str | None = None
) -> Webhook:
    """Subscribe ``url`` to ``events`` of site ``site_id``; the secret is made when not given."""
    hook = Webhook(
        site_id=site_id,
        url=check_url(url),
        secret=secret or secrets.token_urlsafe(32),
        events={"events": check_events(events)},
    )
    with catalog.writes.begin() as session:
        session.add(hook)
    return hook


def enqueue(session: Session, site_id: int, event: str, payload: Mapping[str, Any]) -> int:
    """Queue ``event`` for every active webhook of the site subscribed to it, in ``session``'s
    transaction. Returns how many deliveries were queued."""
    hooks = session.scalars(
        select(Webhook).where(Webhook.site_id == site_id, Webhook.active.is_(True))
    )
    n = 0
    for hook in hooks:
        if event in (hook.events or {}).get("events", []):
            session.add(WebhookDelivery(webhook_id=hook.id, event=event, payload=dict(payload)))
            n += 1
    return n


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def claim(catalog: Catalog, *, limit: int = 10, lease_s: float = LEASE_S) -> list[Claimed]:
    """Take up to ``limit`` due pending deliveries: each one's attempt counted and its next
    attempt moved ``lease_s`` ahead (so another worker, or this one after a crash, takes it
    again only when this attempt has not finished)."""
    now = _now()
    due = (WebhookDelivery.status == "pending", WebhookDelivery.next_attempt_utc <= now)
    with catalog.sessions() as session:  # a read first: an idle queue takes no write lock
        if session.scalar(select(WebhookDelivery.id).where(*due).limit(1)) is None:
            return []
    out = []
    with catalog.writes.begin() as session:
        rows = session.execute(
            select(WebhookDelivery, Webhook)
            .join(Webhook, Webhook.id == WebhookDelivery.webhook_id)
            .where(*due)
            .order_by(WebhookDelivery.next_attempt_utc, WebhookDelivery.id)
            .limit(limit)
            .with_for_update(skip_locked=True, of=WebhookDelivery)
        )
        for d, hook in rows:
            d.attempts += 1
            d.next_attempt_utc = now + dt.timedelta(seconds=lease_s)
            out.append(Claimed(d.id, hook.url, hook.secret, d.event, dict(d.payload), d.attempts))
    return out


def backoff_s(attempts: int, base_s: float = BACKOFF_BASE_S) -> float:
    return float(min(base_s * 2 ** max(attempts - 1, 0), BACKOFF_MAX_S))


def finish(
    catalog: Catalog,
    delivery_id: int,
    *,
    error: str | None,
    base_s: float = BACKOFF_BASE_S,
    max_attempts: int = MAX_ATTEMPTS,
) -> str:
    """Record an attempt: delivered (``error`` None), else retried later or dead. Returns the
    delivery's status."""
    now = _now()
    with catalog.writes.begin() as session:
        d = session.get(WebhookDelivery, delivery_id)
        if d is None:
            return "gone"
        if error is None:
            d.status = "delivered"
            d.delivered_utc = now
            d.last_error = None
        else:
            d.last_error = error[:500]
            if d.attempts >= max_attempts:
                d.status = "dead"
            else:
                d.next_attempt_utc = now + dt.timedelta(seconds=backoff_s(d.attempts, base_s))
        return d.status


def deliveries(
    session: Session, site_ids: set[int] | None, status: str | None = None
) -> list[tuple[WebhookDelivery, Webhook]]:
    """Deliveries of the sites' webhooks (``status``: only those), newest first."""
    q = select(WebhookDelivery, Webhook).join(Webhook, Webhook.id == WebhookDelivery.webhook_id)
    if site_ids is not None:
        q = q.where(Webhook.site_id.in_(site_ids))
    if status is not None:
        q = q.where(WebhookDelivery.status == status)
    return [(d, h) for d, h in session.execute(q.order_by(WebhookDelivery.id.desc()).limit(1000))]


def retry(catalog: Catalog, delivery_id: int) -> WebhookDelivery:
    """Put a dead delivery back in the queue (attempts start again)."""
    with catalog.writes.begin() as session:
        d = session.get(WebhookDelivery, delivery_id)
        if d is None:
            msg = f"no webhook delivery {delivery_id}"
            raise CatalogError(msg)
        d.status = "pending"
        d.attempts = 0
        d.next_attempt_utc = _now()
    return d
