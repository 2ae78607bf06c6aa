"""The catalog's schema (SQLAlchemy 2 typed declarative; docs/catalog.md).

- ``site``: a place inspected again and again.
- ``inspection``: one ``anomap inspect`` output added (its content digest makes adding twice a
  no-op), with what it is an inspection of and its files (``inspection_file`` -> ``blob``).
- ``asset``: an object of the site (by the change module's object id) or a place of map
  findings (by position), with identity across inspections; ``asset_operation`` records merges
  and splits.
- ``finding``: one fault on the site, followed through the inspections: its lifecycle status
  (``new -> acknowledged -> in_work -> resolved | false_alarm``), a ``version`` for optimistic
  concurrency, and one ``observation`` per inspection that saw it (kind, modality, level,
  position, extent, values, measurements, thumbnails as store refs, the findings.json record).
- ``audit_log``: append-only; every status change (user, time, from, to, comment).
- ``user``, ``api_token`` (hashed), ``site_role``, ``webhook``, ``webhook_delivery``: for the
  API and its webhooks (the queue table: a crash mid-delivery loses nothing).

Positions are map-frame metres; times are UTC.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

#: The lifecycle statuses of a finding, in order.
STATUSES = ("new", "acknowledged", "in_work", "resolved", "false_alarm")
#: Roles a user can have on a site.
ROLES = ("viewer", "inspector", "admin")

NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utcnow() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)
    type_annotation_map = {dt.datetime: DateTime(timezone=True), dict[str, Any]: JSON}  # noqa: RUF012


class Site(Base):
    __tablename__ = "site"
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)


class Blob(Base):
    """A file in the store: ``sha256`` (hex) names it, ``size`` in bytes."""

    __tablename__ = "blob"
    sha256: Mapped[str] = mapped_column(String(64), primary_key=True)
    size: Mapped[int] = mapped_column(BigInteger)
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)


class Inspection(Base):
    """One inspect output. ``date``: the recording's start when its stamps are wall time, else
    when the inspection ran; recording_start_ns: the recording's first pose stamp (sensor time,
    ns); outputs: {relative path: sha256} of every file of the folder."""

    __tablename__ = "inspection"
    id: Mapped[int] = mapped_column(primary_key=True)
    site_id: Mapped[int] = mapped_column(ForeignKey("site.id"), index=True)
    content_digest: Mapped[str] = mapped_column(String(64), unique=True)
    date: Mapped[dt.datetime]
    ran_utc: Mapped[dt.datetime | None]
    recording_start_ns: Mapped[int] = mapped_column(BigInteger, default=0)
    recording_end_ns: Mapped[int] = mapped_column(BigInteger, default=0)
    producer: Mapped[str] = mapped_column(String(40), default="inspect")
    platform: Mapped[str | None] = mapped_column(String(200))
    recording: Mapped[str] = mapped_column(Text)
    recording_digest: Mapped[str | None] = mapped_column(String(64))
    rig_sha256: Mapped[str | None] = mapped_column(ForeignKey("blob.sha256"))
    config_sha256: Mapped[str | None] = mapped_column(ForeignKey("blob.sha256"))
    anomap_version: Mapped[str] = mapped_column(String(40))
    outputs: Mapped[dict[str, Any]]
    manifest: Mapped[dict[str, Any]]
    source_path: Mapped[str] = mapped_column(Text)
    added_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)

    site: Mapped[Site] = relationship()
    files: Mapped[list[InspectionFile]] = relationship(
        back_populates="inspection", cascade="all, delete-orphan"
    )


class InspectionFile(Base):
    __tablename__ = "inspection_file"
    inspection_id: Mapped[int] = mapped_column(
        ForeignKey("inspection.id", ondelete="CASCADE"), primary_key=True
    )
    path: Mapped[str] = mapped_column(String(1000), primary_key=True)
    sha256: Mapped[str] = mapped_column(ForeignKey("blob.sha256"), index=True)
    inspection: Mapped[Inspection] = relationship(back_populates="files")


class Asset(Base):
    """An object (``kind`` "object", ``object_id`` the labeller's id) or a place of map
    findings (``kind`` "place") of a site; ``x, y, z``: where it was last seen (m, map frame);
    ``merged_into_id``: the asset it was merged into (then it holds no findings)."""

    __tablename__ = "asset"
    __table_args__ = (UniqueConstraint("site_id", "kind", "object_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    site_id: Mapped[int] = mapped_column(ForeignKey("site.id"), index=True)
    kind: Mapped[str] = mapped_column(String(20))
    object_id: Mapped[int | None]
    label: Mapped[str] = mapped_column(String(200), default="")
    name: Mapped[str] = mapped_column(String(200), default="")
    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    z: Mapped[float] = mapped_column(Float)
    merged_into_id: Mapped[int | None] = mapped_column(ForeignKey("asset.id"))
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)


class AssetOperation(Base):
    """A merge (``sources`` into ``target``) or split (``findings`` of ``source`` onto a new
    ``target``) of assets, by whom and why."""

    __tablename__ = "asset_operation"
    id: Mapped[int] = mapped_column(primary_key=True)
    site_id: Mapped[int] = mapped_column(ForeignKey("site.id"), index=True)
    op: Mapped[str] = mapped_column(String(10))
    target_id: Mapped[int] = mapped_column(ForeignKey("asset.id"))
    details: Mapped[dict[str, Any]]
    user_name: Mapped[str] = mapped_column(String(200))
    at_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)
    comment: Mapped[str] = mapped_column(Text, default="")


class Finding(Base):
    """One fault of a site through its inspections. kind: alarm/defect/change; label: the
    defect class or the modalities; x, y, z: its last observed centre (m, map frame)."""

    __tablename__ = "finding"
    __table_args__ = (Index("ix_finding_site_status", "site_id", "status"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    site_id: Mapped[int] = mapped_column(ForeignKey("site.id"))
    asset_id: Mapped[int] = mapped_column(ForeignKey("asset.id"), index=True)
    kind: Mapped[str] = mapped_column(String(20))
    label: Mapped[str] = mapped_column(String(200))
    level: Mapped[str] = mapped_column(String(20))
    status: Mapped[str] = mapped_column(String(20), default="new")
    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    z: Mapped[float] = mapped_column(Float)
    first_inspection_id: Mapped[int] = mapped_column(ForeignKey("inspection.id"))
    last_inspection_id: Mapped[int] = mapped_column(ForeignKey("inspection.id"))
    version: Mapped[int] = mapped_column(Integer, nullable=False)
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)
    updated_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)

    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012

    observations: Mapped[list[Observation]] = relationship(
        back_populates="finding", order_by="Observation.inspection_id"
    )


class Observation(Base):
    """A finding as one inspection saw it: file_finding_id its id in that findings.json;
    modalities ``;``-joined; x, y, z its centre (m); extent the PCA box; values
    {peak, mean, unit} per modality; thumbnails: sha256 refs into the store; record: the
    findings.json record as it was."""

    __tablename__ = "observation"
    __table_args__ = (UniqueConstraint("inspection_id", "file_finding_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    finding_id: Mapped[int] = mapped_column(ForeignKey("finding.id"), index=True)
    inspection_id: Mapped[int] = mapped_column(ForeignKey("inspection.id", ondelete="CASCADE"))
    file_finding_id: Mapped[int]
    kind: Mapped[str] = mapped_column(String(20))
    level: Mapped[str] = mapped_column(String(20))
    modalities: Mapped[str] = mapped_column(String(100))
    defect_class: Mapped[str | None] = mapped_column(String(100))
    severity: Mapped[str | None] = mapped_column(String(100))
    object_id: Mapped[int | None]
    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    z: Mapped[float] = mapped_column(Float)
    extent: Mapped[dict[str, Any]]
    values: Mapped[dict[str, Any]]
    measurements: Mapped[dict[str, Any]]
    thumbnails: Mapped[dict[str, Any]]
    record: Mapped[dict[str, Any]]

    finding: Mapped[Finding] = relationship(back_populates="observations")


class AuditLog(Base):
    """Append-only: a status change of a finding. Rows are never updated or deleted: the
    migration's triggers refuse it in the database, lifecycle.py's mapper events in the
    models."""

    __tablename__ = "audit_log"
    id: Mapped[int] = mapped_column(primary_key=True)
    finding_id: Mapped[int] = mapped_column(ForeignKey("finding.id"), index=True)
    user_id: Mapped[int | None] = mapped_column(ForeignKey("app_user.id"))
    user_name: Mapped[str] = mapped_column(String(200))
    at_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)
    from_status: Mapped[str | None] = mapped_column(String(20))
    to_status: Mapped[str] = mapped_column(String(20))
    comment: Mapped[str] = mapped_column(Text, default="")


class User(Base):
    """A person or service: password_hash an argon2 hash (None: token-only)."""

    __tablename__ = "app_user"
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    password_hash: Mapped[str | None] = mapped_column(String(300))
    is_admin: Mapped[bool] = mapped_column(default=False)
    disabled: Mapped[bool] = mapped_column(default=False)
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)


class ApiToken(Base):
    """An API token: only its sha256 is kept (shown once when made); prefix: its first
    characters, to tell tokens apart."""

    __tablename__ = "api_token"
    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("app_user.id", ondelete="CASCADE"), index=True)
    token_hash: Mapped[str] = mapped_column(String(128), unique=True)
    prefix: Mapped[str] = mapped_column(String(16))
    name: Mapped[str] = mapped_column(String(200), default="")
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)
    expires_utc: Mapped[dt.datetime | None]
    last_used_utc: Mapped[dt.datetime | None]
    revoked: Mapped[bool] = mapped_column(default=False)


class SiteRole(Base):
    """A user's role on a site: viewer, inspector or admin."""

    __tablename__ = "site_role"
    user_id: Mapped[int] = mapped_column(
        ForeignKey("app_user.id", ondelete="CASCADE"), primary_key=True
    )
    site_id: Mapped[int] = mapped_column(
        ForeignKey("site.id", ondelete="CASCADE"), primary_key=True
    )
    role: Mapped[str] = mapped_column(String(20))


class Webhook(Base):
    """A site's subscription: POST to ``url`` on ``events`` (e.g. {"events": ["alarm",
    "status"]}), signed with HMAC-SHA256 by ``secret``."""

    __tablename__ = "webhook"
    id: Mapped[int] = mapped_column(primary_key=True)
    site_id: Mapped[int] = mapped_column(ForeignKey("site.id", ondelete="CASCADE"), index=True)
    url: Mapped[str] = mapped_column(Text)
    secret: Mapped[str] = mapped_column(String(200))
    events: Mapped[dict[str, Any]]
    active: Mapped[bool] = mapped_column(default=True)
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)


class WebhookDelivery(Base):
    """One event to deliver (the queue): status pending / delivered / dead; attempts so far;
    next_attempt_utc when to try again (backoff)."""

    __tablename__ = "webhook_delivery"
    __table_args__ = (Index("ix_webhook_delivery_due", "status", "next_attempt_utc"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    webhook_id: Mapped[int] = mapped_column(ForeignKey("webhook.id", ondelete="CASCADE"))
    event: Mapped[str] = mapped_column(String(40))
    payload: Mapped[dict[str, Any]]
    status: Mapped[str] = mapped_column(String(20), default="pending")
    attempts: Mapped[int] = mapped_column(default=0)
    next_attempt_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)
    last_error: Mapped[str | None] = mapped_column(Text)
    created_utc: Mapped[dt.datetime] = mapped_column(default=utcnow)
    delivered_utc: Mapped[dt.datetime | None]
