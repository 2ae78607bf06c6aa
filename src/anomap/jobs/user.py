"""``anomap user add|token``: the catalog's users (docs/api.md; catalog/users.py).

run_user_add("ana", role="admin")                   # an admin of every site
run_user_add("bo", role="viewer", site="plant-3", password="...")
run_user_token("ana")                               # the token, shown this once
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from anomap.catalog.db import open_catalog
from anomap.catalog.users import add_user, check_name, check_role, make_token


@dataclass(frozen=True)
class UserAddResult:
    name: str
    role: str
    site: str | None
    new: bool
    password: bool

    def text(self) -> str:
        where = f"on site {self.site}" if self.site else "on every site"
        how = "with a password" if self.password else "token only (no password)"
        verb = "added" if self.new else "updated"
        hint = f"make a token: anomap user token {self.name}"
        return f"{verb} user {self.name}: {self.role} {where}, {how}\n{hint}\n"

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "role": self.role,
            "site": self.site,
            "new": self.new,
            "password": self.password,
        }


def run_user_add(
    name: str,
    *,
    role: str,
    site: str | None = None,
    password: str | None = None,
    db: str | None = None,
) -> UserAddResult:
    """Make (or update) user ``name`` with ``role`` on ``site`` (None: admin of every site)."""
    check_name(name)
    check_role(role, site)
    with open_catalog(db) as catalog:
        user, new = add_user(catalog, name, role=role, site=site, password=password)
    return UserAddResult(user.name, role, site, new, password is not None)


@dataclass(frozen=True)
class UserTokenResult:
    name: str
    token: str
    prefix: str

    def text(self) -> str:
        return (
            f"{self.token}\n"
            f"(the API token of {self.name}; it is shown only now: keep it, send it as "
            "Authorization: Bearer TOKEN)\n"
        )

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "token": self.token, "prefix": self.prefix}


def run_user_token(
    name: str, *, label: str = "", expires_days: float | None = None, db: str | None = None
) -> UserTokenResult:
    """A new API token for user ``name``; only its hash is kept."""
    with open_catalog(db, create=False) as catalog:
        token, row = make_token(catalog, name, label=label, expires_days=expires_days)
    return UserTokenResult(name, token, row.prefix)
