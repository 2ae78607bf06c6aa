"""Change detection without the simulator's truth masks: per-stage losses, as one JSON object.

Run: ``.venv/bin/python bench/bench_change_transfer.py [--root DIR] [--train N] [--test N]
[--small N]``.

Simulates (resumably, ``anomap.change.study.simdata``) three small datasets under ``--root``
(default ``/work/build/transfer``), each 3 baselines: ``default`` (the plenum of seed 0, 8
angles; N train / N test), ``one_stop`` (one capture angle instead of 8) and ``seed1`` (another
site: layout and materials of seed 1), the last two with ``--small`` train / ``--small`` test.
Then per variant (``anomap.change.study.transfer.run_variant``), with the truth masks and with
the geometric segmenter: segmentation quality, association, per-feature AUC, P/R/F1. The
analysis-time perturbations (``depth_noise``, ``localisation``, ``netd``) run on the first
``--small`` train and test samples of ``default``. Variants run on 2 processes; each one's
result is also written to stderr as one JSON line when it completes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def _subset(root: Path, n: int) -> Path:
    """A dataset yaml of ``root`` with its first ``n`` train and ``n`` test samples."""
    import yaml

    data = yaml.safe_load((root / "dataset.yaml").read_text())
    train = [s for s in data["samples"] if s["split"] == "train"][:n]
    test = [s for s in data["samples"] if s["split"] == "test"][:n]
    out = root / f"subset_{n}.yaml"
    out.write_text(yaml.safe_dump({"baselines": data["baselines"], "samples": train + test}))
    return out


def _job(args: tuple[str, str, str | None]) -> dict[str, Any]:
    from anomap.change.study.transfer import run_variant

    name, yaml_path, perturbation = args
    t = time.perf_counter()
    out = run_variant(yaml_path, perturbation)
    out["variant"] = name
    out["seconds"] = round(time.perf_counter() - t, 1)
    return out


def main() -> None:
    from anomap.change.study.simdata import make_change_dataset

    ap = argparse.ArgumentParser()
    ap.add_argument("--root", default="/work/build/transfer")
    ap.add_argument("--train", type=int, default=16)
    ap.add_argument("--test", type=int, default=16)
    ap.add_argument("--small", type=int, default=8)
    args = ap.parse_args()
    root = Path(args.root)
    t0 = time.perf_counter()
    sets = {
        "default": ({}, args.train, args.test),
        "one_stop": ({"platform": {"captures_per_point": 1}}, args.small, args.small),
        "seed1": ({"seed": 1}, args.small, args.small),
    }
    for name, (kw, n_train, n_test) in sets.items():
        make_change_dataset(
            root / name, n_train=n_train, n_test=n_test, n_baselines=3, workers=2, **kw
        )
    t_gen = time.perf_counter() - t0
    sub = str(_subset(root / "default", args.small))
    jobs: list[tuple[str, str, str | None]] = [
        ("default", str(root / "default" / "dataset.yaml"), None),
        ("depth_noise", sub, "depth_noise"),
        ("localisation", sub, "localisation"),
        ("netd", sub, "netd"),
        ("one_stop", str(root / "one_stop" / "dataset.yaml"), None),
        ("seed1", str(root / "seed1" / "dataset.yaml"), None),
    ]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = [pool.submit(_job, j) for j in jobs]
        for fut in as_completed(futures):
            rows.append(fut.result())
            # each variant as it completes (a long run killed early keeps what it has)
            sys.stderr.write(json.dumps(rows[-1]) + "\n")
            sys.stderr.flush()
    rows.sort(key=lambda r: [j[0] for j in jobs].index(r["variant"]))
    result = {
        "root": str(root),
        "generate_s": round(t_gen, 1),
        "total_s": round(time.perf_counter() - t0, 1),
        "variants": {r["variant"]: r for r in rows},
    }
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
