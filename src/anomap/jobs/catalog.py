"""``anomap catalog init|add|list|show|export|verify|status``: the site catalog
(docs/catalog.md; the rooms's code is anomap.catalog).

    run_catalog_init("sqlite:///anomap.db")
    run_catalog_add(Path("out"), site="plant-3")     # idempotent by content digest
    run_catalog_status(12, "acknowledged", user="ana", comment="seen on site")

Each job opens the catalog (migrating it to the newest schema), does one thing, closes it and
returns a result with ``.text()`` (what the command prints) and ``.to_json()``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from anomap.catalog.db import open_catalog
from anomap.catalog.ingest import (
    DEFAULT_TOLERANCE_M,
    AddResult,
    add_output,
    check_options,
    read_output,
)
from anomap.catalog.lifecycle import merge_assets, set_status, split_asset
from anomap.catalog.migrate import head_revision
from anomap.catalog.query import (
    export_csv,
    export_json,
    list_records,
    parse_id,
    show_record,
    verify_store,
)
from anomap.catalog.store import BlobProblem
from anomap.errors import CatalogIntegrityError, InputError
from anomap.io.atomic import atomic_write_text
from anomap.io.jsonfile import json_text

EXPORT_FORMATS = ("json", "csv")


@dataclass(frozen=True)
class CatalogInitResult:
    url: str
    store: Path
    revision: str

    def text(self) -> str:
        return f"catalog {self.url} ready (schema {self.revision}); store {self.store}\n"

    def to_json(self) -> dict[str, Any]:
        return {"url": self.url, "store": str(self.store), "revision": self.revision}


def run_catalog_init(db: str | None = None) -> CatalogInitResult:
    """Make the catalog at ``db`` (or bring it to the newest schema)."""
    with open_catalog(db) as catalog:
        return CatalogInitResult(catalog.display_url, catalog.store.root, head_revision())


@dataclass(frozen=True)
class CatalogAddResult:
    url: str
    folder: Path
    result: AddResult

    def text(self) -> str:
        r = self.result
        if not r.added:
            return (
                f"{self.folder} is in the catalog already as I{r.inspection_id} (site {r.site})\n"
            )
        return (
            f"added {self.folder} as I{r.inspection_id} to site {r.site} of {self.url}: "
            f"{r.new_findings} new findings, {r.linked_findings} seen before; "
            f"{r.blobs_written} files stored ({r.bytes_written / 1e6:.1f} MB)\n"
        )

    def to_json(self) -> dict[str, Any]:
        r = self.result
        return {
            "url": self.url,
            "folder": str(self.folder),
            **dataclasses.asdict(r),
        }


def run_catalog_add(
    out: Path,
    *,
    site: str | None = None,
    db: str | None = None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
) -> CatalogAddResult:
    """Add the inspect output ``out`` (it and the options checked before the catalog is opened
    or made)."""
    check_options(site, tolerance_m)
    folder = read_output(out)
    with open_catalog(db) as catalog:
        result = add_output(catalog, folder, site=site, tolerance_m=tolerance_m)
        return CatalogAddResult(catalog.display_url, Path(out), result)


@dataclass(frozen=True)
class CatalogListResult:
    what: str
    rows: list[dict[str, Any]]

    def text(self) -> str:
        if not self.rows:
            return f"no {self.what}\n"
        lines = []
        for r in self.rows:
            if self.what == "sites":
                lines.append(
                    f"S{r['id']}  {r['name']}  {r['inspections']} inspections, "
                    f"{r['findings']} findings"
                )
            elif self.what == "inspections":
                lines.append(f"I{r['id']}  {r['site']}  {r['date']}  {r['source_path']}")
            else:
                x, y, z = r["center"]
                lines.append(
                    f"F{r['id']}  {r['site']}  {r['kind']:<6} {r['level']:<7} "
                    f"{r['status']:<12} {r['label']:<16} ({x:.2f}, {y:.2f}, {z:.2f}) "
                    f"I{r['first_inspection_id']}..I{r['last_inspection_id']}"
                )
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict[str, Any]:
        return {self.what: self.rows}


def run_catalog_list(
    what: str = "findings",
    *,
    site: str | None = None,
    status: str | None = None,
    kind: str | None = None,
    db: str | None = None,
) -> CatalogListResult:
    with open_catalog(db, create=False) as catalog:
        rows = list_records(catalog, what, site=site, status=status, kind=kind)
    return CatalogListResult(what, rows)


@dataclass(frozen=True)
class CatalogShowResult:
    record: dict[str, Any]

    def text(self) -> str:
        return json_text(self.record, indent=2)

    def to_json(self) -> dict[str, Any]:
        return self.record


def run_catalog_show(ident: str, *, db: str | None = None) -> CatalogShowResult:
    with open_catalog(db, create=False) as catalog:
        return CatalogShowResult(show_record(catalog, ident))


@dataclass(frozen=True)
class CatalogExportResult:
    document: dict[str, Any]
    format: str
    written: Path | None = None

    def body(self) -> str:
        if self.format == "csv":
            return export_csv(self.document)
        return json_text(self.document, indent=1)

    def text(self) -> str:
        return f"wrote {self.written}\n" if self.written is not None else self.body()

    def to_json(self) -> dict[str, Any]:
        return self.document


def run_catalog_export(
    *,
    format: str = "json",
    out: Path | None = None,
    site: str | None = None,
    status: str | None = None,
    kind: str | None = None,
    db: str | None = None,
) -> CatalogExportResult:
    """The catalog's inspections and findings as JSON or CSV; written to ``out`` (atomically)
    when given."""
    if format not in EXPORT_FORMATS:
        msg = f"--format {format!r}: give one of {', '.join(EXPORT_FORMATS)}"
        raise InputError(msg)
    with open_catalog(db, create=False) as catalog:
        doc = export_json(catalog, site=site, status=status, kind=kind)
    result = CatalogExportResult(doc, format)
    if out is None:
        return result
    atomic_write_text(out, result.body())
    return CatalogExportResult(doc, format, out)


@dataclass(frozen=True)
class CatalogVerifyResult:
    checked: int
    problems: list[BlobProblem] = field(default_factory=list)
    orphans: list[str] = field(default_factory=list)

    def text(self) -> str:
        extra = f"; {len(self.orphans)} unreferenced blobs" if self.orphans else ""
        return f"store ok: {self.checked} blobs re-hashed{extra}\n"

    def to_json(self) -> dict[str, Any]:
        return {
            "checked": self.checked,
            "problems": [p.text() for p in self.problems],
            "orphans": self.orphans,
        }


def run_catalog_verify(*, db: str | None = None) -> CatalogVerifyResult:
    """Re-hash every blob the catalog refers to. Raises CatalogIntegrityError (exit 3) naming
    the damaged blobs."""
    with open_catalog(db, create=False) as catalog:
        checked, problems, orphans = verify_store(catalog)
        root = catalog.store.root
    if problems:
        names = "; ".join(p.text() for p in problems[:3])
        more = f" and {len(problems) - 3} more" if len(problems) > 3 else ""
        msg = (
            f"store {root}: {len(problems)} of {checked} blobs damaged: {names}{more}; "
            "add the inspections that hold them again"
        )
        raise CatalogIntegrityError(msg)
    return CatalogVerifyResult(checked, problems, orphans)


@dataclass(frozen=True)
class CatalogStatusResult:
    finding_id: int
    from_status: str
    to_status: str
    version: int
    user: str

    def text(self) -> str:
        return (
            f"F{self.finding_id}: {self.from_status} -> {self.to_status} by {self.user} "
            f"(version {self.version})\n"
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "finding_id": self.finding_id,
            "from": self.from_status,
            "to": self.to_status,
            "version": self.version,
            "user": self.user,
        }


def run_catalog_status(
    finding: str,
    to: str,
    *,
    user: str,
    comment: str = "",
    expected_version: int | None = None,
    db: str | None = None,
) -> CatalogStatusResult:
    """Move a finding (``F12`` or ``12``) to status ``to``, with an audit log entry."""
    what, n = parse_id(finding)
    if what != "finding":
        msg = f"{finding!r} is not a finding; give its ID (F12)"
        raise InputError(msg)
    with open_catalog(db, create=False) as catalog:
        f, entry = set_status(
            catalog, n, to, user=user, comment=comment, expected_version=expected_version
        )
    return CatalogStatusResult(f.id, str(entry.from_status), to, f.version, user)


@dataclass(frozen=True, slots=True)
class CatalogAssetResult:
    """A merge or split of assets: the operation, the asset that holds the findings now, and
    which findings moved."""

    op: str
    target_id: int
    findings: tuple[int, ...]
    user: str

    def text(self) -> str:
        moved = ", ".join(f"F{i}" for i in self.findings) or "no findings"
        verb = "merged into" if self.op == "merge" else "split off as"
        return f"{moved} {verb} A{self.target_id} by {self.user}\n"

    def to_json(self) -> dict[str, Any]:
        return {
            "op": self.op,
            "target_id": self.target_id,
            "findings": list(self.findings),
            "user": self.user,
        }


def _ids(texts: list[str], want: str) -> list[int]:
    """``A4``/``F12`` style IDs of one kind -> numbers; InputError names the first wrong one."""
    out = []
    for text in texts:
        what, n = parse_id(text)
        if what != want:
            msg = f"{text!r} is not an {want} ID; give {'A4' if want == 'asset' else 'F12'}"
            raise InputError(msg)
        out.append(n)
    return out


def run_catalog_merge(
    target: str, sources: list[str], *, user: str, comment: str = "", db: str | None = None
) -> CatalogAssetResult:
    """Assets ``sources`` become part of ``target`` (one place on the site the association
    had split): their findings move to it, recorded with who and why."""
    (target_id,) = _ids([target], "asset")
    source_ids = _ids(sources, "asset")
    with open_catalog(db, create=False) as catalog:
        op = merge_assets(catalog, target_id, source_ids, user=user, comment=comment)
    return CatalogAssetResult("merge", op.target_id, tuple(op.details["findings"]), user)


def run_catalog_split(
    source: str, findings: list[str], *, user: str, comment: str = "", db: str | None = None
) -> CatalogAssetResult:
    """Findings of asset ``source`` move onto a new asset (two places the association had
    taken for one), recorded with who and why."""
    (source_id,) = _ids([source], "asset")
    finding_ids = _ids(findings, "finding")
    with open_catalog(db, create=False) as catalog:
        op = split_asset(catalog, source_id, finding_ids, user=user, comment=comment)
    return CatalogAssetResult("split", op.target_id, tuple(finding_ids), user)


def dumps(result: Any) -> str:
    """A result's JSON (the commands' ``--json``)."""
    return json.dumps(result.to_json(), indent=2) + "\n"
