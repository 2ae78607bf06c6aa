"""``anomap change dataset``: simulate the STF-Inspector protocol into a dataset folder."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import finite_float, guard_output, progress_bar

#: The options' help, by option name.
_HELP = {
    "--train": "Training samples (STF-Inspector: 58).",
    "--test": "Test samples (STF-Inspector: 69).",
    "--baselines": "Fault-free baseline inspections ('normal i').",
    "--seed": "The site (every inspection is of one plenum).",
    "--scale": "Image resolution factor in (0, 1]; 1 = the seed's sensor sizes.",
    "--format": "ros2-sqlite3 (default), ros1, ros2-mcap, folder.",
    "--angles": "Capture angles of the rotation platform (default 8).",
    "--dwell": "Seconds stopped at each angle (default 2).",
    "--workers": "Processes, one core each.",
}


def _opt(*names: str, number: bool = False) -> Any:
    return typer.Option(*names, help=_HELP[names[0]], parser=finite_float if number else None)


def dataset(
    out: Annotated[Path, typer.Argument(help="Dataset folder (resumed if it exists).")],
    train: Annotated[int, _opt("--train")] = 58,
    test: Annotated[int, _opt("--test")] = 69,
    baselines: Annotated[int, _opt("--baselines")] = 3,
    seed: Annotated[int, _opt("--seed")] = 0,
    scale: Annotated[float, _opt("--scale", number=True)] = 1.0,
    fmt: Annotated[str, _opt("--format")] = "ros2-sqlite3",
    angles: Annotated[int | None, _opt("--angles")] = None,
    dwell: Annotated[float | None, _opt("--dwell", number=True)] = None,
    workers: Annotated[int, _opt("--workers")] = 2,
) -> None:
    """Simulate the STF-Inspector protocol into OUT: baselines/, samples/ (classes 00/10/01/11) and,
    once all are complete, OUT/dataset.yaml. Rerun to resume an interrupted run."""
    from anomap.jobs.change import run_change_dataset

    guard_output(out, inputs=[], folder=True, what="dataset folder", resumable=True)
    with progress_bar("simulating inspections") as progress:
        result = run_change_dataset(
            out, n_train=train, n_test=test, n_baselines=baselines, seed=seed, scale=scale,
            format=fmt, angles=angles, dwell_s=dwell, workers=workers, progress=progress,
        )  # fmt: skip
    sys.stdout.write(result.text())
