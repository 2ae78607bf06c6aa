"""``anomap change``: object-centric change detection against baselines (STF-Inspector); the
study commands (features, train, eval) on a dataset. ``change dataset`` and ``change sitemap``
are in cli/change_dataset.py and cli/change_sitemap.py (registered in cli/main.py)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import StageProgress, guard_output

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


for _name, _job, _doc in (
    ("features", "run_change_features", "Compute (or reuse) the features of every sample of "
     "DATASET against its baselines."),
    ("train", "run_change_train", "Train the MLP of each feature set on the train split of "
     "DATASET (models/)."),
    ("eval", "run_change_eval", "Train on the train split, score the test split and print the "
     "seed's Tables 5-8\n    (also written to eval.json)."),
):  # fmt: skip
    app.command(_name)(_study(_job, _doc))
