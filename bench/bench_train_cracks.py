"""Benchmark: `anomap train cracks` wall time on this machine against issue #17's budget.

Trains the crack U-Net with the defaults of ``TrainCracksConfig`` (or ``--steps``) on
CrackForest 001-030, selects on 031-059, exports, and prints one JSON object: the wall time
beside the budget (20 min on 2 cores) as a ratio, the steps per second, and the selection F1
at 2 px of the exported model. The model is written to a temporary folder and dropped.

    .venv/bin/python bench/bench_train_cracks.py [--steps N] [--data DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from anomap.detect.learned.config import TrainCracksConfig
from anomap.jobs.train import run_train_cracks

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data" / "cracks" / "crackforest").resolve()
BUDGET_S = 20 * 60.0  # issue #17: <= 20 min on 2 cores


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", type=Path, default=DATA, help="CrackForest folder (image/, seg/)")
    ap.add_argument("--steps", type=int, default=None, help="optimiser steps (default: config)")
    args = ap.parse_args()
    cfg = TrainCracksConfig()
    if args.steps is not None:
        cfg = cfg.model_copy(update={"steps": args.steps})
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_train_cracks(args.data, Path(tmp) / "model", config=cfg)
        wall = time.perf_counter() - t0
    budget = BUDGET_S * cfg.steps / TrainCracksConfig().steps
    out = {
        "benchmark": "bench_train_cracks",
        "cpus": os.cpu_count(),
        "load_before": round(load_before, 2),
        "steps": cfg.steps,
        "threads": cfg.threads,
        "wall_s": round(wall, 1),
        "training_s": round(result.seconds, 1),
        "steps_per_s": round(cfg.steps / result.seconds, 2),
        "budget_s_for_these_steps": round(budget, 1),
        "ratio_wall_to_budget": round(wall / budget, 3),
        "selection": result.to_json()["onnx"],
        "network_ms_per_image_one_thread": round(result.ms_per_image, 1),
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
