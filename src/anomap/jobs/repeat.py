"""``anomap repeat``: how repeatable the findings of repeated runs of one route are (TA-Mapping
Sec. 5.4).

1. read each run's findings.json
2. associate the runs' findings by their centers; spread per finding (fusion.repeat)
3. write the report as JSON, where asked
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anomap.core.findings import Finding
from anomap.errors import InputError
from anomap.fusion.config import RepeatConfig
from anomap.fusion.repeat import RepeatReport, format_repeat_table, repeatability
from anomap.io.findings import read_findings
from anomap.io.jsonfile import write_json

__all__ = ["RepeatResult", "run_repeat"]


@dataclass(frozen=True)
class RepeatResult:
    """The repeatability report of the runs (fusion.repeat.RepeatReport)."""

    report: RepeatReport

    def text(self) -> str:
        """The command's printed table."""
        return format_repeat_table(self.report)

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` output (and what ``--out`` holds)."""
        return self.report.to_json()


def run_repeat(
    inspections: Sequence[Path], *, radius_m: float | None = None, out: Path | None = None
) -> RepeatResult:
    """The repeatability of the findings of ``inspections`` (output folders with
    findings.json, or the files), findings of different runs within ``radius_m`` (default
    RepeatConfig's) being one place; the report written as JSON to ``out`` where given.

    Raises InputError for fewer than two runs or a non-positive radius (before any work).
    """
    if len(inspections) < 2:
        msg = "give at least two runs of the route (output folders with findings.json)"
        raise InputError(msg)
    if radius_m is not None and radius_m <= 0:
        msg = f"--radius-m must be > 0 metres, got {radius_m}"
        raise InputError(msg)
    config = RepeatConfig() if radius_m is None else RepeatConfig(association_radius_m=radius_m)
    # 1. read the runs' findings
    docs = [read_findings(p) for p in inspections]
    runs = [[Finding.from_json(d) for d in doc.findings] for doc in docs]
    # 2. associate and measure the spread
    report = repeatability(
        runs, names=[str(p) for p in inspections], radius_m=config.association_radius_m
    )
    # 3. write the report
    result = RepeatResult(report)
    if out is not None:
        write_json(out, result.to_json())
    return result
