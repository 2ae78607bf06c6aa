"""Adding an output folder to the catalog (``anomap catalog add``; docs/catalog.md).

1. read the folder: inspection.json (io/manifest.py), findings.json (io/findings.py),
   changes.json when there is one, and every file's sha256; the content digest is the sha256
   of the sorted (path, sha256) list, so the same folder is the same inspection;
2. copy every file into the store (blobs already there are not written again);
3. in one transaction, holding the catalog's write lock: stop if the digest is in the catalog
   already (adding twice changes nothing); else the site, the inspection and its files, and
   each finding linked to the site's earlier one (change findings by their object id, the
   others by position within ``tolerance_m``, as change/history.py follows them) or a new one;
4. on any failure the transaction rolls back and the blobs this add wrote and nothing else
   references are removed: no rows, no orphan blobs.

Two processes adding at once both land: the write lock (SQLite's BEGIN IMMEDIATE, PostgreSQL's
advisory lock) serialises step 3, and step 3 checks again that the blobs it refers to are there.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from anomap.catalog.db import Catalog, lock_for_writing
from anomap.catalog.models import (
    Asset,
    AuditLog,
    Blob,
    Finding,
    Inspection,
    InspectionFile,
    Observation,
    Site,
)
from anomap.catalog.store import sha256_file
from anomap.catalog.webhooks import enqueue
from anomap.change.history import match_by_position
from anomap.core.findings import finding_kind, finding_object_id
from anomap.errors import CatalogError, InputError
from anomap.io.findings import FINDINGS_JSON, read_findings
from anomap.io.manifest import MANIFEST_FILE, read_manifest

#: Map findings of two inspections within this of each other are one finding (m).
DEFAULT_TOLERANCE_M = 0.25
DEFAULT_SITE = "default"
#: The user that the catalog itself writes into the audit log.
SYSTEM_USER = "anomap"
#: Stamps above this are wall time (ns since 1970, after 2001-09-09), below it sensor time.
_WALL_TIME_NS = 10**18
_THUMB = re.compile(r"(\d+)")


@dataclass(frozen=True, slots=True)
class OutputFolder:
    """An output folder read (step 1): files as (relative path, sha256, size in bytes)."""

    path: Path
    manifest: dict[str, Any]
    findings: tuple[dict[str, Any], ...]
    files: tuple[tuple[str, str, int], ...]
    digest: str

    def sha(self, rel: str) -> str | None:
        return next((s for p, s, _ in self.files if p == rel), None)


@dataclass(frozen=True, slots=True)
class AddResult:
    """What an add did: the inspection's id, its site, whether it was new (False: the same
    content was in the catalog already), findings new and linked to earlier ones, and the
    blobs written (count, bytes)."""

    inspection_id: int
    site: str
    added: bool
    new_findings: int = 0
    linked_findings: int = 0
    blobs_written: int = 0
    bytes_written: int = 0


def content_digest(files: Sequence[tuple[str, str, int]]) -> str:
    """The sha256 of the sorted ``path\\0sha256\\n`` lines of a folder's files."""
    h = hashlib.sha256()
    for rel, sha, _ in sorted(files):
        h.update(f"{rel}\0{sha}\n".encode())
    return h.hexdigest()


def read_output(out_dir: Path | str) -> OutputFolder:
    """Step 1. Raises InputError when ``out_dir`` is not an ``anomap inspect`` output folder."""
    folder = Path(out_dir)
    if not folder.is_dir():
        what = "does not exist" if not folder.exists() else "is not a folder"
        msg = f"{folder} {what}; give the output folder of an `anomap inspect` run"
        raise InputError(msg)
    if not (folder / MANIFEST_FILE).is_file() or not (folder / FINDINGS_JSON).is_file():
        msg = (
            f"{folder} is not an `anomap inspect` output (it has no {MANIFEST_FILE} and "
            f"{FINDINGS_JSON}); give the folder `anomap inspect --out` wrote"
        )
        raise InputError(msg)
    manifest = read_manifest(folder, option="")
    findings = read_findings(folder).findings
    files = []
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder)
        if p.is_symlink() or not p.is_file() or any(part.startswith(".") for part in rel.parts):
            continue
        sha, size = sha256_file(p)
        files.append((rel.as_posix(), sha, size))
    return OutputFolder(folder, manifest, tuple(findings), tuple(files), content_digest(files))


def _utc(text: Any) -> dt.datetime | None:
    try:
        return dt.datetime.strptime(str(text), "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=dt.UTC)
    except ValueError:
        return None


def inspection_date(manifest: Mapping[str, Any]) -> dt.datetime:
    """When the inspection was made: the recording's start when its stamps are wall time,
    else when the inspection ran, else now."""
    start = int(manifest.get("recording_start_ns", 0) or 0)
    if start > _WALL_TIME_NS:
        return dt.datetime.fromtimestamp(start / 1e9, dt.UTC)
    return _utc(manifest.get("ran_utc")) or dt.datetime.now(dt.UTC)


def finding_label(record: Mapping[str, Any]) -> str:
    """A finding's label: its defect class, else its modalities joined by ``+``."""
    return str(record.get("defect_class") or "+".join(record.get("modalities") or ()))


def thumbnails_of(folder: OutputFolder) -> dict[int, list[dict[str, str]]]:
    """Files under ``thumbnails/`` by the finding id that is the first number of their name."""
    out: dict[int, list[dict[str, str]]] = {}
    for rel, sha, _ in folder.files:
        if rel.startswith("thumbnails/") and (m := _THUMB.search(Path(rel).name)):
            out.setdefault(int(m.group(1)), []).append({"path": rel, "sha256": sha})
    return out


def _put_blobs(catalog: Catalog, folder: OutputFolder) -> list[str]:
    """Step 2; returns the blobs this call wrote. Raises CatalogError when a file changed
    while it was read."""
    written: list[str] = []
    for rel, sha, _ in folder.files:
        if catalog.store.has(sha):
            continue
        got, _, wrote = catalog.store.put_file(folder.path / rel)
        if wrote:
            written.append(got)
        if got != sha:
            msg = f"{folder.path / rel} changed while it was added; add the folder again"
            raise CatalogError(msg)
    return written


def _site(session: Session, name: str) -> Site:
    site = session.scalar(select(Site).where(Site.name == name))
    if site is None:
        site = Site(name=name)
        session.add(site)
        session.flush()
    return site


def _asset(session: Session, site: Site, record: Mapping[str, Any], oid: int | None) -> Asset:
    x, y, z = (float(v) for v in record["center"])
    asset = None
    if oid is not None:
        asset = session.scalar(
            select(Asset).where(
                Asset.site_id == site.id, Asset.kind == "object", Asset.object_id == oid
            )
        )
        while asset is not None and asset.merged_into_id is not None:
            asset = session.get(Asset, asset.merged_into_id)
    if asset is None:
        kind = "object" if oid is not None else "place"
        asset = Asset(site_id=site.id, kind=kind, object_id=oid, label=finding_label(record))
        session.add(asset)
    asset.x, asset.y, asset.z = x, y, z
    session.flush()
    return asset


def _match(
    session: Session, site: Site, records: Sequence[Mapping[str, Any]], tolerance_m: float
) -> list[Finding | None]:
    """The site's earlier finding of each record, or None (step 3's linking)."""
    earlier = list(
        session.scalars(select(Finding).where(Finding.site_id == site.id).order_by(Finding.id))
    )
    out: list[Finding | None] = [None] * len(records)
    groups: dict[tuple[str, str], list[int]] = {}
    for i, r in enumerate(records):
        kind = finding_kind(r)
        oid = finding_object_id(r)
        if kind == "change" and oid is not None:
            label = finding_label(r)
            for f in reversed(earlier):
                asset = session.get(Asset, f.asset_id)
                if (
                    f.kind == "change"
                    and f.label == label
                    and asset is not None
                    and asset.object_id == oid
                ):
                    out[i] = f
                    break
            continue
        groups.setdefault((kind, str(r.get("defect_class") or "")), []).append(i)
    for (group_kind, cls), idx in groups.items():
        prev = [
            f
            for f in earlier
            if f.kind == group_kind and (group_kind != "defect" or f.label == cls)
        ]
        if not prev:
            continue
        centers = [
            np.array([[f.x, f.y, f.z] for f in prev], dtype=np.float64),
            np.array([records[i]["center"] for i in idx], dtype=np.float64).reshape(-1, 3),
        ]
        tracks = match_by_position(centers, tolerance_m=tolerance_m)[1]
        for i, t in zip(idx, tracks.tolist(), strict=True):
            if t < len(prev):
                out[i] = prev[t]
    return out


def _link_findings(
    session: Session,
    site: Site,
    inspection: Inspection,
    folder: OutputFolder,
    tolerance_m: float,
) -> tuple[int, int]:
    """Each record of findings.json as an observation of an earlier finding or of a new one.
    Returns (new, linked)."""
    records = folder.findings
    thumbs = thumbnails_of(folder)
    matches = _match(session, site, records, tolerance_m)
    new = linked = 0
    now = dt.datetime.now(dt.UTC)
    for r, finding in zip(records, matches, strict=True):
        kind = finding_kind(r)
        oid = finding_object_id(r)
        x, y, z = (float(v) for v in r["center"])
        if finding is None:
            asset = _asset(session, site, r, oid)
            finding = Finding(
                site_id=site.id,
                asset_id=asset.id,
                kind=kind,
                label=finding_label(r),
                level=str(r["level"]),
                status="new",
                x=x,
                y=y,
                z=z,
                first_inspection_id=inspection.id,
                last_inspection_id=inspection.id,
            )
            session.add(finding)
            session.flush()
            session.add(
                AuditLog(
                    finding_id=finding.id,
                    user_name=SYSTEM_USER,
                    to_status="new",
                    comment=f"found in inspection I{inspection.id}",
                )
            )
            new += 1
            if finding.level == "alarm":
                event = {
                    "finding_id": finding.id,
                    "site_id": site.id,
                    "site": site.name,
                    "inspection_id": inspection.id,
                    "kind": kind,
                    "label": finding.label,
                    "level": finding.level,
                    "center": [x, y, z],
                }
                enqueue(session, site.id, "alarm", event)
        else:
            seen = session.get(Asset, finding.asset_id)
            if seen is not None:
                seen.x, seen.y, seen.z = x, y, z
            finding.x, finding.y, finding.z = x, y, z
            finding.level = str(r["level"])
            finding.label = finding_label(r)
            finding.last_inspection_id = inspection.id
            finding.updated_utc = now
            if finding.status == "resolved":
                session.add(
                    AuditLog(
                        finding_id=finding.id,
                        user_name=SYSTEM_USER,
                        from_status="resolved",
                        to_status="new",
                        comment=f"seen again in inspection I{inspection.id}",
                    )
                )
                finding.status = "new"
            linked += 1
        session.add(
            Observation(
                finding_id=finding.id,
                inspection_id=inspection.id,
                file_finding_id=int(r["id"]),
                kind=kind,
                level=str(r["level"]),
                modalities=";".join(r.get("modalities") or ()),
                defect_class=r.get("defect_class"),
                severity=r.get("severity"),
                object_id=oid,
                x=x,
                y=y,
                z=z,
                extent=dict(r.get("extent") or {}),
                values={k: r.get(k) or {} for k in ("peak", "mean", "unit")},
                measurements=dict(r.get("measurements") or {}),
                thumbnails={"files": thumbs.get(int(r["id"]), [])},
                record=json.loads(json.dumps(r)),
            )
        )
        session.flush()
    return new, linked


def _existing(session: Session, digest: str) -> Inspection | None:
    return session.scalar(select(Inspection).where(Inspection.content_digest == digest))


def check_options(site: str | None, tolerance_m: float) -> str:
    """The site's name (``default`` when None). Raises InputError for an empty name or a
    non-positive tolerance (m)."""
    if not tolerance_m > 0:
        msg = f"--tolerance-m must be > 0 metres, got {tolerance_m}"
        raise InputError(msg)
    name = (site or DEFAULT_SITE).strip()
    if not name:
        msg = "--site must not be empty; give the site's name"
        raise InputError(msg)
    return name


def add_output(
    catalog: Catalog,
    out_dir: Path | str | OutputFolder,
    *,
    site: str | None = None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
    source: str | None = None,
) -> AddResult:
    """Add the ``anomap inspect`` output ``out_dir`` (a folder, or one :func:`read_output`
    read) to ``catalog`` (module docstring). site: its site's name (default ``default``, made
    when new); tolerance_m: how far a finding may lie from the site's earlier one to be it.
    source: what to record as where it came from (default: the folder's path). Raises
    InputError for a folder that is not an inspect output, CatalogError when the catalog
    cannot take it."""
    site_name = check_options(site, tolerance_m)
    folder = out_dir if isinstance(out_dir, OutputFolder) else read_output(out_dir)
    with catalog.sessions() as session:
        found = _existing(session, folder.digest)
        if found is not None:
            return AddResult(found.id, found.site.name, added=False)
    written = _put_blobs(catalog, folder)
    try:
        with catalog.writes.begin() as session:
            lock_for_writing(session)
            found = _existing(session, folder.digest)
            if found is not None:
                result = AddResult(found.id, found.site.name, added=False)
            else:
                result = _insert(catalog, session, folder, site_name, tolerance_m, written, source)
    except BaseException:
        _take_back(catalog, written)
        raise
    if not result.added:
        _take_back(catalog, written)
    return result


def _insert(
    catalog: Catalog,
    session: Session,
    folder: OutputFolder,
    site_name: str,
    tolerance_m: float,
    written: Sequence[str],
    source: str | None = None,
) -> AddResult:
    # another add may have taken back a blob this one found in place: put it back
    for rel, sha, _ in folder.files:
        if not catalog.store.has(sha):
            catalog.store.put_file(folder.path / rel)
    site = _site(session, site_name)
    known = set(
        session.scalars(select(Blob.sha256).where(Blob.sha256.in_({s for _, s, _ in folder.files})))
    )
    for _, sha, size in folder.files:
        if sha not in known:
            session.add(Blob(sha256=sha, size=size))
            known.add(sha)
    session.flush()
    m = folder.manifest
    inspection = Inspection(
        site_id=site.id,
        content_digest=folder.digest,
        date=inspection_date(m),
        ran_utc=_utc(m.get("ran_utc")),
        recording_start_ns=int(m.get("recording_start_ns", 0) or 0),
        recording_end_ns=int(m.get("recording_end_ns", 0) or 0),
        producer=str(m.get("producer", "inspect")),
        platform=m.get("platform"),
        recording=str(m.get("recording", "")),
        recording_digest=m.get("recording_digest"),
        rig_sha256=folder.sha(str(m.get("rig_copy") or "rig.yaml")),
        config_sha256=folder.sha("config.resolved.yaml"),
        anomap_version=str(m.get("anomap_version", "")),
        outputs={p: s for p, s, _ in folder.files},
        manifest=json.loads(json.dumps(m)),
        source_path=source or str(folder.path.resolve()),
    )
    session.add(inspection)
    session.flush()
    for rel, sha, _ in folder.files:
        session.add(InspectionFile(inspection_id=inspection.id, path=rel, sha256=sha))
    session.flush()
    new, linked = _link_findings(session, site, inspection, folder, tolerance_m)
    sizes = {sha: n for _, sha, n in folder.files}
    return AddResult(
        inspection.id,
        site.name,
        added=True,
        new_findings=new,
        linked_findings=linked,
        blobs_written=len(written),
        bytes_written=sum(sizes[sha] for sha in written),
    )


def _take_back(catalog: Catalog, written: Sequence[str]) -> None:
    """Remove the blobs an add wrote that no row references (under the write lock, so no
    other add is between its check and its commit)."""
    if not written:
        return
    with catalog.writes.begin() as session:
        lock_for_writing(session)
        kept = set(session.scalars(select(Blob.sha256).where(Blob.sha256.in_(written))))
        for sha in written:
            if sha not in kept:
                catalog.store.remove(sha)
