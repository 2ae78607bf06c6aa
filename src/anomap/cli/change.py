"""``anomap change``: object-centric change detection against baselines (STF-Inspector)."""

from __future__ import annotations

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


def _setup(dataset: Path, out: Path | None, config: Path | None) -> tuple[Any, Path, Any]:
    from anomap.change.study.dataset import load_dataset
    from anomap.change.study.evaluate import load_change_config

    work = out or (dataset.parent / "change_out")
    # a cache of features and models, kept between runs: an interrupted run goes on
    guard_output(work, inputs=[dataset, config], folder=True, what="working folder", resumable=True)
    ds = load_dataset(dataset)
    cfg = load_change_config(config)
    return ds, work, cfg


def features(dataset: DatasetArg, out: OutOpt = None, config: ConfigOpt = None) -> None:
    """Compute (or reuse) the features of every sample of DATASET against its baselines."""
    from anomap.change.extract import dataset_features

    ds, work, cfg = _setup(dataset, out, config)
    stages = StageProgress()
    try:
        result = dataset_features(ds, work, cfg, progress=stages)
    finally:
        stages.close()
    typer.echo(f"features of {len(result)} samples in {work / 'features'}")


def train(dataset: DatasetArg, out: OutOpt = None, config: ConfigOpt = None) -> None:
    """Train the MLP of each feature set on the train split of DATASET (models/)."""
    from anomap.change.study.evaluate import train_dataset_models

    ds, work, cfg = _setup(dataset, out, config)
    stages = StageProgress()
    try:
        paths = train_dataset_models(ds, work, cfg, progress=stages)
    finally:
        stages.close()
    typer.echo(f"trained {len(paths)} models on {len(ds.split('train'))} samples:")
    for name, path in paths.items():
        typer.echo(f"  {name}: {path}")


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.2f}%"


def _print_tables(report: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    t5 = Table(title="Table 5: detection (test split)")
    for col in ("fault", "method", "precision", "recall", "F1"):
        t5.add_column(col)
    for fault in ("deformation", "leakage"):
        for method in ("stf", "anomap", "seed"):
            row = (report["table5"].get(method) or {}).get(fault)
            if row:
                t5.add_row(
                    fault, method, _pct(row["precision"]), _pct(row["recall"]), _pct(row["f1"])
                )
    console.print(t5)

    def rates_table(title: str, rows: dict[str, Any]) -> Table:
        t = Table(title=title)
        for col in ("method", "TP", "FP", "TN", "FN"):
            t.add_column(col)
        for method, r in rows.items():
            if method == "seed" or not r:
                continue
            t.add_row(method, _pct(r["tp"]), _pct(r["fp"]), _pct(r["tn"]), _pct(r["fn"]))
        for method, r in rows.get("seed", {}).items():
            if "tp" in r:
                t.add_row(
                    f"seed {method}", _pct(r["tp"]), _pct(r["fp"]), _pct(r["tn"]), _pct(r["fn"])
                )
        return t

    console.print(rates_table("Table 6: deformation, percentile vs Hausdorff", report["table6"]))
    console.print(rates_table("Table 7: leakage, relative vs absolute thermal", report["table7"]))
    for fault in ("deformation", "leakage"):
        rows = dict(report["table8"][fault])
        rows["seed"] = report["table8"]["seed"][fault]
        console.print(rates_table(f"Table 8: {fault}, without T&RH", rows))


def eval_(dataset: DatasetArg, out: OutOpt = None, config: ConfigOpt = None) -> None:
    """Train on the train split, score the test split and print the seed's Tables 5-8
    (also written to eval.json)."""
    from anomap.change.study.evaluate import evaluate_dataset

    ds, work, cfg = _setup(dataset, out, config)
    stages = StageProgress()
    try:
        report = evaluate_dataset(ds, work, cfg, progress=stages)
    finally:
        stages.close()
    _print_tables(report)
    typer.echo(f"wrote {work / 'eval.json'}")


def dataset(
    out: Annotated[Path, typer.Argument(help="Dataset folder (resumed if it exists).")],
    train: Annotated[
        int, typer.Option("--train", help="Training samples (STF-Inspector: 58).")
    ] = 58,
    test: Annotated[int, typer.Option("--test", help="Test samples (STF-Inspector: 69).")] = 69,
    baselines: Annotated[
        int, typer.Option("--baselines", help="Fault-free baseline inspections ('normal i').")
    ] = 3,
    seed: Annotated[int, typer.Option(help="The site (every inspection is of one plenum).")] = 0,
    scale: Annotated[
        float,
        typer.Option(
            help="Image resolution factor in (0, 1]; 1 = the seed's sensor sizes.",
            parser=finite_float,
        ),
    ] = 1.0,
    fmt: Annotated[
        str, typer.Option("--format", help="ros2-sqlite3 (default), ros1, ros2-mcap, folder.")
    ] = "ros2-sqlite3",
    angles: Annotated[
        int | None, typer.Option(help="Capture angles of the rotation platform (default 8).")
    ] = None,
    dwell: Annotated[
        float | None,
        typer.Option(help="Seconds stopped at each angle (default 2).", parser=finite_float),
    ] = None,
    workers: Annotated[int, typer.Option(help="Processes, one core each.")] = 2,
) -> None:
    """Simulate the STF-Inspector protocol into OUT: baselines/, samples/ (classes 00/10/01/11) and,
    once all are complete, OUT/dataset.yaml. Rerun to resume an interrupted run."""
    from anomap.change.study.simdata import make_change_dataset

    guard_output(out, inputs=[], folder=True, what="dataset folder", resumable=True)
    platform: dict[str, float | int] = {}
    if angles is not None:
        platform["captures_per_point"] = angles
    if dwell is not None:
        platform["dwell_s"] = dwell
    with progress_bar("simulating inspections") as progress:
        result = make_change_dataset(
            out,
            n_train=train,
            n_test=test,
            n_baselines=baselines,
            seed=seed,
            scale=scale,
            format=fmt,
            platform=platform or None,
            workers=workers,
            progress=progress,
        )
    for line in result.lines():
        typer.echo(line)


def sitemap(
    reference: Annotated[Path, typer.Argument(help="Baseline point cloud (PLY, PCD, LAS, E57).")],
    compared: Annotated[Path, typer.Argument(help="New point cloud, aligned to the baseline.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Change map PLY to write.")],
    normal_scales: Annotated[
        str, typer.Option(help="M3C2 normal scale(s) D, diameters in m, comma-separated.")
    ] = "0.1,0.2,0.4",
    projection_scale: Annotated[
        float,
        typer.Option(help="M3C2 projection scale d (cylinder diameter), m.", parser=finite_float),
    ] = 0.1,
    max_depth: Annotated[
        float, typer.Option(help="M3C2 cylinder half length, m.", parser=finite_float)
    ] = 0.25,
    registration_error: Annotated[
        float,
        typer.Option(
            help="Alignment error added to the level of detection, m.", parser=finite_float
        ),
    ] = 0.0,
    core_spacing: Annotated[
        float,
        typer.Option(help="Core point spacing, m (0: every compared point).", parser=finite_float),
    ] = 0.0,
) -> None:
    """Write the C2C and M3C2 change map of COMPARED against REFERENCE (fields c2c_m, m3c2_m,
    m3c2_lod_m, significant), for CloudCompare or the report."""
    from anomap.change.sitemap import change_map_summary, site_change_map, write_change_map
    from anomap.errors import InputError
    from anomap.io.pointcloud import read_point_cloud

    guard_output(out, inputs=[reference, compared], folder=False, what="change map")
    try:
        scales = [finite_float(s) for s in normal_scales.split(",") if s.strip()]
    except (ValueError, typer.BadParameter) as err:
        msg = f"--normal-scales must be numbers in m separated by commas, got {normal_scales!r}"
        raise InputError(msg) from err
    cloud = site_change_map(
        read_point_cloud(reference),
        read_point_cloud(compared),
        normal_scales_m=scales,
        projection_scale_m=projection_scale,
        max_depth_m=max_depth,
        registration_error_m=registration_error,
        core_spacing_m=core_spacing,
    )
    write_change_map(out, cloud)
    s = change_map_summary(cloud)
    typer.echo(
        f"{s['points']} points, M3C2 defined at {s['m3c2_defined']}, significant at "
        f"{s['significant']} ({100 * s['significant_fraction']:.1f} %): {out}"
    )


app.command("features")(features)
app.command("train")(train)
app.command("eval")(eval_)
app.command("dataset")(dataset)
app.command("sitemap")(sitemap)
