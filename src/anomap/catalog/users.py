"""Users, API tokens and per-site roles (docs/api.md): what ``anomap user add|token`` and the
API's authentication read and write.

- passwords: argon2id hashes (argon2-cffi's defaults); a user without one signs in by token only;
- tokens: ``anm_`` + 32 random bytes (URL-safe), shown once when made; only their sha256 is
  kept (a token is random, so a plain hash is enough) with its first characters to tell them
  apart;
- roles: ``viewer < inspector < admin`` per site (``site_role``); a user made admin without a
  site is an admin of every site (``is_admin``).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import secrets
from collections.abc import Mapping
from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from anomap.catalog.db import Catalog
from anomap.catalog.models import ROLES, ApiToken, Site, SiteRole, User
from anomap.errors import CatalogError, InputError

TOKEN_PREFIX = "anm_"
#: How many characters of a token are kept in the clear (to tell tokens apart in lists).
SHOWN_PREFIX = 8
ROLE_RANK = {r: i for i, r in enumerate(ROLES, start=1)}


@dataclass(frozen=True, slots=True)
class Principal:
    """Who a request is: user id and name, whether an admin of every site, and the role on
    each site (site id -> role)."""

    user_id: int
    name: str
    is_admin: bool
    roles: Mapping[int, str]

    def can(self, site_id: int, role: str) -> bool:
        """Whether this user has at least ``role`` on site ``site_id``."""
        if self.is_admin:
            return True
        have = self.roles.get(site_id)
        return have is not None and ROLE_RANK[have] >= ROLE_RANK[role]

    def sites(self, role: str = "viewer") -> set[int] | None:
        """The site ids with at least ``role`` (None: every site, an admin)."""
        if self.is_admin:
            return None
        return {s for s, r in self.roles.items() if ROLE_RANK[r] >= ROLE_RANK[role]}


def hash_password(password: str) -> str:
    from argon2 import PasswordHasher

    return PasswordHasher().hash(password)


def check_password(password_hash: str | None, password: str) -> bool:
    """Whether ``password`` matches the argon2 hash (False without a hash)."""
    from argon2 import PasswordHasher
    from argon2.exceptions import InvalidHashError, VerificationError

    if not password_hash:
        # the same work as a real check, so a missing user is not told apart by its timing
        PasswordHasher().hash(password)
        return False
    try:
        return PasswordHasher().verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def check_role(role: str, site: str | None) -> None:
    if role not in ROLES:
        msg = f"--role {role!r} is not a role; give one of {', '.join(ROLES)}"
        raise InputError(msg)
    if site is None and role != "admin":
        msg = f"--role {role} needs --site (only an admin may be one of every site)"
        raise InputError(msg)
    if site is not None and not site.strip():
        msg = "--site must not be empty; give the site's name"
        raise InputError(msg)


def check_name(name: str) -> str:
    n = name.strip()
    if not n or len(n) > 200 or any(c.isspace() for c in n):
        msg = f"user name {name!r} must be 1-200 characters without spaces"
        raise InputError(msg)
    return n


def add_user(
    catalog: Catalog,
    name: str,
    *,
    role: str,
    site: str | None = None,
    password: str | None = None,
) -> tuple[User, bool]:
    """Make user ``name`` (or find it) and give it ``role`` on ``site`` (made when new; None
    with ``admin``: every site). A given password replaces the old one. Returns the user and
    whether it is new."""
    n = check_name(name)
    check_role(role, site)
    if password is not None and len(password) < 8:
        msg = "the password must have at least 8 characters"
        raise InputError(msg)
    with catalog.writes.begin() as session:
        user = session.scalar(select(User).where(User.name == n))
        new = user is None
        if user is None:
            user = User(name=n)
            session.add(user)
        if password is not None:
            user.password_hash = hash_password(password)
        if site is None:
            user.is_admin = True
        session.flush()
        if site is not None:
            s = session.scalar(select(Site).where(Site.name == site.strip()))
            if s is None:
                s = Site(name=site.strip())
                session.add(s)
                session.flush()
            existing = session.get(SiteRole, (user.id, s.id))
            if existing is None:
                session.add(SiteRole(user_id=user.id, site_id=s.id, role=role))
            else:
                existing.role = role
    return user, new


def make_token(
    catalog: Catalog, name: str, *, label: str = "", expires_days: float | None = None
) -> tuple[str, ApiToken]:
    """A new API token for user ``name``: (the token, shown only now; its row)."""
    token = TOKEN_PREFIX + secrets.token_urlsafe(32)
    expires = None
    if expires_days is not None:
        if not expires_days > 0:
            msg = f"--expires-days must be > 0, got {expires_days}"
            raise InputError(msg)
        expires = dt.datetime.now(dt.UTC) + dt.timedelta(days=expires_days)
    with catalog.writes.begin() as session:
        user = session.scalar(select(User).where(User.name == name))
        if user is None:
            msg = f"no user {name!r}; make it with `anomap user add {name} --role ...`"
            raise CatalogError(msg)
        row = ApiToken(
            user_id=user.id,
            token_hash=token_hash(token),
            prefix=token[:SHOWN_PREFIX],
            name=label,
            expires_utc=expires,
        )
        session.add(row)
    return token, row


def _aware(t: dt.datetime) -> dt.datetime:
    return t if t.tzinfo else t.replace(tzinfo=dt.UTC)


def principal(session: Session, user: User) -> Principal:
    roles = {
        r.site_id: r.role
        for r in session.scalars(select(SiteRole).where(SiteRole.user_id == user.id))
    }
    return Principal(user.id, user.name, user.is_admin, roles)


def by_token(session: Session, token: str) -> tuple[Principal, ApiToken] | None:
    """The user of an API token (None: unknown, revoked, expired or its user disabled)."""
    if not token.startswith(TOKEN_PREFIX):
        return None
    row = session.scalar(select(ApiToken).where(ApiToken.token_hash == token_hash(token)))
    if row is None or row.revoked:
        return None
    if row.expires_utc is not None and _aware(row.expires_utc) <= dt.datetime.now(dt.UTC):
        return None
    user = session.get(User, row.user_id)
    if user is None or user.disabled:
        return None
    return principal(session, user), row


def by_id(session: Session, user_id: int) -> Principal | None:
    user = session.get(User, user_id)
    if user is None or user.disabled:
        return None
    return principal(session, user)


def by_password(session: Session, name: str, password: str) -> Principal | None:
    """The user when ``password`` is theirs (None otherwise, after the same work)."""
    user = session.scalar(select(User).where(User.name == name))
    ok = check_password(user.password_hash if user else None, password)
    if not ok or user is None or user.disabled:
        return None
    return principal(session, user)
