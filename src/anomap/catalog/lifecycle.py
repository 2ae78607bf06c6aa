"""A finding's lifecycle and an asset's identity, changed by people (docs/catalog.md).

Statuses: ``new -> acknowledged -> in_work -> resolved | false_alarm`` (:data:`TRANSITIONS`;
a finding may be called a false alarm at any open step, and a closed one reopened). Every
change is a row of the append-only audit log (user, time, from, to, comment) in the same
transaction; ``expected_version`` is optimistic concurrency: the change is refused with
ConflictError when someone changed the finding since it was read at that version.

Assets: :func:`merge_assets` makes several assets one (their findings move over);
:func:`split_asset` moves some findings of an asset onto a new one; both are recorded in
``asset_operation``.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from typing import Any

from sqlalchemy import event, select
from sqlalchemy.orm import Session
from sqlalchemy.orm.exc import StaleDataError

from anomap.catalog.db import Catalog, lock_for_writing
from anomap.catalog.models import STATUSES, Asset, AssetOperation, AuditLog, Finding
from anomap.catalog.webhooks import enqueue
from anomap.errors import CatalogError, ConflictError, InputError, TransitionError

#: Where each status may go.
TRANSITIONS: dict[str, tuple[str, ...]] = {
    "new": ("acknowledged", "false_alarm"),
    "acknowledged": ("in_work", "false_alarm"),
    "in_work": ("resolved", "false_alarm"),
    "resolved": ("acknowledged",),
    "false_alarm": ("acknowledged",),
}


def _refuse_change(_mapper: Any, _connection: Any, target: AuditLog) -> None:
    msg = f"the audit log is append-only: entry {target.id} cannot be changed or deleted"
    raise CatalogError(msg)


event.listen(AuditLog, "before_update", _refuse_change)
event.listen(AuditLog, "before_delete", _refuse_change)


def check_transition(finding_id: int, current: str, to: str) -> None:
    """Raise TransitionError (one line) unless ``current -> to`` is allowed."""
    if to not in STATUSES:
        msg = f"{to!r} is not a status; give one of {', '.join(STATUSES)}"
        raise InputError(msg)
    allowed = TRANSITIONS[current]
    if to not in allowed:
        msg = f"finding F{finding_id} is {current}; it can go to {' or '.join(allowed)}, not {to}"
        raise TransitionError(msg)


def get_finding(session: Session, finding_id: int) -> Finding:
    finding = session.get(Finding, finding_id)
    if finding is None:
        msg = f"no finding F{finding_id} in the catalog; `anomap catalog list findings` lists them"
        raise CatalogError(msg)
    return finding


def set_status(
    catalog: Catalog,
    finding_id: int,
    to: str,
    *,
    user: str,
    comment: str = "",
    expected_version: int | None = None,
) -> tuple[Finding, AuditLog]:
    """Move finding ``finding_id`` to status ``to`` as ``user``, with ``comment``. Returns the
    finding (its new version) and the audit entry. Raises CatalogError (no such finding),
    TransitionError (not allowed from its status), ConflictError (``expected_version`` is not
    its version: someone changed it since)."""
    if not user.strip():
        msg = "--user must name who changes the status"
        raise InputError(msg)
    try:
        with catalog.writes.begin() as session:
            finding = get_finding(session, finding_id)
            if expected_version is not None and finding.version != expected_version:
                msg = (
                    f"finding F{finding_id} is at version {finding.version}, not "
                    f"{expected_version}: someone changed it; read it again and retry"
                )
                raise ConflictError(msg)
            check_transition(finding_id, finding.status, to)
            entry = AuditLog(
                finding_id=finding.id,
                user_name=user,
                from_status=finding.status,
                to_status=to,
                comment=comment,
            )
            session.add(entry)
            before = finding.status
            finding.status = to
            finding.updated_utc = dt.datetime.now(dt.UTC)
            session.flush()
            # the webhook event is queued in the change's transaction: both land or neither
            event = {
                "finding_id": finding.id,
                "site_id": finding.site_id,
                "from": before,
                "to": to,
                "user": user,
                "comment": comment,
                "version": finding.version,
            }
            enqueue(session, finding.site_id, "status", event)
    except StaleDataError as err:
        msg = (
            f"finding F{finding_id} was changed by someone else meanwhile; read it again and retry"
        )
        raise ConflictError(msg) from err
    return finding, entry


def add_comment(catalog: Catalog, finding_id: int, *, user: str, text: str) -> AuditLog:
    """A comment on a finding: an audit entry whose status stays as it is (from = to); the
    finding's version does not change."""
    if not text.strip():
        msg = "a comment needs some text"
        raise InputError(msg)
    with catalog.writes.begin() as session:
        finding = get_finding(session, finding_id)
        entry = AuditLog(
            finding_id=finding.id,
            user_name=user,
            from_status=finding.status,
            to_status=finding.status,
            comment=text,
        )
        session.add(entry)
    return entry


def audit_trail(session: Session, finding_id: int) -> list[AuditLog]:
    """The audit log of a finding, oldest first."""
    return list(
        session.scalars(
            select(AuditLog).where(AuditLog.finding_id == finding_id).order_by(AuditLog.id)
        )
    )


def _assets(session: Session, ids: Sequence[int]) -> list[Asset]:
    out = []
    for i in ids:
        asset = session.get(Asset, i)
        if asset is None or asset.merged_into_id is not None:
            msg = f"no asset A{i} in the catalog (or it was merged into another)"
            raise CatalogError(msg)
        out.append(asset)
    return out


def merge_assets(
    catalog: Catalog, target_id: int, source_ids: Sequence[int], *, user: str, comment: str = ""
) -> AssetOperation:
    """Make assets ``source_ids`` part of ``target_id``: their findings move to it, they point
    to it (``merged_into_id``). Raises CatalogError for unknown assets or other sites."""
    with catalog.writes.begin() as session:
        lock_for_writing(session)
        target, *sources = _assets(session, [target_id, *source_ids])
        if any(s.site_id != target.site_id or s.id == target.id for s in sources):
            msg = "merge assets of one site, each once, into another one of them"
            raise CatalogError(msg)
        moved = []
        for s in sources:
            for f in session.scalars(select(Finding).where(Finding.asset_id == s.id)):
                f.asset_id = target.id
                moved.append(f.id)
            s.merged_into_id = target.id
        op = AssetOperation(
            site_id=target.site_id,
            op="merge",
            target_id=target.id,
            details={"sources": list(source_ids), "findings": moved},
            user_name=user,
            comment=comment,
        )
        session.add(op)
    return op


def split_asset(
    catalog: Catalog, source_id: int, finding_ids: Sequence[int], *, user: str, comment: str = ""
) -> AssetOperation:
    """Move findings ``finding_ids`` of asset ``source_id`` onto a new asset (a place where
    the first of them was last seen). Returns the operation (``target_id``: the new asset)."""
    with catalog.writes.begin() as session:
        lock_for_writing(session)
        (source,) = _assets(session, [source_id])
        findings = [get_finding(session, i) for i in finding_ids]
        if not findings or any(f.asset_id != source.id for f in findings):
            msg = f"split needs findings of asset A{source_id}"
            raise CatalogError(msg)
        first = findings[0]
        new = Asset(
            site_id=source.site_id,
            kind="place",
            object_id=None,
            label=first.label,
            name=source.name,
            x=first.x,
            y=first.y,
            z=first.z,
        )
        session.add(new)
        session.flush()
        for f in findings:
            f.asset_id = new.id
        op = AssetOperation(
            site_id=source.site_id,
            op="split",
            target_id=new.id,
            details={"source": source.id, "findings": list(finding_ids)},
            user_name=user,
            comment=comment,
        )
        session.add(op)
    return op
