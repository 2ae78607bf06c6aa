"""``anomap align``: where inspection B lies in inspection A's map frame."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float, guard_output
from anomap.io.jsonfile import json_text


def align(
    map_a: Annotated[
        Path, typer.Argument(help="Reference map A (the target): .ply .pcd .las .laz .e57.")
    ],
    map_b: Annotated[Path, typer.Argument(help="Map B to align onto A (the source).")],
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Write T_A_B (4x4, p_A = T_A_B @ p_B) as a text matrix."),
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the result (and the settings) as JSON.")
    ] = False,
    voxel: Annotated[
        float | None,
        typer.Option(
            "--voxel",
            help="Coarse voxel in metres (default: from the maps' size).",
            parser=finite_float,
        ),
    ] = None,
    write_aligned: Annotated[
        Path | None,
        typer.Option("--write-aligned", help="Write B moved into A's frame (any cloud format)."),
    ] = None,
) -> None:
    """Align map B onto map A (DBSCAN, FPFH + RANSAC, point-to-plane ICP) and print T_A_B,
    its fitness and inlier RMSE. Exits 2 when the maps do not overlap enough to be trusted."""
    from anomap.jobs.align import run_align

    guard_output(out, inputs=[map_a, map_b, write_aligned], folder=False, what="transform")
    guard_output(write_aligned, inputs=[map_a, map_b, out], folder=False, what="aligned map")
    result = run_align(map_a, map_b, out=out, write_aligned=write_aligned, voxel_m=voxel)
    sys.stdout.write(json_text(result.to_json()) if as_json else result.text())
