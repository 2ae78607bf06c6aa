"""``anomap keyframes``: the images of one camera worth labelling, as PNG files named by stamp."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import RecordingArg, RigOpt, finite_float, guard_output, progress_bar


def keyframes(
    recording: RecordingArg,
    rig: RigOpt,
    trajectory: Annotated[
        Path,
        typer.Option(
            "--trajectory",
            help="The rig's base in the map (TUM), e.g. trajectory.tum of anomap map/inspect.",
        ),
    ],
    out: Annotated[
        Path,
        typer.Option("--out", "-o", help="Folder: <stamp_ns>.png, keyframes.tum, keyframes.yaml."),
    ],
    camera: Annotated[
        str | None,
        typer.Option("--camera", help="Rig camera (default: the first rgb, else thermal)."),
    ] = None,
    min_translation_m: Annotated[
        float,
        typer.Option(
            "--min-translation-m", help="A keyframe per this much motion.", parser=finite_float
        ),
    ] = 1.0,
    min_rotation_deg: Annotated[
        float,
        typer.Option(
            "--min-rotation-deg", help="... or per this much turning.", parser=finite_float
        ),
    ] = 30.0,
    max_rotation_rate_deg_s: Annotated[
        float | None,
        typer.Option(
            "--max-rotation-rate-deg-s",
            help="Skip frames turning faster (motion blur); 0: no limit.",
            parser=finite_float,
        ),
    ] = 5.0,
) -> None:
    """Select keyframes (Charron et al. Sec. 3.2.1: motion since the last one, rotation-rate limit;
    defaults: the seed authors' example) and write them to label, e.g. with SAM; bring the
    masks back with `anomap inspect --masks OUT_MASKS`."""
    from anomap.config.loading import load_model
    from anomap.errors import InputError
    from anomap.jobs.keyframes import export_keyframes
    from anomap.labeling.config import KeyframeConfig

    guard_output(out, inputs=[recording, rig, trajectory], folder=True)
    rate = max_rotation_rate_deg_s or None  # 0: no limit
    cfg = load_model(
        KeyframeConfig,
        {
            "enabled": True,
            "min_translation_m": min_translation_m,
            "min_rotation_deg": min_rotation_deg,
            "max_rotation_rate_deg_s": rate,
        },
        source="anomap keyframes",
        error=InputError,
    )
    with progress_bar("reading the camera's images") as progress:
        result = export_keyframes(
            recording, rig, trajectory, out, camera=camera, config=cfg, progress=progress
        )
    typer.echo(result.text())
