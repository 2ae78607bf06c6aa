"""``anomap align``: where inspection B lies in inspection A's map frame.

1. read map A (the target) and map B (the source)
2. align B onto A (mapping.align: DBSCAN, FPFH + RANSAC, point-to-plane ICP)
3. write T_A_B as a text matrix and B moved into A's frame, where asked
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from anomap.errors import InputError
from anomap.io.atomic import atomic_write_text
from anomap.io.pointcloud import format_for_path, read_point_cloud, write_point_cloud
from anomap.mapping.align import AlignConfig, Alignment, align_clouds

__all__ = ["AlignResult", "run_align"]


@dataclass(frozen=True)
class AlignResult:
    """What ``anomap align`` found: the alignment of B onto A and the settings it ran with."""

    map_a: Path
    map_b: Path
    alignment: Alignment
    config: AlignConfig

    def text(self) -> str:
        """The command's printed text: T_A_B, rotation, translation, fitness, RMSE."""
        r = self.alignment
        with np.printoptions(precision=6, suppress=True):
            matrix = f"T_A_B (p_A = T_A_B @ p_B):\n{r.T_target_source}"
        return (
            f"{matrix}\n"
            f"rotation {r.rotation_deg:.3f} deg, translation {r.translation_m:.4f} m\n"
            f"fitness {r.fitness:.3f} (agreement {r.agreement:.3f}), "
            f"inlier RMSE {r.inlier_rmse_m:.4f} m over {r.correspondences} pairs, "
            f"voxel {r.voxel_size_m:.3g} m\n"
        )

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` output: the maps, T_A_B, the alignment's numbers and the settings."""
        return {
            "map_a": str(self.map_a),
            "map_b": str(self.map_b),
            "T_A_B": self.alignment.T_target_source.tolist(),
            **self.alignment.to_json(),
            "config": self.config.model_dump(mode="json"),
        }


def run_align(
    map_a: Path,
    map_b: Path,
    *,
    out: Path | None = None,
    write_aligned: Path | None = None,
    voxel_m: float | None = None,
) -> AlignResult:
    """Align map B onto map A; write T_A_B to ``out`` and B in A's frame to ``write_aligned``.

    Raises InputError for a non-positive voxel or an unknown output extension (before any
    work) and when the maps do not overlap enough to be trusted.
    """
    if voxel_m is not None and voxel_m <= 0:
        msg = f"--voxel must be > 0 metres, got {voxel_m}"
        raise InputError(msg)
    if write_aligned is not None:
        format_for_path(write_aligned)  # an unknown extension fails before the work
    config = AlignConfig(voxel_size_m=voxel_m)
    # 1. read the maps
    target = read_point_cloud(map_a)
    source = read_point_cloud(map_b)
    # 2. align B onto A
    alignment = align_clouds(source, target, config=config)
    T = alignment.T_target_source
    # 3. write what was asked for
    if out is not None:
        rows = "\n".join(" ".join(f"{v:.12g}" for v in row) for row in T)
        atomic_write_text(out, f"# T_A_B: p_A = T_A_B @ p_B (A: {map_a}, B: {map_b})\n{rows}\n")
    if write_aligned is not None:
        write_point_cloud(write_aligned, source.transformed(T))
    return AlignResult(map_a=map_a, map_b=map_b, alignment=alignment, config=config)
