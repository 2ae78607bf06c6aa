"""What the API reads (docs/api.md): findings by site, status, kind, date range and bounding
box, a page at a time; an asset's history (its values over time); which sites a blob belongs
to; work orders for a CMMS. Each takes the site ids the caller may see (None: every site).
"""

from __future__ import annotations

import csv
import datetime as dt
import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import exists, func, select
from sqlalchemy.orm import Session

from anomap.catalog.models import Asset, Finding, Inspection, InspectionFile, Observation, Site
from anomap.catalog.query import _iso, check_filters

#: Work-order priority from a finding's level (1 most urgent) and the days until it is due.
PRIORITY = {"alarm": 1, "warning": 2}
DEFAULT_PRIORITY = 3
DUE_DAYS = {1: 7, 2: 30, 3: 90}
WORK_ORDER_COLUMNS = (
    "work_order_id",
    "asset",
    "asset_id",
    "location",
    "site",
    "priority",
    "due",
    "status",
    "kind",
    "level",
    "description",
    "link",
    "evidence",
)


@dataclass(frozen=True, slots=True)
class FindingFilter:
    """site ids (None: every site the caller may see), status, kind, the inspection dates a
    finding was seen in (``since`` <= date < ``until``) and a box (min x, y, z, max x, y, z; m)
    around its last centre."""

    site_ids: frozenset[int] | None = None
    status: str | None = None
    kind: str | None = None
    since: dt.datetime | None = None
    until: dt.datetime | None = None
    bbox: tuple[float, float, float, float, float, float] | None = None


def find_findings(
    session: Session,
    allowed: set[int] | None,
    flt: FindingFilter,
    *,
    limit: int = 100,
    offset: int = 0,
) -> tuple[int, list[dict[str, Any]]]:
    """(how many match, one page of them as :func:`query.finding_json`), by id. The page is
    read as plain rows of the columns it shows (no ORM objects: the API's busiest query)."""
    check_filters(flt.status, flt.kind)
    conds: list[Any] = []
    if allowed is not None:
        conds.append(Finding.site_id.in_(allowed))
    if flt.site_ids is not None:
        conds.append(Finding.site_id.in_(flt.site_ids))
    if flt.status is not None:
        conds.append(Finding.status == flt.status)
    if flt.kind is not None:
        conds.append(Finding.kind == flt.kind)
    if flt.since is not None or flt.until is not None:
        seen = (
            select(Observation.id)
            .join(Inspection, Inspection.id == Observation.inspection_id)
            .where(Observation.finding_id == Finding.id)
        )
        if flt.since is not None:
            seen = seen.where(Inspection.date >= flt.since)
        if flt.until is not None:
            seen = seen.where(Inspection.date < flt.until)
        conds.append(exists(seen))
    if flt.bbox is not None:
        x0, y0, z0, x1, y1, z1 = flt.bbox
        conds += [Finding.x.between(x0, x1), Finding.y.between(y0, y1), Finding.z.between(z0, z1)]
    page = select(*_PAGE_COLUMNS, Site.name).join(Site, Site.id == Finding.site_id)
    if session.get_bind().dialect.name == "postgresql":
        # one round trip: the count of all matches beside each row of the page (a window
        # count); a page past the end has no row to carry it, so then the count alone.
        # SQLite computes such a window over every match first (3x slower): two queries there
        windowed = page.add_columns(func.count().over()).where(*conds)
        found = session.execute(windowed.order_by(Finding.id).limit(limit).offset(offset)).all()
        if found or offset == 0:
            return int(found[0][14]) if found else 0, [_page_json(r) for r in found]
    total = session.scalar(select(func.count(Finding.id)).where(*conds)) or 0
    rows = session.execute(page.where(*conds).order_by(Finding.id).limit(limit).offset(offset))
    return int(total), [_page_json(r) for r in rows]


_PAGE_COLUMNS = (
    Finding.id,
    Finding.asset_id,
    Finding.kind,
    Finding.label,
    Finding.level,
    Finding.status,
    Finding.version,
    Finding.x,
    Finding.y,
    Finding.z,
    Finding.first_inspection_id,
    Finding.last_inspection_id,
    Finding.updated_utc,
)


def _page_json(r: Any) -> dict[str, Any]:
    """A row of ``_PAGE_COLUMNS`` + the site's name as :func:`query.finding_json`."""
    return {
        "id": r[0],
        "site": r[13],
        "asset_id": r[1],
        "kind": r[2],
        "label": r[3],
        "level": r[4],
        "status": r[5],
        "version": r[6],
        "center": [r[7], r[8], r[9]],
        "first_inspection_id": r[10],
        "last_inspection_id": r[11],
        "updated_utc": _iso(r[12]),
    }


def asset_history(session: Session, asset_id: int) -> list[dict[str, Any]]:
    """Every observation of the asset's findings, by inspection date: the values over time."""
    rows = session.execute(
        select(Observation, Inspection)
        .join(Inspection, Inspection.id == Observation.inspection_id)
        .join(Finding, Finding.id == Observation.finding_id)
        .where(Finding.asset_id == asset_id)
        .order_by(Inspection.date, Inspection.id, Observation.id)
    )
    return [
        {
            "finding_id": o.finding_id,
            "inspection_id": i.id,
            "date": _iso(i.date),
            "level": o.level,
            "center": [o.x, o.y, o.z],
            "values": o.values,
            "measurements": o.measurements,
        }
        for o, i in rows
    ]


def blob_sites(session: Session, sha256: str) -> set[int]:
    """The sites whose inspections hold the blob."""
    q = (
        select(Inspection.site_id)
        .join(InspectionFile, InspectionFile.inspection_id == Inspection.id)
        .where(InspectionFile.sha256 == sha256)
        .distinct()
    )
    return set(session.scalars(q))


def blob_path(session: Session, sha256: str, site_ids: set[int] | None) -> str | None:
    """The file name the blob has in one of the sites' inspections (None: in none)."""
    q = (
        select(InspectionFile.path)
        .join(Inspection, Inspection.id == InspectionFile.inspection_id)
        .where(InspectionFile.sha256 == sha256)
        .limit(1)
    )
    if site_ids is not None:
        q = q.where(Inspection.site_id.in_(site_ids))
    return session.scalar(q)


def work_orders(
    session: Session,
    site_id: int,
    *,
    base_url: str,
    statuses: Sequence[str] = ("new", "acknowledged", "in_work"),
) -> list[dict[str, Any]]:
    """One work order per open finding of the site: asset, location, priority from its level
    (alarm 1, warning 2, else 3), due (its last inspection's date + 7/30/90 days), a
    description, a link to it and its evidence images (the latest thumbnails' blob links)."""
    rows = session.execute(
        select(Finding, Asset, Site, Inspection)
        .join(Asset, Asset.id == Finding.asset_id)
        .join(Site, Site.id == Finding.site_id)
        .join(Inspection, Inspection.id == Finding.last_inspection_id)
        .where(Finding.site_id == site_id, Finding.status.in_(statuses))
        .order_by(Finding.id)
    )
    out = []
    base = base_url.rstrip("/")
    for f, a, s, i in rows:
        priority = PRIORITY.get(f.level, DEFAULT_PRIORITY)
        date = i.date if i.date.tzinfo else i.date.replace(tzinfo=dt.UTC)
        obs = session.scalar(
            select(Observation)
            .where(Observation.finding_id == f.id, Observation.inspection_id == i.id)
            .limit(1)
        )
        thumbs = (obs.thumbnails if obs else {}).get("files", [])
        peak = (obs.values.get("peak") if obs else None) or {}
        values = ", ".join(f"{k} peak {v:.4g}" for k, v in peak.items() if v is not None)
        out.append(
            {
                "work_order_id": f"F{f.id}",
                "asset": a.name or f"A{a.id} {a.label}".strip(),
                "asset_id": a.id,
                "location": f"{s.name} x={f.x:.2f} y={f.y:.2f} z={f.z:.2f} m",
                "site": s.name,
                "priority": priority,
                "due": (date + dt.timedelta(days=DUE_DAYS[priority])).date().isoformat(),
                "status": f.status,
                "kind": f.kind,
                "level": f.level,
                "description": (
                    f"{f.level} {f.kind} {f.label} seen in inspection I{i.id} on "
                    f"{date.date().isoformat()}" + (f" ({values})" if values else "")
                ),
                "link": f"{base}/api/findings/{f.id}",
                "evidence": [f"{base}/api/blobs/{t['sha256']}" for t in thumbs],
            }
        )
    return out


def work_orders_csv(orders: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(WORK_ORDER_COLUMNS)
    for o in orders:
        writer.writerow([" ".join(o[c]) if c == "evidence" else o[c] for c in WORK_ORDER_COLUMNS])
    return buf.getvalue()
