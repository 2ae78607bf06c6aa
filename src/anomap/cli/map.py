"""``anomap map``: a recording to a refined trajectory, a dense map and its quality."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import RecordingArg, RigOpt, StageProgress, guard_output, read_settings


def map_(
    recording: RecordingArg,
    rig: RigOpt,
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            "-o",
            help="Output folder: trajectory.tum, map.ply, quality.json, config.resolved.yaml.",
        ),
    ],
    poses: Annotated[
        str,
        typer.Option(
            "--poses",
            help="lidar (LiDAR odometry), rgbd (depth camera), recording (its /tf or odometry), "
            "or auto: the LiDAR if the rig has one, else the depth camera, else the recording.",
        ),
    ] = "auto",
    truth: Annotated[
        Path | None,
        typer.Option("--truth", help="Ground-truth TUM trajectory: adds ATE and RPE to quality."),
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option(
            "--config", help="YAML with mapping settings (e.g. a config.resolved.yaml) to use."
        ),
    ] = None,
) -> None:
    """Map RECORDING: odometry, loop closures and pose-graph refinement, then a dense map from
    every scan at the refined poses. Stops with an error where the odometry is lost."""
    from anomap.config.loading import load_model
    from anomap.errors import InputError
    from anomap.mapping.config import MapJobConfig
    from anomap.mapping.run import run_mapping

    guard_output(out, inputs=[recording, rig, truth, config], folder=True)
    data, source = read_settings(config, what="mapping", default_source="anomap map")
    if poses != "auto" or "poses" not in data:
        data["poses"] = poses  # an explicit --poses wins over the file's
    job = load_model(MapJobConfig, data, source=source, error=InputError)
    stages = StageProgress()
    try:
        result = run_mapping(recording, rig, out, config=job, truth_path=truth, progress=stages)
    finally:
        stages.close()
    run = result.quality["run"]
    typer.echo(
        f"{result.out_dir}: {len(result.trajectory)} poses ({run['poses']}), "
        f"{result.map_points} map points, {run['refinement'].get('loop_closures', 0)} loop "
        f"closures; {result.recording_duration_s:.1f} s of recording in {result.seconds:.1f} s "
        f"(real-time factor {result.real_time_factor:.2f})"
    )
    thickness = result.quality["map"]["surface_thickness"].get("mean_m")
    if thickness is not None:
        typer.echo(f"  surface thickness {100 * thickness:.2f} cm (mean, largest planes)")
    trajectory = result.quality.get("trajectory")
    if trajectory is not None:
        ate = trajectory["ate"]["ate_m"]
        rpe = trajectory["rpe"]["translation_m"]["rmse"]
        typer.echo(f"  ATE {100 * ate:.2f} cm (RMSE, SE(3)-aligned), RPE {100 * rpe:.2f} cm / m")
