"""``anomap change``: object-centric change detection against baselines (STF-Inspector).

features / train / eval: load dataset.yaml and the change settings, then compute the features,
train the MLPs or evaluate (change.extract, change.study.evaluate) in the working folder.
dataset: simulate the STF-Inspector protocol (change.study.simdata).
sitemap: the C2C and M3C2 change map of two clouds (change.sitemap).
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from anomap.change.extract import dataset_features
from anomap.change.sitemap import change_map_summary, site_change_map, write_change_map
from anomap.change.study.dataset import load_dataset
from anomap.change.study.evaluate import evaluate_dataset, load_change_config, train_dataset_models
from anomap.change.study.simdata import make_change_dataset
from anomap.errors import InputError
from anomap.io.pointcloud import read_point_cloud

__all__ = [
    "ChangeDatasetResult",
    "ChangeEvalResult",
    "ChangeFeaturesResult",
    "ChangeTrainResult",
    "SitemapResult",
    "run_change_dataset",
    "run_change_eval",
    "run_change_features",
    "run_change_sitemap",
    "run_change_train",
]

StageCallback = Callable[[str, int, int], None]


def _load(dataset: Path, config: Path | None) -> tuple[Any, Any]:
    return load_dataset(dataset), load_change_config(config)


@dataclass(frozen=True)
class ChangeFeaturesResult:
    """``anomap change features``: how many samples have features, and where."""

    work: Path
    samples: int

    def text(self) -> str:
        return f"features of {self.samples} samples in {self.work / 'features'}\n"

    def to_json(self) -> dict[str, Any]:
        return {"features": str(self.work / "features"), "samples": self.samples}


def run_change_features(
    dataset: Path, work: Path, config: Path | None, *, progress: StageCallback | None = None
) -> ChangeFeaturesResult:
    """Compute (or reuse) the features of every sample of ``dataset`` in ``work``/features."""
    ds, cfg = _load(dataset, config)
    result = dataset_features(ds, work, cfg, progress=progress)
    return ChangeFeaturesResult(work=work, samples=len(result))


@dataclass(frozen=True)
class ChangeTrainResult:
    """``anomap change train``: the model written per feature set."""

    models: dict[str, Path]
    train_samples: int

    def text(self) -> str:
        lines = [f"trained {len(self.models)} models on {self.train_samples} samples:"]
        lines += [f"  {name}: {path}" for name, path in self.models.items()]
        return "".join(line + "\n" for line in lines)

    def to_json(self) -> dict[str, Any]:
        return {
            "models": {k: str(v) for k, v in self.models.items()},
            "train_samples": self.train_samples,
        }


def run_change_train(
    dataset: Path, work: Path, config: Path | None, *, progress: StageCallback | None = None
) -> ChangeTrainResult:
    """Train the MLP of each feature set on the train split of ``dataset`` (``work``/models)."""
    ds, cfg = _load(dataset, config)
    paths = train_dataset_models(ds, work, cfg, progress=progress)
    return ChangeTrainResult(models=dict(paths), train_samples=len(ds.split("train")))


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.2f}%"


def _rates_table(title: str, rows: dict[str, Any]) -> Any:
    from rich.table import Table

    t = Table(title=title)
    for col in ("method", "TP", "FP", "TN", "FN"):
        t.add_column(col)
    for method, r in rows.items():
        if method == "seed" or not r:
            continue
        t.add_row(method, _pct(r["tp"]), _pct(r["fp"]), _pct(r["tn"]), _pct(r["fn"]))
    for method, r in rows.get("seed", {}).items():
        if "tp" in r:
            t.add_row(f"seed {method}", _pct(r["tp"]), _pct(r["fp"]), _pct(r["tn"]), _pct(r["fn"]))
    return t


def tables_text(report: dict[str, Any]) -> str:
    """The seed's Tables 5-8 of an evaluation report, as rich renders them."""
    from rich.console import Console
    from rich.table import Table

    buffer = io.StringIO()
    console = Console(file=buffer)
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
    console.print(_rates_table("Table 6: deformation, percentile vs Hausdorff", report["table6"]))
    console.print(_rates_table("Table 7: leakage, relative vs absolute thermal", report["table7"]))
    for fault in ("deformation", "leakage"):
        rows = dict(report["table8"][fault])
        rows["seed"] = report["table8"]["seed"][fault]
        console.print(_rates_table(f"Table 8: {fault}, without T&RH", rows))
    return buffer.getvalue()


@dataclass(frozen=True)
class ChangeEvalResult:
    """``anomap change eval``: the evaluation report (eval.json's content)."""

    work: Path
    report: dict[str, Any]

    def text(self) -> str:
        return tables_text(self.report) + f"wrote {self.work / 'eval.json'}\n"

    def to_json(self) -> dict[str, Any]:
        return self.report


def run_change_eval(
    dataset: Path, work: Path, config: Path | None, *, progress: StageCallback | None = None
) -> ChangeEvalResult:
    """Train on the train split, score the test split (``work``/eval.json)."""
    ds, cfg = _load(dataset, config)
    report = evaluate_dataset(ds, work, cfg, progress=progress)
    return ChangeEvalResult(work=work, report=report)


@dataclass(frozen=True)
class ChangeDatasetResult:
    """``anomap change dataset``: the simulated dataset's summary lines."""

    lines: list[str] = field(default_factory=list)

    def text(self) -> str:
        return "".join(line + "\n" for line in self.lines)

    def to_json(self) -> dict[str, Any]:
        return {"lines": list(self.lines)}


def run_change_dataset(
    out: Path,
    *,
    n_train: int,
    n_test: int,
    n_baselines: int,
    seed: int,
    scale: float,
    format: str,
    angles: int | None = None,
    dwell_s: float | None = None,
    workers: int = 2,
    progress: Any | None = None,
) -> ChangeDatasetResult:
    """Simulate the STF-Inspector protocol into ``out`` (resumed if it exists)."""
    platform: dict[str, float | int] = {}
    if angles is not None:
        platform["captures_per_point"] = angles
    if dwell_s is not None:
        platform["dwell_s"] = dwell_s
    result = make_change_dataset(
        out,
        n_train=n_train,
        n_test=n_test,
        n_baselines=n_baselines,
        seed=seed,
        scale=scale,
        format=format,
        platform=platform or None,
        workers=workers,
        progress=progress,
    )
    return ChangeDatasetResult(lines=list(result.lines()))


def _scales(text: str) -> list[float]:
    scales = []
    for s in text.split(","):
        if not s.strip():
            continue
        try:
            value = float(s)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            msg = f"--normal-scales must be numbers in m separated by commas, got {text!r}"
            raise InputError(msg)
        scales.append(value)
    return scales


@dataclass(frozen=True)
class SitemapResult:
    """``anomap change sitemap``: the change map written and its summary."""

    out: Path
    summary: dict[str, Any]

    def text(self) -> str:
        s = self.summary
        return (
            f"{s['points']} points, M3C2 defined at {s['m3c2_defined']}, significant at "
            f"{s['significant']} ({100 * s['significant_fraction']:.1f} %): {self.out}\n"
        )

    def to_json(self) -> dict[str, Any]:
        return {"out": str(self.out), **self.summary}


def run_change_sitemap(
    reference: Path,
    compared: Path,
    out: Path,
    *,
    normal_scales: str,
    projection_scale_m: float,
    max_depth_m: float,
    registration_error_m: float,
    core_spacing_m: float,
) -> SitemapResult:
    """Write the C2C and M3C2 change map of ``compared`` against ``reference`` to ``out``.

    Raises InputError when ``normal_scales`` is not comma-separated finite numbers.
    """
    scales = _scales(normal_scales)
    cloud = site_change_map(
        read_point_cloud(reference),
        read_point_cloud(compared),
        normal_scales_m=scales,
        projection_scale_m=projection_scale_m,
        max_depth_m=max_depth_m,
        registration_error_m=registration_error_m,
        core_spacing_m=core_spacing_m,
    )
    write_change_map(out, cloud)
    return SitemapResult(out=out, summary=dict(change_map_summary(cloud)))
