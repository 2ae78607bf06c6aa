"""``anomap map``: a recording to a refined trajectory, a dense map and its quality."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import RecordingArg, RigOpt, StageProgress, guard_output, read_settings
from anomap.jobs.map import config_from_options, run_mapping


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
    guard_output(out, inputs=[recording, rig, truth, config], folder=True)
    data, source = read_settings(config, what="mapping", default_source="anomap map")
    job = config_from_options(data, source=source, poses=poses)
    stages = StageProgress()
    try:
        result = run_mapping(recording, rig, out, config=job, truth_path=truth, progress=stages)
    finally:
        stages.close()
    typer.echo(result.text())
