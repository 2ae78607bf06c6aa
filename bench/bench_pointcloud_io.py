"""Write/read time and file size of every point-cloud format and encoding, printed as JSON.

Run: ``.venv/bin/python bench/bench_pointcloud_io.py [N_POINTS]`` (default 200000).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from anomap.core.pointcloud import PointCloud
from anomap.io.pointcloud import read_point_cloud, write_point_cloud

CASES = [
    ("ply", "binary"),
    ("ply", "ascii"),
    ("pcd", "binary"),
    ("pcd", "ascii"),
    ("pcd", "binary_compressed"),
    ("las", "binary"),
    ("laz", "binary"),
    ("e57", "binary"),
]


def _cloud(n: int) -> PointCloud:
    rng = np.random.default_rng(0)
    return PointCloud(
        rng.uniform(-100, 100, (n, 3)),
        {
            "intensity": rng.integers(0, 65535, n).astype(np.uint16),
            "rgb": rng.integers(0, 256, (n, 3)).astype(np.uint8),
            "temperature_c": rng.normal(20, 5, n).astype(np.float32),
            "label": rng.integers(0, 20, n).astype(np.uint8),
        },
    )


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
    cloud = _cloud(n)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for suffix, encoding in CASES:
            path = Path(tmp) / f"bench.{suffix}"
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # E57 drops `label`
                write_point_cloud(path, cloud, encoding=encoding)  # type: ignore[arg-type]
            t1 = time.perf_counter()
            read_point_cloud(path)
            t2 = time.perf_counter()
            results.append(
                {
                    "format": suffix,
                    "encoding": encoding,
                    "points": n,
                    "write_s": round(t1 - t0, 4),
                    "read_s": round(t2 - t1, 4),
                    "bytes": path.stat().st_size,
                }
            )
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
