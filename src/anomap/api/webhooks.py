"""The webhook delivery worker (docs/api.md): a thread beside the server that takes due
deliveries from the queue table (catalog/webhooks.py), POSTs each signed and records the
outcome; a crash mid-delivery leaves the row pending, delivered again after its lease.
"""

from __future__ import annotations

import logging
import threading
import time
import urllib.error
import urllib.request

from anomap.catalog.db import Catalog
from anomap.catalog.webhooks import (
    BACKOFF_BASE_S,
    MAX_ATTEMPTS,
    Claimed,
    body_bytes,
    claim,
    finish,
    sign,
)

log = logging.getLogger("anomap.api.webhooks")
TIMEOUT_S = 10.0


def deliver(d: Claimed, *, timeout_s: float = TIMEOUT_S) -> str | None:
    """POST one delivery; None when the receiver answered 2xx, else what went wrong."""
    body = body_bytes(d.id, d.event, d.payload)
    ts = int(time.time())
    req = urllib.request.Request(
        d.url,
        data=body,
        method="POST",
        headers={
            "Content-Type": "application/json",
            "User-Agent": "anomap-webhooks/1",
            "X-Anomap-Event": d.event,
            "X-Anomap-Delivery": str(d.id),
            "X-Anomap-Timestamp": str(ts),
            "X-Anomap-Signature": sign(d.secret, ts, body),
        },
    )
    try:
        with urllib.request.urlopen(req, timeout=timeout_s) as resp:
            code = int(resp.status)
    except urllib.error.HTTPError as err:
        return f"HTTP {err.code}"
    except (urllib.error.URLError, OSError, TimeoutError) as err:
        return f"{type(err).__name__}: {err}"[:300]
    return None if 200 <= code < 300 else f"HTTP {code}"


def run_once(
    catalog: Catalog, *, base_s: float = BACKOFF_BASE_S, max_attempts: int = MAX_ATTEMPTS
) -> int:
    """Deliver what is due now; returns how many were attempted."""
    batch = claim(catalog)
    for d in batch:
        error = deliver(d)
        status = finish(catalog, d.id, error=error, base_s=base_s, max_attempts=max_attempts)
        if error is not None:
            log.warning("webhook delivery %d (%s): %s; now %s", d.id, d.event, error, status)
    return len(batch)


class Worker:
    """The delivery loop in a daemon thread: every ``poll_s`` (at once while work is due)."""

    def __init__(
        self,
        catalog: Catalog,
        *,
        poll_s: float = 1.0,
        base_s: float = BACKOFF_BASE_S,
        max_attempts: int = MAX_ATTEMPTS,
    ) -> None:
        self.catalog = catalog
        self.poll_s = poll_s
        self.base_s = base_s
        self.max_attempts = max_attempts
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="anomap-webhooks", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=TIMEOUT_S + 5)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                n = run_once(self.catalog, base_s=self.base_s, max_attempts=self.max_attempts)
            except Exception:  # the loop outlives a database hiccup; the rows stay queued
                log.exception("webhook worker: will try again")
                n = 0
            if n == 0:
                self._stop.wait(self.poll_s)
