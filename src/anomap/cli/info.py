"""``anomap info``: what a recording (or a point-cloud file) holds, and how a rig resolves on it."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import print_warning, progress_bar
from anomap.io.jsonfile import json_text


def info(
    recording: Annotated[
        Path,
        typer.Argument(
            help="Bag (.bag, ROS 2 folder, .mcap, .db3), "
            "anomap folder recording, or point-cloud file."
        ),
    ],
    rig: Annotated[
        Path | None,
        typer.Option("--rig", help="Rig file: check its sensors against the recording."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """List every topic with its type, count, rate and sensor-time range; with --rig, which
    sensors were found, their intrinsics and extrinsics, and what is missing."""
    from anomap.errors import RigError
    from anomap.jobs.info import describe_path

    with progress_bar("scanning") as progress:
        report = describe_path(recording, rig_path=rig, progress=progress)
    if as_json:
        sys.stdout.write(json_text(report.to_json()))
    else:
        _print_report(report)
    errors = report.errors()
    if errors:
        # the report above shows everything; the one line says what stops the run
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise RigError(errors[0] + more)
    if report.damaged:
        print_warning(report.damage_line())


def _print_report(report: Any) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(highlight=False)
    if not console.is_terminal:
        # piped into a file or a pager: keep every cell whole rather than fit 80 columns
        console = Console(highlight=False, width=240)
    data = report.to_json()
    if data["kind"] == "point_cloud":
        console.print(f"[bold]{data['path']}[/]  point cloud, {data['points']} points")
        table = Table("field", "dtype", "shape", "min", "max")
        for f in data["fields"]:
            table.add_row(
                f["name"], f["dtype"], str(f["shape"]), f"{f['min']:.6g}", f"{f['max']:.6g}"
            )
        console.print(table)
        return
    size_mb = data["size_bytes"] / 1e6
    console.print(
        f"[bold]{data['path']}[/]  {data['format']}, {size_mb:.1f} MB, "
        f"{data['message_count']} messages, {data['duration_s']:.2f} s"
    )
    table = Table("topic", "type", "count", "rate Hz", "start (s)", "end (s)", "stamps")
    for t in data["topics"]:
        count = str(t["count"])
        if t["count"] != t["index_count"]:
            count += f" of {t['index_count']}"
        table.add_row(
            t["name"],
            t["msgtype"],
            count,
            f"{t['rate_hz']:.2f}",
            f"{t['first_stamp_s']:.3f}",
            f"{t['last_stamp_s']:.3f}",
            "header" if t["stamps_from_header"] else "log",
        )
    console.print(table)
    rig = data.get("rig")
    if rig:
        console.print(f"[bold]rig[/]  base frame {rig['base_frame']}")
        table = Table(
            "sensor", "kind", "topic", "count", "frame", "intrinsics", "extrinsics (to base)"
        )
        for s in rig["sensors"]:
            table.add_row(
                s["name"],
                s["kind"],
                s["topic"] if s["found"] else f"[red]{s['topic']} (absent)[/]",
                str(s["count"]),
                s["frame_id"] or "-",
                s["intrinsics_text"] or "-",
                s["extrinsics_text"] or "-",
            )
        console.print(table)
        for p in rig["problems"]:
            style = "red" if p["severity"] == "error" else "yellow"
            console.print(f"[{style}]{p['severity']}[/]: {p['message']}")
    # a damaged recording is said once, by the warning after the report


__all__ = ["info"]
