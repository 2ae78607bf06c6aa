"""``anomap change``: object-centric change detection against baselines (STF-Inspector)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import StageProgress, finite_float, guard_output, progress_bar

app = typer.Typer(
    help="Change detection against baseline inspections (STF-Inspector): features, "
    "the MLP, the seed's evaluation tables.",
    no_args_is_help=True,
)

DatasetArg = Annotated[
    Path, typer.Argument(help="dataset.yaml: baselines and samples with labels (docs/change.md).")
]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out",
        "-o",
        help="Working folder: features/ (cached per sample), models/, eval.json. "
        "Default: change_out beside DATASET.",
    ),
]
ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="YAML of change settings (ChangeConfig).")
]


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
    "--out": "Change map PLY to write.",
    "--normal-scales": "M3C2 normal scale(s) D, diameters in m, comma-separated.",
    "--projection-scale": "M3C2 projection scale d (cylinder diameter), m.",
    "--max-depth": "M3C2 cylinder half length, m.",
    "--registration-error": "Alignment error added to the level of detection, m.",
    "--core-spacing": "Core point spacing, m (0: every compared point).",
}


def _opt(*names: str, number: bool = False) -> Any:
    return typer.Option(*names, help=_HELP[names[0]], parser=finite_float if number else None)


def _study(job: str, doc: str) -> Callable[..., None]:
    """A command that runs ``anomap.jobs.change.<job>`` on DATASET in its working folder."""

    def command(dataset: DatasetArg, out: OutOpt = None, config: ConfigOpt = None) -> None:
        from anomap.jobs import change

        work = out or (dataset.parent / "change_out")
        # a cache of features and models, kept between runs: an interrupted run goes on
        guard_output(
            work, inputs=[dataset, config], folder=True, what="working folder", resumable=True
        )
        stages = StageProgress()
        try:
            result = getattr(change, job)(dataset, work, config, progress=stages)
        finally:
            stages.close()
        sys.stdout.write(result.text())

    command.__doc__ = doc
    return command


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


for _name, _job, _doc in (
    ("features", "run_change_features", "Compute (or reuse) the features of every sample of "
     "DATASET against its baselines."),
    ("train", "run_change_train", "Train the MLP of each feature set on the train split of "
     "DATASET (models/)."),
    ("eval", "run_change_eval", "Train on the train split, score the test split and print the "
     "seed's Tables 5-8\n    (also written to eval.json)."),
):  # fmt: skip
    app.command(_name)(_study(_job, _doc))
app.command("dataset")(dataset)
app.command("sitemap")(sitemap)
