"""Change detection (STF-Inspector): runtime per sample and the paper's tables, as JSON.

Run: ``.venv/bin/python bench/bench_change.py [DATASET_DIR] [--samples N] [--eval] [--out DIR]``.

DATASET_DIR (default ``/work/build/change_dataset``) holds ``baselines/b*`` and ``samples/s*``
(inspection folders of ``anomap sim plenum``: 1920 x 1080 RGB, 640 x 480 depth, 160 x 120
thermal, 8 capture stops each) and, once complete, ``dataset.yaml``.

- ``runtime``: the 3 baselines are prepared once (load + masks + object clouds + global cloud);
  then for N samples: load + prepare the test inspection, and its features against the 3
  baselines (alignment, identities, Eq. 4-8). Wall and CPU seconds; the goal is <= 2 s per
  sample. ``seed_pipeline_s_per_sample``: the seed's figure, "the entire training pipeline
  required approximately 1 h" for its 127 samples, "primarily [...] the extraction of geometric
  and thermal features" (Sec. 3). ``fpfh_ransac_s``: the same sample with the seed's FPFH +
  RANSAC coarse alignment instead of ICP from the poses; ``..._without_view_maps``: the
  same samples without the per-view change maps (``features.view_change: false``).
- ``eval`` (with ``--eval`` and a ``dataset.yaml``): features of every sample (cached in
  ``--out``), each variant's MLP trained on the train split, Tables 5-8 on the test split,
  beside the seed's figures. Without a test split yet (the dataset still being generated): a
  2-fold split of the samples there are (``protocol: two_fold``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def _timed(fn: Any, *args: Any, **kw: Any) -> tuple[Any, float, float]:
    w, c = time.perf_counter(), time.process_time()
    out = fn(*args, **kw)
    return out, time.perf_counter() - w, time.process_time() - c


def runtime(root: Path, n_samples: int) -> dict[str, Any]:
    from anomap.change.config import AssociationConfig, ChangeConfig
    from anomap.change.extract import load_prepared, sample_features

    cfg = ChangeConfig()
    baselines_dirs = sorted((root / "baselines").glob("b*"))[:3]
    samples = sorted(p for p in (root / "samples").glob("s*") if (p / "sample.yaml").is_file())
    if len(baselines_dirs) < 1 or not samples:
        return {"error": f"no baselines/samples under {root}"}
    load_prepared(baselines_dirs[0], cfg)  # imports and caches warm
    base_w = base_c = 0.0
    baselines = []
    for b in baselines_dirs:
        prep, w, c = _timed(load_prepared, b, cfg)
        baselines.append(prep)
        base_w, base_c = base_w + w, base_c + c
    rows = []
    for s in samples[:n_samples]:
        test, w1, c1 = _timed(load_prepared, s, cfg)
        sf, w2, c2 = _timed(sample_features, test, baselines, cfg)
        rows.append(
            {
                "sample": s.name,
                "load_prepare_wall_s": w1,
                "load_prepare_cpu_s": c1,
                "features_wall_s": w2,
                "features_cpu_s": c2,
                "total_wall_s": w1 + w2,
                "total_cpu_s": c1 + c2,
                "n_objects": sf.features.n_objects,
            }
        )
    # the seed's coarse step (FPFH + RANSAC) on the first sample
    fpfh_cfg = cfg.model_copy(
        update={"association": AssociationConfig(global_alignment="fpfh_ransac_icp")}
    )
    test = load_prepared(samples[0], fpfh_cfg)
    _, wf, cf = _timed(sample_features, test, baselines, fpfh_cfg)
    # without the per-view change maps (the object-level features only, as before them)
    from anomap.change.config import FeatureConfig

    nov_cfg = cfg.model_copy(update={"features": FeatureConfig(view_change=False)})
    nov_base = [load_prepared(b, nov_cfg) for b in baselines_dirs]
    nov_rows = []
    for s in samples[:n_samples]:
        t_nov, w1, _ = _timed(load_prepared, s, nov_cfg)
        _, w2, _ = _timed(sample_features, t_nov, nov_base, nov_cfg)
        nov_rows.append(w1 + w2)

    def med(key: str) -> float:
        vals = sorted(r[key] for r in rows)
        return vals[len(vals) // 2]

    return {
        "n_baselines": len(baselines),
        "baselines_prepare_wall_s": base_w,
        "baselines_prepare_cpu_s": base_c,
        "per_sample": rows,
        "median_total_wall_s": med("total_wall_s"),
        "median_total_cpu_s": med("total_cpu_s"),
        "median_features_wall_s": med("features_wall_s"),
        "goal_s": 2.0,
        "seed_pipeline_s_per_sample": 3600.0 / 127,
        "fpfh_ransac_features_wall_s": wf,
        "fpfh_ransac_features_cpu_s": cf,
        "median_total_wall_s_without_view_maps": sorted(nov_rows)[len(nov_rows) // 2],
    }


def _two_fold(root: Path) -> tuple[Any, str]:
    """A dataset of the finished samples, split 2-fold (even/odd), when dataset.yaml is absent
    or has no test split yet."""
    import yaml

    from anomap.change.study.dataset import Dataset, Sample

    samples = []
    for k, p in enumerate(sorted((root / "samples").glob("s*"))):
        f = p / "sample.yaml"
        if not f.is_file():
            continue
        plan = (yaml.safe_load(f.read_text()) or {}).get("plan", {})
        lab = plan.get("labels", {})
        split = "train" if k % 2 == 0 else "test"
        key = f"samples/{p.name}"
        samples.append(Sample(key, p, split, int(lab["deformation"]), int(lab["leakage"])))  # type: ignore[arg-type]
    base = tuple(sorted((root / "baselines").glob("b*")))
    return Dataset(root / "dataset.yaml", base, tuple(samples)), "two_fold"


def evaluate(root: Path, out: Path) -> dict[str, Any]:
    from anomap.change.study.dataset import load_dataset
    from anomap.change.study.evaluate import evaluate_dataset

    yaml_path = root / "dataset.yaml"
    protocol = "dataset_yaml"
    if yaml_path.is_file():
        ds = load_dataset(yaml_path)
        if not ds.split("test") or not ds.split("train"):
            ds, protocol = _two_fold(root)
    else:
        ds, protocol = _two_fold(root)
    t = time.perf_counter()
    report = evaluate_dataset(ds, out, progress=None)
    keep = ("table5", "table6", "table7", "table8")
    return {
        "protocol": protocol,
        "n_train": report["n_train"],
        "n_test": report["n_test"],
        "seconds": time.perf_counter() - t,
        **{k: report[k] for k in keep},
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default="/work/build/change_dataset")
    ap.add_argument("--samples", type=int, default=3)
    ap.add_argument("--eval", action="store_true")
    ap.add_argument("--out", default="/work/build/change_bench")
    args = ap.parse_args()
    root = Path(args.root)
    result: dict[str, Any] = {"dataset": str(root), "runtime": runtime(root, args.samples)}
    if args.eval:
        result["eval"] = evaluate(root, Path(args.out))
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
