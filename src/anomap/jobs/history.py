"""``anomap history``: a site's objects and findings through many inspections
(docs/change-in-inspect.md).

1. read each ``anomap inspect`` output folder (inspection.json, findings.json, changes.json)
2. order them by recording start and follow each object and finding (change.history)
3. render history.html; write history.json and history.html, where asked

    result = run_history([out1, out2, out3], out=Path("history.html"))
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from anomap.change.history import (
    History,
    Inspection,
    build_history,
    history_json,
    history_page,
    history_rows,
    sparkline,
)
from anomap.errors import InputError
from anomap.inputs import first_repeat
from anomap.io.atomic import atomic_write_text
from anomap.io.jsonfile import json_text
from anomap.io.manifest import read_manifest
from anomap.report.templating import render

__all__ = [
    "HistoryResult",
    "history_html",
    "load_inspection",
    "run_history",
    "site_history",
    "sparkline_svg",
    "write_history",
]


@dataclass(frozen=True)
class HistoryResult:
    """A site's history and the files written (history.json, history.html)."""

    history: History
    all_tracks: bool = False
    written: list[Path] = field(default_factory=list)

    def text(self) -> str:
        """The command's printed text: the table of trends, then a line per file written."""
        import io

        from rich.console import Console
        from rich.markup import escape
        from rich.table import Table

        table = Table(title=f"site history: {len(self.history.inspections)} inspections")
        table.add_column("object")
        table.add_column("measure")
        for k, ins in enumerate(self.history.inspections):
            table.add_column(f"{k + 1} {ins.out_dir.name}")
        for row in history_rows(self.history, all_tracks=self.all_tracks):
            table.add_row(*(escape(c) for c in row))
        buffer = io.StringIO()
        Console(file=buffer, width=200).print(table)
        return buffer.getvalue() + "".join(f"wrote {p}\n" for p in self.written)

    def to_json(self) -> dict[str, Any]:
        """history.json's content."""
        return history_json(self.history)


def history_paths(out: Path) -> tuple[Path, Path]:
    """(history.html, history.json) of ``--out``: the .html file given, or inside the folder."""
    html_path = out if out.suffix == ".html" else out / "history.html"
    return html_path, html_path.with_suffix(".json")


def run_history(
    inspections: Sequence[Path | str],
    *,
    out: Path | None = None,
    tolerance_m: float = 0.25,
    all_tracks: bool = False,
) -> HistoryResult:
    """The history of the inspection folders ``inspections``; with ``out`` (an .html file or a
    folder) history.html and history.json beside it written. Raises InputError for a
    non-positive tolerance."""
    if tolerance_m <= 0:
        msg = f"--tolerance-m must be > 0 metres, got {tolerance_m}"
        raise InputError(msg)
    # 1-2. read the folders, follow the objects and findings
    history = site_history(inspections, tolerance_m=tolerance_m)
    # 3. write the history
    written: list[Path] = []
    if out is not None:
        html_path, json_path = history_paths(out)
        written = write_history(
            history, json_path=json_path, html_path=html_path, all_tracks=all_tracks
        )
    return HistoryResult(history, all_tracks=all_tracks, written=written)


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as err:
        msg = f"{path} is not a readable {what} ({err}); re-run that inspection"
        raise InputError(msg) from err


def load_inspection(out_dir: Path | str) -> Inspection:
    """An ``anomap inspect`` output folder (its inspection.json, findings.json and, when
    present, changes.json). Raises InputError naming what is missing."""
    folder = Path(out_dir)
    manifest = read_manifest(folder, option="")
    findings_path = folder / "findings.json"
    if not findings_path.is_file():
        msg = f"{folder} has no findings.json; give complete `anomap inspect` output folders"
        raise InputError(msg)
    findings = _read_json(findings_path, "findings.json").get("findings", [])
    changes_path = folder / "changes.json"
    objects: list[dict[str, Any]] = []
    if changes_path.is_file():
        objects = list(_read_json(changes_path, "changes.json").get("objects", []))
    return Inspection(
        out_dir=folder,
        start_ns=int(manifest.get("recording_start_ns", 0)),
        ran_utc=str(manifest.get("ran_utc", "")),
        recording=str(manifest["recording"]),
        findings=tuple(findings),
        objects=tuple(objects),
        compared=changes_path.is_file(),
    )


def site_history(out_dirs: Sequence[Path | str], *, tolerance_m: float = 0.25) -> History:
    """The history of the inspections ``out_dirs`` (:mod:`anomap.change.history`), ordered by
    recording start. tolerance_m: how far a map finding may lie from its place's last position."""
    if not out_dirs:
        msg = "history needs at least one `anomap inspect` output folder"
        raise InputError(msg)
    repeat = first_repeat(out_dirs)
    if repeat is not None:
        # it would show as two inspections at the same time, every trend with a flat step
        i, j = repeat
        msg = (
            f"{out_dirs[j]} is given twice (inspections {i + 1} and {j + 1}, the same folder); "
            "give each inspection once"
        )
        raise InputError(msg)
    return build_history([load_inspection(d) for d in out_dirs], tolerance_m=tolerance_m)


def sparkline_svg(values: Sequence[float], *, width: int = 120, height: int = 28) -> str:
    """An inline SVG polyline of ``values`` (NaN: a gap), scaled to its own range; "" when no
    value is finite."""
    spark = sparkline(values, width=width, height=height)
    return "" if spark is None else render("partials/sparkline.svg.j2", spark=spark).rstrip("\n")


def history_html(history: History, *, all_tracks: bool = False) -> str:
    """A small self-contained page (templates/history.html.j2): the inspections, then each
    track's values per inspection with an inline SVG sparkline per measure."""
    return render("history.html.j2", **history_page(history, all_tracks=all_tracks))


def write_history(
    history: History,
    *,
    json_path: Path | None = None,
    html_path: Path | None = None,
    all_tracks: bool = False,
) -> list[Path]:
    """Write history.json and/or history.html atomically; returns what was written."""
    written = []
    if json_path is not None:
        text = json_text(history_json(history), indent=1)
        written.append(atomic_write_text(json_path, text))
    if html_path is not None:
        written.append(atomic_write_text(html_path, history_html(history, all_tracks=all_tracks)))
    return written
