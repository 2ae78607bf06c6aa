"""Benchmark: ``anomap inspect --detect cracks`` and ``--detect spalls`` on every simulated scene.

For each run of :data:`DEFAULT_RUNS` (every scene of the simulator: soffit at seeds 0 and 151,
machine_room, plenum, furnace, facade) this simulates a short seeded recording
(``anomap sim --duration S --scale F``, S of :data:`DEFAULT_SECONDS`, the sensors of
:data:`SENSORS`: the scene's mapping sensor, its colour camera and IMU; machine_room gets the
``rgb`` camera it lacks and facade a VLP-16 to build its map from), runs ``anomap inspect
--detect cracks`` and ``anomap inspect --detect spalls`` on it (the CLI, one process per run),
and scores the defect findings against the simulator's truth (``truth/defects.json``; only this
benchmark reads the truth, the product never does):

- a true defect is *in view* when at least :data:`MIN_VIEWS` colour frames each see at least half
  of its sample points (its polyline every 2 cm, or its outline every 5 cm and its centroid):
  in front of the camera within the defect labeling's 6 m range, inside the image, and the
  truth mask there (3 x 3 px) shows the defect's object (no occlusion);
- a true defect is carried into the inspection's map frame by the estimated pose at the middle
  of the frames that saw it (``T_map_world = T_est(t) T_truth(t)^-1``), so that odometry drift
  elsewhere in the run does not count against the detector;
- a finding of class ``crack`` (``spall``) matches a true ``crack`` (``spall``) when its centre
  lies within ``--match-m`` (0.3 m) of the defect: of the crack's polyline, or of the spall's
  outline polygon (0 inside it); pairs are taken one to one, nearest first;
- per class per scene: ``n_true`` (in view), ``n_found`` (findings of the class, low
  confidence included; ``n_found_confident`` without), ``tp`` (matched pairs), precision
  ``tp / n_found`` and recall ``tp / n_true`` (None where the denominator is 0), the same for
  the confident findings only, and ``on_other_defects``: findings within the distance of a true
  defect of another kind (a crack finding on a spall's rim, a spall finding on a furnace pit).

Scenes without true cracks or spalls (all but the soffit) measure false alarms only. A scene
that fails (simulation, inspection or scoring) records its error and the run goes on.

    .venv/bin/python bench/bench_detect_scenes.py [--scenes soffit:151,furnace] [--seconds 10]
        [--scale 0.5] [--seed 0] [--out DIR] [--match-m 0.3] [--markdown] [--label TEXT]

prints one JSON object (``--markdown``: also the docs/detection.md table, on stderr). ``--out``
keeps the simulations and inspections there (default: a temporary folder, removed).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ALL_SCENES = ("soffit", "machine_room", "plenum", "furnace", "facade")

#: The default runs, ``scene`` or ``scene:seed``. The soffit is the one scene with true cracks and
#: spalls, but its garage holds only 2 spalls and 4 cracks over ~60 m of route, mostly away from
#: the bay the robot drives: seed 0 (the default site) puts a spall in view in its first 10 s and
#: seed 151 a spall and a crack in its first 14 s (found from the truth's geometry alone, before
#: any detector ran). The other scenes have no true crack or spall: they measure false alarms.
DEFAULT_RUNS = ("soffit:0", "soffit:151", "machine_room", "plenum", "furnace", "facade")

#: Sensors simulated per scene: what the map is built from, the colour camera the detectors read
#: and the IMU; thermal and acoustic cameras are left out (the detectors do not read them).
SENSORS: dict[str, tuple[str, ...]] = {
    "soffit": ("lidar_vlp16", "rgb", "imu"),
    "machine_room": ("lidar_os1_32", "rgb", "imu"),  # the scene has no colour camera of its own
    "plenum": ("rgb", "depth_l515"),
    "furnace": ("rgb", "depth_l515", "imu"),
    "facade": ("lidar_vlp16", "rgb", "imu"),  # the scene's rig has nothing to map with
}

#: Seconds per run when ``--seconds`` is not given: the plenum's stop-and-capture rig needs a
#: few stops before its depth map holds the large planes the measuring stage needs; the soffit
#: at seed 151 sees its crack from 8 s to 13 s.
DEFAULT_SECONDS: dict[str, float] = {"plenum": 20.0, "soffit:151": 14.0}
SECONDS = 10.0

#: ``--detect`` value -> the findings' ``defect_class`` and the truth's ``Defect.kind``.
CLASSES = {"cracks": "crack", "spalls": "spall"}

MATCH_M = 0.3
MIN_VIEWS = 2
MAX_RANGE_M = 6.0  # the defect labeling's range (anomap.jobs.inspect.DEFECT_LABELING)
SEEN_FRACTION = 0.5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenes",
        default=",".join(DEFAULT_RUNS),
        help="Comma-separated runs, each a scene or scene:seed (default: %(default)s).",
    )
    parser.add_argument(
        "--seconds",
        type=float,
        default=None,
        help=f"Recording length of every run (default {SECONDS:g} s, or DEFAULT_SECONDS's).",
    )
    parser.add_argument("--scale", type=float, default=0.5, help="Image resolution factor.")
    parser.add_argument("--seed", type=int, default=0, help="Seed of the runs that name none.")
    parser.add_argument("--out", type=Path, default=None, help="Keep the runs in this folder.")
    parser.add_argument("--match-m", type=float, default=MATCH_M)
    parser.add_argument("--markdown", action="store_true", help="The table on stderr too.")
    parser.add_argument("--label", default="", help="What was measured (kept in the JSON).")
    args = parser.parse_args()

    runs: list[tuple[str, str, int]] = []  # (run key, scene, seed)
    for item in (s.strip() for s in args.scenes.split(",")):
        if not item:
            continue
        scene, _, seed = item.partition(":")
        if scene not in ALL_SCENES or (seed and not seed.isdigit()):
            parser.error(f"--scenes {item!r}: use scene or scene:seed, scenes {ALL_SCENES}")
        runs.append((item, scene, int(seed) if seed else args.seed))
    work = args.out or Path(tempfile.mkdtemp(prefix="bench_detect_scenes-"))
    work.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results: dict[str, Any] = {}
    try:
        for key, scene, seed in runs:
            seconds = args.seconds or DEFAULT_SECONDS.get(key, DEFAULT_SECONDS.get(scene, SECONDS))
            name = f"{scene} (seed {seed})"
            results[name] = _scene(
                scene, work / f"{scene}_{seed}", seconds=seconds, scale=args.scale, seed=seed,
                match_m=args.match_m,
            )  # fmt: skip
    finally:
        if args.out is None:
            shutil.rmtree(work, ignore_errors=True)
    import anomap

    report = {
        "benchmark": "detect_scenes",
        "label": args.label,
        "anomap": str(Path(anomap.__file__).parent),
        "settings": {
            "scale": args.scale,
            "match_m": args.match_m,
            "min_views": MIN_VIEWS,
            "seen_fraction": SEEN_FRACTION,
            "max_range_m": MAX_RANGE_M,
            "sensors": {scene: list(SENSORS[scene]) for _, scene, _ in runs},
        },
        "cpus": os.cpu_count(),
        "total_s": round(time.perf_counter() - started, 1),
        "table": _table(results),
        "scenes": results,
    }
    print(json.dumps(report, indent=2))
    if args.markdown:
        print(_markdown(report["table"]), file=sys.stderr)


# ----------------------------------------------------------------------------------------------
# one scene


def _anomap() -> list[str]:
    """The ``anomap`` command of this interpreter's environment."""
    beside = Path(sys.executable).with_name("anomap")
    return [str(beside)] if beside.exists() else [shutil.which("anomap") or "anomap"]


def _run(cmd: list[str]) -> tuple[float, str]:
    """Run ``cmd``; (seconds, the tail of its output). Raises RuntimeError when it fails."""
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - t0
    tail = (done.stdout + done.stderr)[-1500:]
    if done.returncode != 0:
        lines = [line.strip() for line in tail.splitlines() if line.strip()]
        errors = [line for line in lines if "error" in line.lower()]
        why = (errors or lines or ["no output"])[-1]
        msg = f"anomap {cmd[1]} exited {done.returncode}: {why}"
        raise RuntimeError(msg)
    return seconds, tail


def _scene(
    scene: str, root: Path, *, seconds: float, scale: float, seed: int, match_m: float
) -> dict[str, Any]:
    """Simulate, inspect with each detector, score; the error of a failing step recorded."""
    out: dict[str, Any] = {
        "scene": scene, "seed": seed, "seconds": seconds, "error": None, "classes": {},
    }  # fmt: skip
    sim = root / "sim"
    try:
        sim_s, _ = _run(
            [
                *_anomap(), "sim", scene, "--out", str(sim), "--seed", str(seed),
                "--duration", str(seconds), "--scale", str(scale),
                "--sensors", ",".join(SENSORS[scene]), "--overwrite",
            ]
        )  # fmt: skip
        out["simulate_s"] = round(sim_s, 1)
        truth = _truth(sim)
        out["truth"] = {
            "defects_in_scene": _kinds(truth["defects"]),
            "in_view": _kinds([d for d in truth["defects"] if d["in_view"]]),
            "frames": truth["frames"],
            "defects": [_defect_summary(d) for d in truth["defects"]],
        }
    except Exception as err:  # a failing scene is recorded, the run goes on
        out["error"] = _error(err)
        return out
    for detect, cls in CLASSES.items():
        entry: dict[str, Any] = {"error": None}
        try:
            inspected = root / f"inspect_{detect}"
            if inspected.exists():
                shutil.rmtree(inspected)
            insp_s, _ = _run(
                [
                    *_anomap(), "inspect", str(sim / "recording"), "--rig", str(sim / "rig.yaml"),
                    "--out", str(inspected), "--detect", detect,
                ]
            )  # fmt: skip
            entry["inspect_s"] = round(insp_s, 1)
            entry.update(_score(truth, inspected, cls, match_m=match_m))
        except Exception as err:
            entry["error"] = _error(err)
        out["classes"][cls] = entry
    return out


def _error(err: BaseException) -> str:
    last = traceback.extract_tb(err.__traceback__)[-1:] if err.__traceback__ else []
    where = f" ({last[0].filename.rsplit('/', 1)[-1]}:{last[0].lineno})" if last else ""
    return f"{type(err).__name__}: {err}{where}"[-2000:]


def _kinds(defects: list[dict[str, Any]]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for d in defects:
        counts[d["kind"]] = counts.get(d["kind"], 0) + 1
    return counts


def _defect_summary(d: dict[str, Any]) -> dict[str, Any]:
    return {
        "defect_id": d["defect_id"],
        "kind": d["kind"],
        "in_view": d["in_view"],
        "views": d["views"],
        "min_range_m": None if d["min_range_m"] is None else round(d["min_range_m"], 2),
        "width_mm": None if d.get("width_m") is None else round(1000 * d["width_m"], 2),
        "width_px_nearest": None if d["width_px"] is None else round(d["width_px"], 3),
        "length_m": None if d.get("length_m") is None else round(d["length_m"], 3),
        "area_m2": None if d.get("area_m2") is None else round(d["area_m2"], 3),
    }


# ----------------------------------------------------------------------------------------------
# truth: which defects the colour camera saw, and when


def _samples(defect: dict[str, Any]) -> np.ndarray:
    """(K, 3) world points along a crack's polyline (2 cm) or a polygon's outline (5 cm) and
    its centroid."""
    pts = np.asarray(defect["outline"], dtype=np.float64)
    closed = defect["kind"] != "crack" and len(pts) > 2
    step = 0.02 if defect["kind"] == "crack" else 0.05
    ring = np.vstack([pts, pts[:1]]) if closed else pts
    out = [ring[:1]]
    for a, b in itertools.pairwise(ring):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    if closed:
        out.append(pts.mean(axis=0, keepdims=True))
    return np.vstack(out)


def _truth(sim: Path) -> dict[str, Any]:
    """The truth's defects, each with the colour frames that saw it (see the module doc)."""
    from anomap.core.trajectory import interpolate_poses
    from anomap.core.transforms import invert_T
    from anomap.io.recording import open_recording
    from anomap.io.trajectory import read_tum
    from anomap.rig.model import load_rig
    from anomap.rig.resolution import resolve_rig
    from anomap.sim.truth import read_mask

    defects: list[dict[str, Any]] = json.loads((sim / "truth" / "defects.json").read_text())
    rig = load_rig(sim / "rig.yaml")
    with open_recording(sim / "recording") as rec:
        cams = [s for s in resolve_rig(rec, rig).sensors if s.kind == "rgb" and s.count > 0]
    if not cams or cams[0].camera is None or cams[0].T_base_sensor is None:
        msg = "the simulated rig has no resolved colour camera"
        raise RuntimeError(msg)
    cam = cams[0]
    camera, T_base_cam = cam.camera, cam.T_base_sensor
    assert camera is not None and T_base_cam is not None
    mask_dir = sim / "truth" / "masks" / cam.name
    if not mask_dir.is_dir():
        mask_dir = sim / "truth" / "masks" / "rgb"
    files = sorted(mask_dir.glob("*.png"), key=lambda f: int(f.stem))
    stamps = np.array([int(f.stem) for f in files], dtype=np.int64)
    truth_traj = read_tum(sim / "truth" / "trajectory.tum")
    T_world_base, ok = interpolate_poses(truth_traj, stamps)
    fx = float(camera.K[0, 0])
    samples = [_samples(d) for d in defects]
    seen: list[list[int]] = [[] for _ in defects]
    nearest: list[float | None] = [None for _ in defects]
    for i, f in enumerate(files):
        if not ok[i]:
            continue
        mask = read_mask(f)
        T_cam_world = invert_T(T_world_base[i] @ T_base_cam)
        for k, d in enumerate(defects):
            p = samples[k] @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
            rng_m = np.linalg.norm(p, axis=1)
            uv, valid = camera.project(p)
            valid = valid & (p[:, 2] > 0.05) & (rng_m <= MAX_RANGE_M)
            if valid.sum() < SEEN_FRACTION * len(p):
                continue
            u = np.clip(np.round(uv[valid, 0]).astype(int), 0, mask.shape[1] - 1)
            v = np.clip(np.round(uv[valid, 1]).astype(int), 0, mask.shape[0] - 1)
            hit = np.zeros(len(u), dtype=bool)
            for du in (-1, 0, 1):  # the outline lies on its object's surface: 3 x 3 px
                for dv in (-1, 0, 1):
                    uu = np.clip(u + du, 0, mask.shape[1] - 1)
                    vv = np.clip(v + dv, 0, mask.shape[0] - 1)
                    hit |= mask[vv, uu] == d["object_id"]
            if hit.sum() >= SEEN_FRACTION * len(p):
                seen[k].append(i)
                r = float(np.median(rng_m[valid][hit]))
                prev = nearest[k]
                nearest[k] = r if prev is None else min(r, prev)
    for k, d in enumerate(defects):
        d["views"] = len(seen[k])
        d["in_view"] = len(seen[k]) >= MIN_VIEWS
        d["ref_stamp_ns"] = int(stamps[seen[k][len(seen[k]) // 2]]) if seen[k] else None
        near = d["min_range_m"] = nearest[k]
        width = d.get("width_m")
        d["width_px"] = None if width is None or near is None else float(width) * fx / near
    return {
        "defects": defects,
        "frames": len(files),
        "truth_trajectory": truth_traj,
        "first_stamp_ns": int(stamps[0]) if len(stamps) else None,
    }


# ----------------------------------------------------------------------------------------------
# scoring


def _to_map(points: np.ndarray, M: np.ndarray) -> np.ndarray:
    return np.asarray(points @ M[:3, :3].T + M[:3, 3])


def _segments_distance(p: np.ndarray, pts: np.ndarray) -> float:
    """Distance of point ``p`` (3,) to the polyline ``pts`` (K, 3)."""
    if len(pts) == 1:
        return float(np.linalg.norm(p - pts[0]))
    a, b = pts[:-1], pts[1:]
    ab = b - a
    t = np.clip(
        np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0, 1
    )
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def _polygon_distance(p: np.ndarray, pts: np.ndarray) -> float:
    """Distance of ``p`` to the planar polygon ``pts`` (K, 3), its inside included."""
    ring = np.vstack([pts, pts[:1]])
    edge = _segments_distance(p, ring)
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    e1, e2, n = vt
    q = p - c
    x, y = float(q @ e1), float(q @ e2)
    px, py = (pts - c) @ e1, (pts - c) @ e2
    inside = False
    for i in range(len(pts)):  # ray casting in the polygon's plane
        j = i - 1
        if (py[i] > y) != (py[j] > y):
            cross = px[j] + (y - py[j]) * (px[i] - px[j]) / (py[i] - py[j])
            inside ^= x < cross
    return abs(float(q @ n)) if inside else edge


def _distance(centre: np.ndarray, outline_map: np.ndarray, kind: str) -> float:
    if kind == "crack" or len(outline_map) < 3:
        return _segments_distance(centre, outline_map)
    return _polygon_distance(centre, outline_map)


def _match(dist: np.ndarray, match_m: float) -> list[tuple[int, int]]:
    """One-to-one (finding, defect) pairs within ``match_m``, nearest first."""
    pairs: list[tuple[int, int]] = []
    used_f: set[int] = set()
    used_d: set[int] = set()
    order = np.argsort(dist, axis=None, kind="stable")
    for flat in order:
        i, j = np.unravel_index(int(flat), dist.shape)
        if dist[i, j] > match_m:
            break
        if int(i) in used_f or int(j) in used_d:
            continue
        pairs.append((int(i), int(j)))
        used_f.add(int(i))
        used_d.add(int(j))
    return pairs


def _ratio(num: int, den: int) -> float | None:
    return round(num / den, 4) if den else None


def _score(truth: dict[str, Any], inspected: Path, cls: str, *, match_m: float) -> dict[str, Any]:
    """The findings of class ``cls`` in ``inspected`` against the truth (see the module doc)."""
    from anomap.core.trajectory import interpolate_poses
    from anomap.core.transforms import invert_T
    from anomap.io.trajectory import read_tum

    doc = json.loads((inspected / "findings.json").read_text())
    findings = [
        f for f in doc["findings"] if f.get("kind") == "defect" and f.get("defect_class") == cls
    ]
    est = read_tum(inspected / "trajectory.tum")
    defects = truth["defects"]

    def T_map_world(stamp: int | None) -> np.ndarray:
        """The inspection's map frame from the truth's at ``stamp`` (clipped into the
        estimated trajectory's span)."""
        first, last = int(est.stamps_ns[0]), int(est.stamps_ns[-1])
        t = np.array([first if stamp is None else min(max(stamp, first), last)], np.int64)
        T_est, ok_e = interpolate_poses(est, t)
        T_true, ok_t = interpolate_poses(truth["truth_trajectory"], t)
        if not (ok_e[0] and ok_t[0]):
            msg = f"no estimated or true pose at {int(t[0])} ns"
            raise RuntimeError(msg)
        return np.asarray(T_est[0] @ invert_T(T_true[0]))

    outlines = [
        _to_map(np.asarray(d["outline"], dtype=np.float64), T_map_world(d["ref_stamp_ns"]))
        for d in defects
    ]
    centres = [np.asarray(f["center"], dtype=np.float64) for f in findings]
    dist = np.array(
        [
            [_distance(c, o, d["kind"]) for o, d in zip(outlines, defects, strict=True)]
            for c in centres
        ]
    ).reshape(len(centres), len(defects))
    same = np.array([d["kind"] == cls for d in defects], dtype=bool)
    in_view = np.array([d["in_view"] for d in defects], dtype=bool)
    confident = np.array([not f.get("low_confidence", False) for f in findings], dtype=bool)

    def figures(rows: np.ndarray) -> dict[str, Any]:
        d_same = np.where(same[None, :], dist[rows], np.inf)
        pairs = _match(d_same, match_m)
        tp = len(pairs)
        tp_in_view = sum(1 for _, j in pairs if in_view[j])
        n_true = int((same & in_view).sum())
        return {
            "n_found": int(rows.size),
            "tp": tp,
            "tp_in_view": tp_in_view,
            "precision": _ratio(tp, int(rows.size)),
            "recall": _ratio(tp_in_view, n_true),
            "findings_near_a_true_defect": int((d_same <= match_m).any(axis=1).sum())
            if rows.size
            else 0,
            "matched": [
                {
                    "finding_id": findings[int(rows[i])]["id"],
                    "defect_id": defects[j]["defect_id"],
                    "distance_m": round(float(d_same[i, j]), 3),
                }
                for i, j in pairs
            ],
        }

    every = np.arange(len(findings))
    all_fig = figures(every)
    conf_fig = figures(every[confident])
    other: dict[str, int] = {}
    for i in range(len(findings)):
        near = [
            defects[j]["kind"] for j in range(len(defects)) if not same[j] and dist[i, j] <= match_m
        ]
        for kind in set(near):
            other[kind] = other.get(kind, 0) + 1
    return {
        "n_true": int((same & in_view).sum()),
        "n_true_in_scene": int(same.sum()),
        "n_found": all_fig["n_found"],
        "n_found_confident": conf_fig["n_found"],
        "tp": all_fig["tp"],
        "tp_in_view": all_fig["tp_in_view"],
        "precision": all_fig["precision"],
        "recall": all_fig["recall"],
        "confident": {k: conf_fig[k] for k in ("tp", "tp_in_view", "precision", "recall")},
        "findings_near_a_true_defect": all_fig["findings_near_a_true_defect"],
        "on_other_defects": other,
        "matched": all_fig["matched"],
    }


# ----------------------------------------------------------------------------------------------
# the table


def _table(results: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per run and class, then one per class over the runs that did not fail."""
    rows: list[dict[str, Any]] = []
    for scene, r in results.items():
        for cls in CLASSES.values():
            e = r.get("classes", {}).get(cls, {})
            err = r.get("error") or e.get("error")
            rows.append(
                {
                    "scene": scene,
                    "class": cls,
                    "n_true": e.get("n_true"),
                    "n_found": e.get("n_found"),
                    "n_found_confident": e.get("n_found_confident"),
                    "tp": e.get("tp"),
                    "tp_in_view": e.get("tp_in_view"),
                    "tp_confident": e.get("confident", {}).get("tp"),
                    "tp_confident_in_view": e.get("confident", {}).get("tp_in_view"),
                    "precision": e.get("precision"),
                    "recall": e.get("recall"),
                    "precision_confident": e.get("confident", {}).get("precision"),
                    "recall_confident": e.get("confident", {}).get("recall"),
                    "error": err,
                }
            )
    for cls in CLASSES.values():
        ok = [r for r in rows if r["class"] == cls and not r["error"]]
        keys = ("n_true", "n_found", "n_found_confident", "tp", "tp_in_view")
        total = {k: sum(r[k] for r in ok) for k in (*keys, "tp_confident", "tp_confident_in_view")}
        rows.append(
            {
                "scene": f"all {len(ok)} runs",
                "class": cls,
                **total,
                "precision": _ratio(total["tp"], total["n_found"]),
                "recall": _ratio(total["tp_in_view"], total["n_true"]),
                "precision_confident": _ratio(total["tp_confident"], total["n_found_confident"]),
                "recall_confident": _ratio(total["tp_confident_in_view"], total["n_true"]),
                "error": None,
            }
        )
    return rows


def _markdown(rows: list[dict[str, Any]]) -> str:
    def cell(v: Any) -> str:
        if v is None:
            return "–"
        return f"{v:.2f}" if isinstance(v, float) else str(v)

    lines = [
        "| scene | class | n true | n found (confident) | TP | precision | recall "
        "| precision / recall, confident only |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        if r["error"]:
            why = " ".join(str(r["error"]).split()).replace("|", "/")[:100]
            lines.append(f"| {r['scene']} | {r['class']} | failed: {why} ||||||")
            continue
        lines.append(
            f"| {r['scene']} | {r['class']} | {cell(r['n_true'])} | {cell(r['n_found'])} "
            f"({cell(r['n_found_confident'])}) | {cell(r['tp'])} | {cell(r['precision'])} "
            f"| {cell(r['recall'])} | {cell(r['precision_confident'])} / "
            f"{cell(r['recall_confident'])} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
