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
    import numpy as np

    from anomap.errors import InputError
    from anomap.io.atomic import atomic_write_text
    from anomap.io.pointcloud import format_for_path, read_point_cloud, write_point_cloud
    from anomap.mapping.align import AlignConfig, align_clouds

    if voxel is not None and voxel <= 0:
        msg = f"--voxel must be > 0 metres, got {voxel}"
        raise InputError(msg)
    guard_output(out, inputs=[map_a, map_b, write_aligned], folder=False, what="transform")
    guard_output(write_aligned, inputs=[map_a, map_b, out], folder=False, what="aligned map")
    if write_aligned is not None:
        format_for_path(write_aligned)  # an unknown extension fails before the work
    config = AlignConfig(voxel_size_m=voxel)
    target = read_point_cloud(map_a)
    source = read_point_cloud(map_b)
    result = align_clouds(source, target, config=config)
    T = result.T_target_source
    if out is not None:
        rows = "\n".join(" ".join(f"{v:.12g}" for v in row) for row in T)
        atomic_write_text(out, f"# T_A_B: p_A = T_A_B @ p_B (A: {map_a}, B: {map_b})\n{rows}\n")
    if write_aligned is not None:
        write_point_cloud(write_aligned, source.transformed(T))
    if as_json:
        data = {
            "map_a": str(map_a),
            "map_b": str(map_b),
            "T_A_B": T.tolist(),
            **result.to_json(),
            "config": config.model_dump(mode="json"),
        }
        sys.stdout.write(json_text(data))
        return
    with np.printoptions(precision=6, suppress=True):
        typer.echo(f"T_A_B (p_A = T_A_B @ p_B):\n{T}")
    typer.echo(
        f"rotation {result.rotation_deg:.3f} deg, translation {result.translation_m:.4f} m\n"
        f"fitness {result.fitness:.3f} (agreement {result.agreement:.3f}), "
        f"inlier RMSE {result.inlier_rmse_m:.4f} m over {result.correspondences} pairs, "
        f"voxel {result.voxel_size_m:.3g} m"
    )
