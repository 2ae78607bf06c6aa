"""``anomap train``: models anomap trains itself (``train cracks``: the crack U-Net)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import guard_output, progress_bar, read_settings

app = typer.Typer(help="Train anomap's own models (PyTorch on the CPU).", no_args_is_help=True)


@app.command("cracks")
def cracks(
    data: Annotated[
        Path, typer.Argument(help="CrackForest-style folder: image/NNN.jpg and seg/NNN.seg.")
    ],
    out: Annotated[
        Path,
        typer.Option("--out", "-o", help="Folder: cracks-unet.onnx, .yaml, .train.json."),
    ],
    config: Annotated[
        Path | None, typer.Option("--config", help="YAML of training settings.")
    ] = None,
    steps: Annotated[int | None, typer.Option("--steps", help="Optimiser steps.")] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="Random seed.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Train the crack segmenter (a small U-Net) on images 001-030, select it and its threshold
    on 031-059 (F1 at 2 px), export it to ONNX; use it with `anomap inspect --model
    OUT/cracks-unet.yaml` (anomap ships one: `--detect cracks`)."""
    import json
    import sys

    from anomap.config.loading import load_model
    from anomap.detect.learned.config import TrainCracksConfig
    from anomap.errors import InputError

    try:
        from anomap.jobs.train import run_train_cracks
    except ModuleNotFoundError as err:
        msg = f"anomap train needs PyTorch ({err.name} is missing): pip install 'anomap[train]'"
        raise InputError(msg) from err
    guard_output(out, inputs=[data, config], folder=True)
    settings, source = read_settings(config, what="training", default_source="anomap train")
    settings.update({k: v for k, v in (("steps", steps), ("seed", seed)) if v is not None})
    cfg = load_model(TrainCracksConfig, settings, source=source, error=InputError)
    command = " ".join(["anomap", *sys.argv[1:]]) if sys.argv[1:2] == ["train"] else "anomap train"
    with progress_bar("training the crack U-Net", delay_s=0.0) as bar:

        def progress(step: int, total: int, message: str) -> None:
            bar(step, total)
            if message:
                typer.echo(message, err=True)

        result = run_train_cracks(data, out, config=cfg, command=command, progress=progress)
    typer.echo(json.dumps(result.to_json(), indent=1) if as_json else result.text())
