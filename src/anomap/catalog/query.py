"""Reading the catalog: lists with filters, one record in full, exports (JSON, CSV) and the
store's verification. Everything returns plain JSON-able dicts (the jobs print them; the API
serves them)."""

from __future__ import annotations

import csv
import datetime as dt
import io
from collections.abc import Sequence
from typing import Any

from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

from anomap.catalog.db import Catalog
from anomap.catalog.lifecycle import audit_trail, get_finding
from anomap.catalog.models import (
    STATUSES,
    Blob,
    Finding,
    Inspection,
    Observation,
    Site,
)
from anomap.catalog.store import BlobProblem
from anomap.core.findings import FINDING_KINDS
from anomap.errors import CatalogError, InputError

EXPORT_SCHEMA_VERSION = 1
LISTS = ("sites", "inspections", "findings")

#: findings CSV export: one row per observation (a finding in one inspection).
EXPORT_CSV_COLUMNS = (
    "finding_id",
    "status",
    "version",
    "site",
    "inspection_id",
    "inspection_date",
    "file_finding_id",
    "kind",
    "level",
    "label",
    "modalities",
    "defect_class",
    "severity",
    "object_id",
    "asset_id",
    "x_m",
    "y_m",
    "z_m",
    "thermal_peak_c",
    "acoustic_peak_db",
)


def _iso(value: dt.datetime | None) -> str | None:
    """ISO 8601 in UTC (SQLite gives times back without their zone: they are UTC)."""
    if value is None:
        return None
    return (value if value.tzinfo else value.replace(tzinfo=dt.UTC)).isoformat()


def check_filters(status: str | None, kind: str | None) -> None:
    """Raise InputError for a status or kind the catalog does not know."""
    if status is not None and status not in STATUSES:
        msg = f"--status {status!r} is not a status; give one of {', '.join(STATUSES)}"
        raise InputError(msg)
    if kind is not None and kind not in FINDING_KINDS:
        msg = f"--kind {kind!r} is not a finding kind; give one of {', '.join(FINDING_KINDS)}"
        raise InputError(msg)


def site_json(session: Session, site: Site) -> dict[str, Any]:
    n_insp = session.scalar(select(func.count()).where(Inspection.site_id == site.id))
    n_find = session.scalar(select(func.count()).where(Finding.site_id == site.id))
    return {
        "id": site.id,
        "name": site.name,
        "inspections": int(n_insp or 0),
        "findings": int(n_find or 0),
        "created_utc": _iso(site.created_utc),
    }


def inspection_json(i: Inspection, *, files: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {
        "id": i.id,
        "site": i.site.name,
        "date": _iso(i.date),
        "ran_utc": _iso(i.ran_utc),
        "recording": i.recording,
        "recording_digest": i.recording_digest,
        "recording_start_ns": i.recording_start_ns,
        "recording_end_ns": i.recording_end_ns,
        "platform": i.platform,
        "producer": i.producer,
        "anomap_version": i.anomap_version,
        "rig_sha256": i.rig_sha256,
        "config_sha256": i.config_sha256,
        "content_digest": i.content_digest,
        "source_path": i.source_path,
        "added_utc": _iso(i.added_utc),
    }
    if files:
        out["outputs"] = dict(i.outputs)
    return out


def finding_json(f: Finding, site: str) -> dict[str, Any]:
    return {
        "id": f.id,
        "site": site,
        "asset_id": f.asset_id,
        "kind": f.kind,
        "label": f.label,
        "level": f.level,
        "status": f.status,
        "version": f.version,
        "center": [f.x, f.y, f.z],
        "first_inspection_id": f.first_inspection_id,
        "last_inspection_id": f.last_inspection_id,
        "updated_utc": _iso(f.updated_utc),
    }


def _site_id(session: Session, name: str | None) -> int | None:
    if name is None:
        return None
    site = session.scalar(select(Site).where(Site.name == name))
    if site is None:
        msg = f"no site {name!r} in the catalog; `anomap catalog list sites` lists them"
        raise CatalogError(msg)
    return site.id


def _finding_query(
    session: Session, site: str | None, status: str | None, kind: str | None
) -> Select[Finding, str]:
    q = select(Finding, Site.name).join(Site, Site.id == Finding.site_id).order_by(Finding.id)
    sid = _site_id(session, site)
    if sid is not None:
        q = q.where(Finding.site_id == sid)
    if status is not None:
        q = q.where(Finding.status == status)
    if kind is not None:
        q = q.where(Finding.kind == kind)
    return q


def list_records(
    catalog: Catalog,
    what: str,
    *,
    site: str | None = None,
    status: str | None = None,
    kind: str | None = None,
) -> list[dict[str, Any]]:
    """The sites, inspections or findings (``what``), filtered by site name, status and kind
    (findings), oldest first."""
    if what not in LISTS:
        msg = f"cannot list {what!r}; give one of {', '.join(LISTS)}"
        raise InputError(msg)
    check_filters(status, kind)
    with catalog.sessions() as session:
        if what == "sites":
            sites = session.scalars(select(Site).order_by(Site.id))
            return [site_json(session, s) for s in sites if site is None or s.name == site]
        if what == "inspections":
            q = select(Inspection).order_by(Inspection.date, Inspection.id)
            sid = _site_id(session, site)
            if sid is not None:
                q = q.where(Inspection.site_id == sid)
            return [inspection_json(i) for i in session.scalars(q)]
        rows = session.execute(_finding_query(session, site, status, kind))
        return [finding_json(f, name) for f, name in rows]


def parse_id(text: str) -> tuple[str, int]:
    """``F12`` / ``12`` (a finding), ``I3`` (an inspection), ``S1`` (a site), ``A4`` (an
    asset) -> (what, number). Raises InputError otherwise."""
    t = text.strip().upper()
    what = {"F": "finding", "I": "inspection", "S": "site", "A": "asset"}.get(t[:1], "")
    digits = t[1:] if what else t
    if not digits.isdigit():
        msg = f"{text!r} is not a catalog ID; give F12 (finding), I3 (inspection) or S1 (site)"
        raise InputError(msg)
    return what or "finding", int(digits)


def show_record(catalog: Catalog, ident: str) -> dict[str, Any]:
    """One finding (with its observations and audit log), inspection (with its files and
    findings) or site, in full."""
    what, n = parse_id(ident)
    with catalog.sessions() as session:
        if what == "finding":
            f = get_finding(session, n)
            site = session.get(Site, f.site_id)
            out = finding_json(f, site.name if site else "")
            out["observations"] = [
                {
                    "inspection_id": o.inspection_id,
                    "file_finding_id": o.file_finding_id,
                    "level": o.level,
                    "center": [o.x, o.y, o.z],
                    "values": o.values,
                    "measurements": o.measurements,
                    "thumbnails": o.thumbnails.get("files", []),
                }
                for o in f.observations
            ]
            out["audit"] = [
                {
                    "user": a.user_name,
                    "at_utc": _iso(a.at_utc),
                    "from": a.from_status,
                    "to": a.to_status,
                    "comment": a.comment,
                }
                for a in audit_trail(session, f.id)
            ]
            return out
        if what == "inspection":
            i = session.get(Inspection, n)
            if i is None:
                msg = f"no inspection I{n} in the catalog; `anomap catalog list inspections`"
                raise CatalogError(msg)
            out = inspection_json(i, files=True)
            obs = session.scalars(
                select(Observation)
                .where(Observation.inspection_id == i.id)
                .order_by(Observation.file_finding_id)
            )
            out["findings"] = [
                {"finding_id": o.finding_id, "file_finding_id": o.file_finding_id} for o in obs
            ]
            return out
        if what == "site":
            s = session.get(Site, n)
            if s is None:
                msg = f"no site S{n} in the catalog; `anomap catalog list sites` lists them"
                raise CatalogError(msg)
            return site_json(session, s)
        msg = f"{ident}: assets are shown with their findings (`catalog show F...`)"
        raise InputError(msg)


def export_json(
    catalog: Catalog, *, site: str | None = None, status: str | None = None, kind: str | None = None
) -> dict[str, Any]:
    """Every inspection (of ``site``) with its findings as findings.json had them
    (``record``) and what the catalog knows of them (finding id, status, version, asset)."""
    check_filters(status, kind)
    with catalog.sessions() as session:
        sid = _site_id(session, site)
        q = select(Inspection).order_by(Inspection.date, Inspection.id)
        if sid is not None:
            q = q.where(Inspection.site_id == sid)
        inspections = []
        for i in session.scalars(q):
            rows = session.execute(
                select(Observation, Finding)
                .join(Finding, Finding.id == Observation.finding_id)
                .where(Observation.inspection_id == i.id)
                .order_by(Observation.file_finding_id)
            )
            findings = [
                {
                    "finding_id": f.id,
                    "status": f.status,
                    "version": f.version,
                    "asset_id": f.asset_id,
                    "thumbnails": o.thumbnails.get("files", []),
                    "record": o.record,
                }
                for o, f in rows
                if (status is None or f.status == status) and (kind is None or f.kind == kind)
            ]
            inspections.append(inspection_json(i, files=True) | {"findings": findings})
        return {"schema_version": EXPORT_SCHEMA_VERSION, "inspections": inspections}


def export_csv(document: dict[str, Any]) -> str:
    """The findings of an :func:`export_json` document, one row per observation."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(EXPORT_CSV_COLUMNS)
    for i in document["inspections"]:
        for f in i["findings"]:
            r = f["record"]
            peak = r.get("peak") or {}
            writer.writerow(
                [
                    f["finding_id"],
                    f["status"],
                    f["version"],
                    i["site"],
                    i["id"],
                    i["date"],
                    r["id"],
                    r.get("kind") or "",
                    r["level"],
                    r.get("defect_class") or "+".join(r.get("modalities") or ()),
                    ";".join(r.get("modalities") or ()),
                    r.get("defect_class") or "",
                    r.get("severity") or "",
                    "" if r.get("object_id") is None else r["object_id"],
                    f["asset_id"],
                    *(f"{float(c):.6g}" for c in r["center"]),
                    "" if peak.get("thermal") is None else f"{peak['thermal']:.6g}",
                    "" if peak.get("acoustic") is None else f"{peak['acoustic']:.6g}",
                ]
            )
    return buf.getvalue()


def verify_store(catalog: Catalog) -> tuple[int, list[BlobProblem], list[str]]:
    """Re-hash every blob the catalog refers to: (blobs checked, problems, blobs in the folder
    that nothing refers to)."""
    with catalog.sessions() as session:
        names: Sequence[str] = list(session.scalars(select(Blob.sha256).order_by(Blob.sha256)))
    problems = [p for sha in names if (p := catalog.store.check(sha)) is not None]
    known = set(names)
    orphans = sorted(n for n in catalog.store.names() if n not in known)
    return len(names), problems, orphans
