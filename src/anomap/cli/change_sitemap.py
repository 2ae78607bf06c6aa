"""``anomap change sitemap``: the C2C and M3C2 change map of two aligned point clouds."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import finite_float, guard_output

#: The options' help, by option name.
_HELP = {
    "--out": "Change map PLY to write.",
    "--normal-scales": "M3C2 normal scale(s) D, diameters in m, comma-separated.",
    "--projection-scale": "M3C2 projection scale d (cylinder diameter), m.",
    "--max-depth": "M3C2 cylinder half length, m.",
    "--registration-error": "Alignment error added to the level of detection, m.",
    "--core-spacing": "Core point spacing, m (0: every compared point).",
}


def _opt(*names: str, number: bool = False) -> Any:
    return typer.Option(*names, help=_HELP[names[0]], parser=finite_float if number else None)


def sitemap(
    reference: Annotated[Path, typer.Argument(help="Baseline point cloud (PLY, PCD, LAS, E57).")],
    compared: Annotated[Path, typer.Argument(help="New point cloud, aligned to the baseline.")],
    out: Annotated[Path, _opt("--out", "-o")],
    normal_scales: Annotated[str, _opt("--normal-scales")] = "0.1,0.2,0.4",
    projection_scale: Annotated[float, _opt("--projection-scale", number=True)] = 0.1,
    max_depth: Annotated[float, _opt("--max-depth", number=True)] = 0.25,
    registration_error: Annotated[float, _opt("--registration-error", number=True)] = 0.0,
    core_spacing: Annotated[float, _opt("--core-spacing", number=True)] = 0.0,
) -> None:
    """Write the C2C and M3C2 change map of COMPARED against REFERENCE (fields c2c_m, m3c2_m,
    m3c2_lod_m, significant), for CloudCompare or the report."""
    from anomap.jobs.change import run_change_sitemap

    guard_output(out, inputs=[reference, compared], folder=False, what="change map")
    result = run_change_sitemap(
        reference, compared, out, normal_scales=normal_scales, projection_scale_m=projection_scale,
        max_depth_m=max_depth, registration_error_m=registration_error, core_spacing_m=core_spacing,
    )  # fmt: skip
    sys.stdout.write(result.text())
