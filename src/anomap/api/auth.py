"""Who a request is (docs/api.md): ``Authorization: Bearer anm_...`` (an API token), or the
browser's session cookie (``anomap_session``: HttpOnly, SameSite=Strict, signed with the
server's key, 12 h) with its CSRF token sent back as ``X-CSRF-Token`` on every state-changing
request. Without either: 401. Login is rate-limited per client and per name (429). Neither a
token, a password nor a cookie is ever logged.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import json
import secrets
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from fastapi import HTTPException, Request

from anomap.catalog.db import Catalog
from anomap.catalog.users import Principal, by_id, by_token, token_hash

SESSION_COOKIE = "anomap_session"
CSRF_COOKIE = "anomap_csrf"
CSRF_HEADER = "X-CSRF-Token"
SESSION_S = 12 * 3600
#: Login attempts allowed per client address and per name in LOGIN_WINDOW_S.
LOGIN_ATTEMPTS = 5
LOGIN_WINDOW_S = 60.0
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
#: How long a token's user and roles are remembered (s).
TOKEN_CACHE_S = 5.0


def _b64(data: bytes) -> str:
    return base64.urlsafe_b64encode(data).decode().rstrip("=")


def _unb64(text: str) -> bytes:
    return base64.urlsafe_b64decode(text + "=" * (-len(text) % 4))


@dataclass
class Sessions:
    """Signed, stateless session cookies: ``payload.mac`` with payload {user id, expiry, csrf
    token} and mac HMAC-SHA256 by ``key`` (random per server start unless given: restarting
    signs everyone out)."""

    key: bytes = field(default_factory=lambda: secrets.token_bytes(32))

    def make(self, user_id: int, now: float | None = None) -> tuple[str, str]:
        """(cookie value, csrf token) for a new session of ``user_id``."""
        csrf = secrets.token_urlsafe(24)
        exp = int((now if now is not None else time.time()) + SESSION_S)
        payload = _b64(json.dumps({"u": user_id, "e": exp, "c": csrf}).encode())
        mac = hmac.new(self.key, payload.encode(), hashlib.sha256).digest()
        return f"{payload}.{_b64(mac)}", csrf

    def read(self, cookie: str, now: float | None = None) -> tuple[int, str] | None:
        """(user id, csrf token) of a valid, unexpired cookie, else None."""
        payload, _, mac = cookie.partition(".")
        want = hmac.new(self.key, payload.encode(), hashlib.sha256).digest()
        try:
            if not hmac.compare_digest(_unb64(mac), want):
                return None
            doc = json.loads(_unb64(payload))
            user, exp, csrf = int(doc["u"]), int(doc["e"]), str(doc["c"])
        except (ValueError, KeyError, TypeError):
            return None
        if exp <= (now if now is not None else time.time()):
            return None
        return user, csrf


class RateLimit:
    """At most ``attempts`` in ``window_s`` per key (sliding window, in memory)."""

    def __init__(self, attempts: int = LOGIN_ATTEMPTS, window_s: float = LOGIN_WINDOW_S) -> None:
        self.attempts = attempts
        self.window_s = window_s
        self._seen: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def hit(self, *keys: str) -> float:
        """Count an attempt for each key; returns 0, or the seconds to wait when one of them
        is over the limit (then nothing is counted)."""
        now = time.monotonic()
        with self._lock:
            wait = 0.0
            for k in keys:
                q = self._seen.setdefault(k, deque())
                while q and q[0] <= now - self.window_s:
                    q.popleft()
                if len(q) >= self.attempts:
                    wait = max(wait, q[0] + self.window_s - now)
            if wait > 0:
                return wait
            for k in keys:
                self._seen[k].append(now)
            return 0.0


class TokenCache:
    """Who a token is, remembered for ``ttl_s`` (a revoked token, a changed role, takes effect
    within that time), so a busy client does not cost two queries per request. Keys are the
    tokens' sha256, never the tokens."""

    def __init__(self, ttl_s: float = TOKEN_CACHE_S, size: int = 10_000) -> None:
        self.ttl_s = ttl_s
        self.size = size
        self._seen: dict[str, tuple[float, Principal]] = {}
        self._lock = threading.Lock()

    def get(self, key: str) -> Principal | None:
        with self._lock:
            hit = self._seen.get(key)
        if hit is None or hit[0] <= time.monotonic():
            return None
        return hit[1]

    def put(self, key: str, who: Principal) -> None:
        with self._lock:
            if len(self._seen) >= self.size:
                self._seen.clear()
            self._seen[key] = (time.monotonic() + self.ttl_s, who)


def unauthorized() -> HTTPException:
    return HTTPException(
        401, "sign in: send Authorization: Bearer TOKEN or log in", {"WWW-Authenticate": "Bearer"}
    )


def cached_user(request: Request, tokens: TokenCache) -> Principal | None:
    """The request's user when it sends a well-formed bearer token the cache remembers (no
    database, no thread: the fast path of :func:`authenticate`), else None."""
    header = request.headers.get("authorization", "")
    scheme, _, token = header.partition(" ")
    token = token.strip()
    if scheme.lower() != "bearer" or not token:
        return None
    return tokens.get(token_hash(token))


def authenticate(
    request: Request, catalog: Catalog, sessions: Sessions, tokens: TokenCache | None = None
) -> Principal:
    """The request's user: by bearer token, else by session cookie (with the CSRF check on
    state-changing methods). Raises 401 (none or invalid) or 403 (CSRF token missing/wrong)."""
    header = request.headers.get("authorization", "")
    if header:
        scheme, _, token = header.partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            raise unauthorized()
        key = token_hash(token.strip())
        cached = tokens.get(key) if tokens is not None else None
        if cached is not None:
            return cached
        with catalog.sessions() as session:
            found = by_token(session, token.strip())
        if found is None:
            raise unauthorized()
        if tokens is not None:
            tokens.put(key, found[0])
        return found[0]
    cookie = request.cookies.get(SESSION_COOKIE)
    if not cookie:
        raise unauthorized()
    read = sessions.read(cookie)
    if read is None:
        raise unauthorized()
    user_id, csrf = read
    if request.method not in SAFE_METHODS:
        sent = request.headers.get(CSRF_HEADER, "")
        if not sent or not hmac.compare_digest(sent, csrf):
            raise HTTPException(403, f"send the session's CSRF token as {CSRF_HEADER}")
    with catalog.sessions() as session:
        who = by_id(session, user_id)
    if who is None:
        raise unauthorized()
    return who
