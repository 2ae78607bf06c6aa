"""Benchmark: thermal defect segmentation (IR-SfM Sec. 3.2) vs a single global Otsu threshold.

IR-SfM segments subsurface defects with Otsu background removal, a 2.5 °C sliding
temperature window over [mu - 1 sigma, mu + 2 sigma] of the foreground, Canny edges and closed
contours; it reports the detected shapes qualitatively (Fig. 14: "all defects are within closed
lines" indoors; adjacent defects merge outdoors) and the defect areas on the 3D model (Tables
1-2, errors below 5%). This benchmark measures anomap's implementation
(``anomap.detect.thermal.segment_thermal_defects``) and, in the same run, the naive method the
seed improves on: one global Otsu threshold, each connected warm region a defect.

- synthetic: a facade with a temperature gradient, NETD-like noise and hot defects of known
  size (a 60 x 40 px rectangle +4 °C, a disc of r = 25 px +2.5 °C, a small 12 x 12 px square
  +1.5 °C): area error, IoU with the truth, contours closed.
- lab (../shared/data/thermal/facade_uav/lab_insulation_failures_greyscale, when present): 11
  grey-palette frames of a heated mock-up wall with two insulation failures, taken while its
  temperature rises (czha626/UAV-thermography-for-building-facade-inspection, "Temperature
  increasing"). The failures are not labelled in the source; we marked their boxes by eye on
  DJI_0447 (the UAV hovers: the detections move by <= 4 px across the series): F1, the lower
  strong failure, and F2, the upper faint one. A failure counts as visible in a frame when its
  box is at least 1 °C warmer than a ring around it; a detection matches when its bounding box
  has IoU >= 0.5 with the failure's box. Other detections are reported, not called false: the
  lid gap, a wall lamp and the box edge leak heat too.
- field (../shared/data/thermal/facade_uav/field_facade_thermal): 12 frames of real facades,
  no labels: detections per frame, closed contours, and the contours mapped through the
  dataset's thermal-to-RGB homography into the visible frame (4056 x 3040, the Mavic 2
  Enterprise Dual's 4:3 photo; the RGB images are not in our copy).

The JPEGs are palette renderings without radiometric data or a colour bar, so grey levels are
converted with ``palette_to_temperature(colormap="grey", t_min_c=0, t_max_c=25.5)``: a nominal
0.1 °C per grey level (--span-c changes it). Every °C figure on the real data is in that
nominal scale, and the "sensitivity" block repeats the lab count at 0.05 and 0.2 °C per level.
The second configuration ("upsampled_sensor": more smoothing, lower Canny thresholds) suits the
Mavic 2 Enterprise Dual's 160 x 120 sensor upsampled to 640 x 480; it was chosen on these same
frames, so it is not a held-out figure.

    .venv/bin/python bench/bench_thermal_segmentation.py [--span-c 25.5] [--no-real]
prints one JSON object.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from anomap.detect.config import ThermalSegmentationConfig  # noqa: E402
from anomap.detect.thermal import (  # noqa: E402
    ThermalDefect,
    defect_contours,
    defects_mask,
    otsu_foreground,
    overlay_contours,
    parse_homographies,
    segment_thermal_defects,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data" / "thermal" / "facade_uav").resolve()
LAB = DATA / "lab_insulation_failures_greyscale"
FIELD = DATA / "field_facade_thermal"
# hand-marked on DJI_0447 (x0, y0, x1, y1 inclusive thermal pixels)
FAILURES = {"F1_lower": (301, 247, 377, 290), "F2_upper": (333, 166, 411, 210)}
RGB_SIZE = (4056, 3040)
CONFIGS = {
    "seed_defaults": ThermalSegmentationConfig(),
    "seed_defaults_outer_only": ThermalSegmentationConfig(nested="outer"),
    "upsampled_sensor": ThermalSegmentationConfig(
        blur_sigma_px=2.0, canny_high_c_per_px=0.1, canny_low_c_per_px=0.05
    ),
}
SEED_002 = {
    "window_c": 2.5,
    "step_c": 2.5,
    "sigma_range": [-1, 2],
    "area_error_pct_3d_model": {"hand_held": 8.30, "uav": 3.5},
    "detection": "qualitative (Fig. 14): defects within closed lines indoors, merged outdoors",
}


# ----------------------------------------------------------------------------- baseline


def global_otsu_regions(temperature_c: np.ndarray, *, min_area_px: int = 20) -> list[np.ndarray]:
    """The naive method: one Otsu threshold over the frame, each warm 8-connected region."""
    from scipy import ndimage

    fg = otsu_foreground(temperature_c).mask
    labels, count = ndimage.label(fg, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    return [labels == k for k in range(1, count + 1) if sizes[k] >= min_area_px]


def _bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def _box_iou(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> float:
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]) + 1)
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]) + 1)
    inter = ix * iy
    area = (a[2] - a[0] + 1) * (a[3] - a[1] + 1) + (b[2] - b[0] + 1) * (b[3] - b[1] + 1)
    return inter / (area - inter) if inter else 0.0


def _closed(contour: np.ndarray) -> bool:
    steps = np.abs(np.diff(np.vstack([contour, contour[:1]]), axis=0))
    return bool(len(contour) >= 3 and steps.max() <= 1.0)


# ----------------------------------------------------------------------------- synthetic


def _synthetic(seed: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    import cv2

    rng = np.random.default_rng(seed)
    h, w = 480, 640
    yy, xx = np.mgrid[0:h, 0:w]
    t = np.full((h, w), 5.0)
    facade = (yy > 60) & (yy < 440) & (xx > 40) & (xx < 600)
    t[facade] = 20.0 + 4.0 * xx[facade] / w + 2.0 * yy[facade] / h
    truth = {
        "rect_60x40_+4C": (xx >= 100) & (xx < 160) & (yy >= 150) & (yy < 190),
        "disc_r25_+2.5C": (xx - 400) ** 2 + (yy - 300) ** 2 <= 25**2,
        "square_12_+1.5C": (xx >= 480) & (xx < 492) & (yy >= 150) & (yy < 162),
    }
    for mask, dt in zip(truth.values(), (4.0, 2.5, 1.5), strict=True):
        t[mask] += dt
    t = cv2.GaussianBlur(t.astype(np.float32), (0, 0), 1.2).astype(np.float64)
    t += rng.normal(0.0, 0.08, t.shape)
    return t, truth


def bench_synthetic() -> dict[str, Any]:
    t, truth = _synthetic()
    t0 = time.perf_counter()
    ours = segment_thermal_defects(t)
    ours_s = time.perf_counter() - t0
    base = global_otsu_regions(t)
    shape = t.shape
    rows = []
    for name, mask in truth.items():
        ys, xs = np.nonzero(mask)
        c = np.array([xs.mean(), ys.mean()])
        near = [d for d in ours if np.hypot(*(np.array(d.centroid_px) - c)) < 10]
        row: dict[str, Any] = {"defect": name, "true_area_px": int(mask.sum())}
        if near:
            d = near[0]
            m = defects_mask([d], (int(shape[0]), int(shape[1])))
            row["ours"] = {
                "area_px": d.area_px,
                "area_error_pct": round(100.0 * (d.area_px - mask.sum()) / mask.sum(), 2),
                "iou": round(float((m & mask).sum() / (m | mask).sum()), 4),
                "contrast_c": round(d.contrast_c, 3),
                "closed": _closed(d.contour_px),
            }
        else:
            row["ours"] = {"found": False}
        best = max(base, key=lambda r: float((r & mask).sum() / (r | mask).sum()))
        row["global_otsu"] = {
            "iou": round(float((best & mask).sum() / (best | mask).sum()), 4),
            "area_px": int(best.sum()),
        }
        rows.append(row)
    return {
        "defects": rows,
        "ours_detections": len(ours),
        "global_otsu_regions": len(base),
        "ours_wall_s": round(ours_s, 3),
    }


# ----------------------------------------------------------------------------- real data


def _thermogram(path: Path, span_c: float) -> np.ndarray:
    import cv2

    from anomap.io.thermal.palette import palette_to_temperature

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    return np.asarray(
        palette_to_temperature(rgb, colormap="grey", t_min_c=0.0, t_max_c=span_c),
        dtype=np.float64,
    )


def _box_contrast(t: np.ndarray, box: tuple[int, int, int, int]) -> float:
    x0, y0, x1, y1 = box
    inside = t[y0 + 3 : y1 - 2, x0 + 3 : x1 - 2]
    ring = np.zeros(t.shape, dtype=bool)
    ring[max(y0 - 12, 0) : y1 + 13, max(x0 - 12, 0) : x1 + 13] = True
    ring[max(y0 - 4, 0) : y1 + 5, max(x0 - 4, 0) : x1 + 5] = False
    return float(np.median(inside) - np.median(t[ring]))


def _match(boxes: list[tuple[int, int, int, int]], gt: tuple[int, int, int, int]) -> float:
    return max((_box_iou(b, gt) for b in boxes), default=0.0)


def bench_lab(span_c: float) -> dict[str, Any]:
    frames = sorted(LAB.glob("*.JPG"))
    thermograms = {p.stem: _thermogram(p, span_c) for p in frames}
    visible = {
        name: {k: _box_contrast(t, box) >= 1.0 for k, box in FAILURES.items()}
        for name, t in thermograms.items()
    }
    out: dict[str, Any] = {
        "frames": len(frames),
        "failures_px": FAILURES,
        "visible_frames": {k: sum(v[k] for v in visible.values()) for k in FAILURES},
        "failure_contrast_c": {
            name: {k: round(_box_contrast(t, b), 2) for k, b in FAILURES.items()}
            for name, t in thermograms.items()
        },
    }
    methods: dict[str, Any] = {}
    for label, cfg in CONFIGS.items():
        methods[label] = _lab_method(
            thermograms, visible, lambda t, c=cfg: segment_thermal_defects(t, config=c)
        )
    methods["global_otsu"] = _lab_method(thermograms, visible, global_otsu_regions)
    out["methods"] = methods
    # how the count depends on the nominal scale (seed defaults)
    sens = {}
    for per_level in (0.05, 0.1, 0.2):
        ts = {p.stem: _thermogram(p, 255 * per_level) for p in frames}
        vis = {
            n: {k: _box_contrast(t, b) >= 1.0 for k, b in FAILURES.items()} for n, t in ts.items()
        }
        m = _lab_method(ts, vis, lambda t: segment_thermal_defects(t))
        sens[f"{per_level}_c_per_level"] = {
            "found": m["found"],
            "visible": {k: sum(v[k] for v in vis.values()) for k in FAILURES},
        }
    out["sensitivity_seed_defaults"] = sens
    return out


def _lab_method(
    thermograms: dict[str, np.ndarray], visible: dict[str, dict[str, bool]], method: Any
) -> dict[str, Any]:
    per_frame = {}
    found = dict.fromkeys(FAILURES, 0)
    found_visible = dict.fromkeys(FAILURES, 0)
    others = 0
    closed = total = 0
    wall = 0.0
    for name, t in thermograms.items():
        t0 = time.perf_counter()
        result = method(t)
        wall += time.perf_counter() - t0
        if result and isinstance(result[0], ThermalDefect):
            boxes = [d.bbox_px for d in result]
            contours = [d.contour_px for d in result]
        else:
            boxes = [_bbox(m) for m in result]
            contours = [max(defect_contours(m), key=len) for m in result]
        closed += sum(_closed(c) for c in contours)
        total += len(contours)
        row: dict[str, Any] = {"detections": len(boxes)}
        matched = 0
        for k, gt in FAILURES.items():
            iou = _match(boxes, gt)
            row[k + "_iou"] = round(iou, 3)
            if iou >= 0.5:
                matched += 1
                found[k] += 1
                found_visible[k] += int(visible[name][k])
        others += len(boxes) - matched
        per_frame[name] = row
    return {
        "found": found,
        "found_in_visible_frames": found_visible,
        "other_detections_per_frame": round(others / max(len(thermograms), 1), 2),
        "contours_closed": f"{closed}/{total}",
        "ms_per_frame": round(1000.0 * wall / max(len(thermograms), 1), 1),
        "per_frame": per_frame,
    }


def bench_field(span_c: float) -> dict[str, Any]:
    H_rgb_thermal = parse_homographies((DATA / "homography_rgb_to_thermal.txt").read_text())[0]
    frames = sorted(FIELD.glob("*.JPG"))
    rows = {}
    inside = n_points = closed = total = 0
    base_counts = []
    canvas = np.zeros((RGB_SIZE[1], RGB_SIZE[0], 3), dtype=np.uint8)
    for p in frames:
        t = _thermogram(p, span_c)
        found = segment_thermal_defects(t)
        base_counts.append(len(global_otsu_regions(t)))
        closed += sum(_closed(d.contour_px) for d in found)
        total += len(found)
        mapped = overlay_contours(canvas, found, H_visible_thermal=H_rgb_thermal).contours_px
        for m in mapped:
            ok = (m[:, 0] >= 0) & (m[:, 0] < RGB_SIZE[0]) & (m[:, 1] >= 0) & (m[:, 1] < RGB_SIZE[1])
            inside += int(ok.sum())
            n_points += len(m)
        rows[p.stem] = {
            "detections": len(found),
            "area_px_median": float(np.median([d.area_px for d in found])) if found else 0.0,
            "hot": sum(d.kind == "hot" for d in found),
        }
    corners = np.array([[0, 0], [639, 0], [639, 479], [0, 479]], dtype=np.float64)
    mapped_corners = overlay_contours(canvas, [corners], H_visible_thermal=H_rgb_thermal)
    return {
        "frames": len(frames),
        "ours_detections_per_frame": round(total / max(len(frames), 1), 2),
        "global_otsu_regions_per_frame": round(float(np.mean(base_counts)), 2),
        "contours_closed": f"{closed}/{total}",
        "overlay_points_inside_rgb_frame": f"{inside}/{n_points}",
        "thermal_frame_corners_in_rgb_px": np.round(mapped_corners.contours_px[0], 1).tolist(),
        "per_frame": rows,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--span-c", type=float, default=25.5, help="°C over grey 0..255")
    parser.add_argument("--no-real", action="store_true", help="synthetic case only")
    args = parser.parse_args()
    out: dict[str, Any] = {
        "benchmark": "thermal_segmentation",
        "seed_002": SEED_002,
        "synthetic": bench_synthetic(),
    }
    if not args.no_real and DATA.is_dir():
        out["scale"] = {
            "colormap": "grey",
            "t_min_c": 0.0,
            "t_max_c": args.span_c,
            "note": "nominal: the JPEGs carry no radiometric data or colour bar",
        }
        out["lab"] = bench_lab(args.span_c)
        out["field"] = bench_field(args.span_c)
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
