"""The STF-Inspector data collection protocol, reproduced with the simulator
(``anomap change dataset``).

STF-Inspector (Sec. 2.2) collects 127 samples of one plenum site, 58 for training and
69 for testing, each labelled with the multi-label vector (structure deformation, water
leakage): classes 00 (normal), 10 (deformation: a steel element displaced by 10–20 mm or
40–50 mm, or a foreign object such as an extra steel bar), 01 (leakage: partial wetting or
saturation) and 11 (both). Between captures the AGV is shifted at random, and every sample
records its own ambient temperature and humidity (Eq. 6). Each test sample is compared with
N "normal i" baselines of the same site (Eq. 4–5).

Here every baseline and sample is one inspection state of the simulator's ``plenum`` scene of
one ``seed`` (the same site): state ``k`` brings its own ambient nuisance (±1 °C, ±5 % RH),
per-object thermal drift, random AGV shifts before each capture (stop_and_capture) and a start
time k weeks after the first; the faults of a sample are chosen from its class. One folder per
inspection, exactly what ``anomap sim`` writes for one inspection (``recording``, ``rig.yaml``,
``truth/``, ``config.resolved.yaml``) plus ``sample.yaml`` (state, faults, labels, ambient, fault
visibility, timings)::

    OUT/baselines/b00 ... b{N-1}        fault-free states 0 .. N-1
    OUT/samples/s000 ... s{M-1}         states N .. N+M-1, train first, then test
    OUT/protocol.yaml                   seed, scale, class counts, per-sample timings
    OUT/dataset.yaml                    written last (atomically), when every sample is complete

``dataset.yaml``::

    baselines: [baselines/b00, ...]
    samples:
      - {recording: samples/s000, split: train, labels: {deformation: 1, leakage: 0}}

Class counts. The seed's Fig. 4 (the class histogram) is an image; its text gives the test
set's rates, from which the counts follow exactly: deformation TP 93.55 % = 29/31 and FP
2.63 % = 1/38 (Table 6), leakage TP 91.43 % = 32/35 and the absolute-difference FP 5.88 % =
2/34 (Table 7): 31 deformation and 35 leakage positives among 69. The split of the 11 class is
not in the text; 16 makes the four classes as even as the seed says they are ("balanced
distribution"): test 00/10/01/11 = 19/15/19/16. The training set (58) takes the same
proportions: 16/13/16/13. Other sizes are allocated by largest remainder.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from anomap.config.loading import load_model, read_yaml
from anomap.errors import InputError
from anomap.io.atomic import staged_output_dir
from anomap.io.yamlfile import save_yaml
from anomap.sim.simulate import SimConfig, plan_inspection, resolve_config, write_inspection
from anomap.sim.truth import read_mask

Split = Literal["train", "test", "baseline"]
ClassCode = Literal["00", "10", "01", "11"]
ProgressCallback = Callable[[int, int | None], None]

#: STF-Inspector Tables 5–7: the test set's class counts (module docstring).
SEED_TEST_COUNTS: Mapping[str, int] = {"00": 19, "10": 15, "01": 19, "11": 16}
#: The training set (58 samples) in the test set's proportions.
SEED_TRAIN_COUNTS: Mapping[str, int] = {"00": 16, "10": 13, "01": 16, "11": 13}
#: STF-Inspector Sec. 2.2: displaced steel (small 10–20 mm, large 40–50 mm), foreign objects.
DEFORMATION_FAULTS: tuple[str, ...] = ("displacement_small", "displacement_large", "foreign_object")
#: STF-Inspector Sec. 2.2: localized partial wetting, complete surface saturation.
LEAK_FAULTS: tuple[str, ...] = ("water_leak_partial", "water_leak_saturated")
SCENE = "plenum"
SAMPLE_FILE = "sample.yaml"


@dataclass(frozen=True, slots=True)
class SamplePlan:
    """One inspection of the dataset: ``name`` its folder relative to the dataset root,
    ``state`` the simulator state (nuisance, shifts, start time), ``faults`` the fault kinds."""

    name: str
    split: Split
    state: int
    faults: tuple[str, ...]
    deformation: int
    leakage: int

    @property
    def class_code(self) -> str:
        return f"{self.deformation}{self.leakage}"


@dataclass(frozen=True, slots=True)
class SampleResult:
    """A sample on disk: its plan and what generating it cost (read from its sample.yaml when
    it was already there: ``skipped``)."""

    plan: SamplePlan
    folder: Path
    wall_s: float
    cpu_s: float
    skipped: bool


@dataclass(frozen=True, slots=True)
class ChangeDataset:
    """What :func:`make_change_dataset` wrote: ``dataset_yaml`` and every sample."""

    root: Path
    dataset_yaml: Path
    samples: tuple[SampleResult, ...]

    def generated(self) -> tuple[SampleResult, ...]:
        return tuple(s for s in self.samples if not s.skipped)

    def lines(self) -> list[str]:
        made = self.generated()
        out = [f"{len(self.samples)} inspections in {self.root} ({len(made)} generated now)"]
        if made:
            wall = np.array([s.wall_s for s in made])
            cpu = np.array([s.cpu_s for s in made])
            out.append(
                f"  per inspection: {np.median(wall):.1f} s wall (median), "
                f"{np.median(cpu):.1f} s CPU"
            )
        out.append(f"  {self.dataset_yaml}")
        return out


# ----------------------------------------------------------------------------------------------
# planning (pure)


def class_counts(n: int, *, split: Literal["train", "test"]) -> dict[str, int]:
    """Samples per class 00/10/01/11 for a split of ``n`` samples: the seed's counts for 58/69,
    else the seed's proportions by largest remainder (every class at least once when n ≥ 4)."""
    base = SEED_TRAIN_COUNTS if split == "train" else SEED_TEST_COUNTS
    total = sum(base.values())
    if n == total:
        return dict(base)
    quota = {c: n * k / total for c, k in base.items()}
    counts = {c: math.floor(q) for c, q in quota.items()}
    order = sorted(base, key=lambda c: (counts[c] - quota[c], list(base).index(c)))
    for c in order[: n - sum(counts.values())]:
        counts[c] += 1
    if n >= 4:
        # a tiny split keeps one sample of each class (take from the largest)
        for c in base:
            if counts[c] == 0:
                big = max(counts, key=lambda k: counts[k])
                counts[big] -= 1
                counts[c] += 1
    return counts


def plan_dataset(*, n_train: int, n_test: int, n_baselines: int, seed: int = 0) -> list[SamplePlan]:
    """The baselines (states 0..N-1, no faults) and the samples (states N.., train then test),
    classes shuffled within each split by ``seed``; fault kinds cycle within each class so
    small/large displacement, foreign object and partial/saturated leaks appear evenly."""
    if n_baselines < 1:
        msg = (
            "n_baselines must be >= 1 (the seed compares with N normal inspections), "
            f"got {n_baselines}"
        )
        raise InputError(msg)
    if n_train < 0 or n_test < 0 or n_train + n_test < 1:
        msg = f"need at least one sample; got n_train={n_train}, n_test={n_test}"
        raise InputError(msg)
    plans = [SamplePlan(f"baselines/b{i:02d}", "baseline", i, (), 0, 0) for i in range(n_baselines)]
    rng = np.random.default_rng([seed, 2000])
    deform_k = leak_k = 0
    index = 0
    for split, n in (("train", n_train), ("test", n_test)):
        counts = class_counts(n, split=split)  # type: ignore[arg-type]
        codes = [c for c, k in counts.items() for _ in range(k)]
        for j in rng.permutation(len(codes)).tolist():
            code = codes[j]
            faults: list[str] = []
            if code[0] == "1":
                faults.append(DEFORMATION_FAULTS[deform_k % len(DEFORMATION_FAULTS)])
                deform_k += 1
            if code[1] == "1":
                faults.append(LEAK_FAULTS[leak_k % len(LEAK_FAULTS)])
                leak_k += 1
            plans.append(
                SamplePlan(
                    f"samples/s{index:03d}",
                    split,  # type: ignore[arg-type]
                    n_baselines + index,
                    tuple(faults),
                    int(code[0]),
                    int(code[1]),
                )
            )
            index += 1
    return plans


def dataset_yaml_dict(plans: Sequence[SamplePlan]) -> dict[str, Any]:
    """The content of ``dataset.yaml`` (module docstring)."""
    return {
        "baselines": [p.name for p in plans if p.split == "baseline"],
        "samples": [
            {
                "recording": p.name,
                "split": p.split,
                "labels": {"deformation": p.deformation, "leakage": p.leakage},
            }
            for p in plans
            if p.split != "baseline"
        ],
    }


def _plan_record(plan: SamplePlan) -> dict[str, Any]:
    return {
        "name": plan.name,
        "split": plan.split,
        "state": plan.state,
        "faults": list(plan.faults),
        "labels": {"deformation": plan.deformation, "leakage": plan.leakage},
    }


# ----------------------------------------------------------------------------------------------
# one sample (runs in a worker process)


def _sample_complete(
    folder: Path, plan: SamplePlan, sim: Mapping[str, Any]
) -> dict[str, Any] | None:
    """The ``sample.yaml`` of ``folder`` when it holds this very sample (same state, faults,
    simulator settings), None when there is none; InputError when it holds another one (a
    dataset made with other options)."""
    marker = folder / SAMPLE_FILE
    if not marker.is_file():
        return None
    data = read_yaml(marker) or {}
    same = (
        data.get("plan") == _plan_record(plan)
        and data.get("sim", {}).get("seed") == sim["seed"]
        and data.get("sim", {}).get("scale") == sim["scale"]
        and data.get("sim", {}).get("format") == sim["format"]
        # samples of the first runs recorded no platform settings: they used the defaults
        and data.get("sim", {}).get("platform_params", sim["platform_params"])
        == sim["platform_params"]
    )
    if not same:
        msg = (
            f"{folder} holds a sample made with other options (seed, scale, format or class "
            f"plan); remove {folder.parent.parent} or choose another output folder"
        )
        raise InputError(msg)
    return dict(data)


def _fault_visibility(truth: Path, object_ids: Sequence[int]) -> dict[str, dict[str, int]]:
    """Pixels of each faulted object in every camera's masks (summed over the captures): a
    label whose object no camera saw cannot be learned; the counts let a user check."""
    out: dict[str, dict[str, int]] = {str(i): {} for i in object_ids}
    masks = truth / "masks"
    if not masks.is_dir() or not object_ids:
        return out
    for sensor in sorted(p for p in masks.iterdir() if p.is_dir()):
        totals = dict.fromkeys(object_ids, 0)
        for png in sorted(sensor.glob("*.png")):
            m = read_mask(png)
            for i in object_ids:
                totals[i] += int(np.count_nonzero(m == i))
        for i in object_ids:
            out[str(i)][sensor.name] = totals[i]
    return out


def _write_sample(root: str, record: dict[str, Any], sim: dict[str, Any]) -> tuple[float, float]:
    """Simulate one sample into a staging folder beside its final place, then rename it there
    (a reader never sees a half sample; a crash leaves only a ``.partial`` folder)."""
    t0, c0 = time.monotonic(), time.process_time()
    plan = SamplePlan(
        record["name"],
        record["split"],
        int(record["state"]),
        tuple(record["faults"]),
        int(record["labels"]["deformation"]),
        int(record["labels"]["leakage"]),
    )
    final = Path(root) / plan.name
    # an incomplete sample left at ``final`` by an earlier run is replaced
    with staged_output_dir(final) as staging:
        config = SimConfig.model_validate(sim)
        # the engine's own planning: scene state, platform shifts and rig of this state
        inspection = plan_inspection(config, plan.state, plan.faults)
        write_inspection(inspection, staging)
        save_yaml(
            staging / "config.resolved.yaml",
            config.model_copy(update={"faults": plan.faults}).model_dump(mode="json"),
            header=f"# anomap change dataset: SimConfig of state {plan.state} (one inspection)",
        )
        scene = inspection.scene
        fault_ids = [int(f.object_id) for f in scene.faults]
        wall_s = time.monotonic() - t0
        cpu_s = time.process_time() - c0
        save_yaml(
            staging / SAMPLE_FILE,
            {
                "plan": _plan_record(plan),
                "sim": {
                    "seed": sim["seed"],
                    "scale": sim["scale"],
                    "format": sim["format"],
                    "platform_params": sim["platform_params"],
                },
                "ambient": {
                    "temperature_c": float(scene.ambient_temperature_c),
                    "humidity": float(scene.ambient_humidity),
                },
                "fault_pixels": _fault_visibility(staging / "truth", fault_ids),
                "wall_s": round(wall_s, 3),
                "cpu_s": round(cpu_s, 3),
            },
            header="# anomap change dataset: one sample (docs/change-data.md)",
        )
    return wall_s, cpu_s


def _pin_worker(cores: list[int], counter: Any) -> None:
    """Pin worker k to one core: the simulator then runs its pixel blocks on one thread
    (sim/_parallel.workers() reads the affinity), and two processes share two cores without
    four threads fighting over them."""
    with counter.get_lock():
        k = counter.value
        counter.value += 1
    if hasattr(os, "sched_setaffinity") and cores:
        os.sched_setaffinity(0, {cores[k % len(cores)]})


def _read_sample(folder: Path) -> dict[str, Any]:

    data = read_yaml(folder / SAMPLE_FILE)
    return dict(data) if isinstance(data, dict) else {}


def unseen_faults(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Samples whose faulted object no camera saw in any capture (``fault_pixels`` all 0): the
    scene may place a fault behind other objects; such a label cannot be learned from images.
    records: the samples' ``sample.yaml`` contents."""
    out = []
    for rec in records:
        for object_id, counts in (rec.get("fault_pixels") or {}).items():
            if not any(int(v) > 0 for v in (counts or {}).values()):
                plan = rec.get("plan", {})
                out.append(
                    {
                        "sample": plan.get("name"),
                        "object_id": int(object_id),
                        "faults": plan.get("faults"),
                    }
                )
    return out


def _timing(records: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    wall = np.array([float(r.get("wall_s", np.nan)) for r in records])
    cpu = np.array([float(r.get("cpu_s", np.nan)) for r in records])
    ok = np.isfinite(wall) & np.isfinite(cpu)
    if not ok.any():
        return {"wall_median": None, "cpu_median": None, "cpu_total": None}
    return {
        "wall_median": round(float(np.median(wall[ok])), 2),
        "wall_max": round(float(np.max(wall[ok])), 2),
        "cpu_median": round(float(np.median(cpu[ok])), 2),
        "cpu_total": round(float(np.sum(cpu[ok])), 1),
    }


# ----------------------------------------------------------------------------------------------
# orchestration


def make_change_dataset(
    out_dir: Path | str,
    *,
    n_train: int = 58,
    n_test: int = 69,
    n_baselines: int = 3,
    seed: int = 0,
    scale: float = 1.0,
    format: str = "ros2-sqlite3",
    platform: Mapping[str, Any] | None = None,
    workers: int = 2,
    progress: ProgressCallback | None = None,
) -> ChangeDataset:
    """Simulate the STF-Inspector protocol into ``out_dir`` (module docstring) and return it.

    seed: the site (every inspection is of the same plenum); scale: image resolution factor
    (1: the seed's 1920×1080 colour, 640×480 depth, 160×120 thermal, Table 1); platform:
    stop_and_capture settings over the scene's (PlatformConfig fields, e.g. ``dwell_s``,
    ``captures_per_point``; default: 8 angles, 2 s dwell); workers:
    processes (≤ the cores this process may use), one core each. Resumable: samples already
    complete are kept, stale ``.partial`` folders removed; ``dataset.yaml`` is written (atomically)
    only when every sample is there. progress: called with (inspections done, total).
    Raises InputError for bad sizes or when ``out_dir`` holds a dataset made with other options.
    """
    import multiprocessing

    root = Path(out_dir)
    plans = plan_dataset(n_train=n_train, n_test=n_test, n_baselines=n_baselines, seed=seed)
    data: dict[str, Any] = {"scene": SCENE, "seed": seed, "scale": scale, "format": format}
    if platform:
        data["platform_params"] = dict(platform)
    config = resolve_config(
        load_model(SimConfig, data, source="anomap change dataset", error=InputError)
    )
    sim = config.model_dump(mode="json")
    root.mkdir(parents=True, exist_ok=True)
    for sub in ("baselines", "samples"):
        for stale in (root / sub).glob(".*.partial-*") if (root / sub).is_dir() else ():
            shutil.rmtree(stale, ignore_errors=True)

    # 1. what is already there
    results: dict[str, SampleResult] = {}
    todo: list[SamplePlan] = []
    for plan in plans:
        folder = root / plan.name
        done = _sample_complete(folder, plan, sim)
        if done is not None:
            wall, cpu = float(done.get("wall_s", 0.0)), float(done.get("cpu_s", 0.0))
            results[plan.name] = SampleResult(plan, folder, wall, cpu, True)
        else:
            todo.append(plan)
    total = len(plans)

    def report() -> None:
        if progress is not None:
            progress(len(results), total)

    report()
    # 2. the rest, on up to `workers` processes pinned to one core each
    try:
        cores = sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = list(range(os.cpu_count() or 1))
    n_proc = max(1, min(workers, len(cores), len(todo)))
    if todo and n_proc == 1:
        for plan in todo:
            wall, cpu = _write_sample(str(root), _plan_record(plan), sim)
            results[plan.name] = SampleResult(plan, root / plan.name, wall, cpu, False)
            report()
    elif todo:
        ctx = multiprocessing.get_context("spawn")
        counter = ctx.Value("i", 0)
        with ProcessPoolExecutor(
            max_workers=n_proc, mp_context=ctx, initializer=_pin_worker, initargs=(cores, counter)
        ) as pool:
            pending: dict[Future[tuple[float, float]], SamplePlan] = {
                pool.submit(_write_sample, str(root), _plan_record(p), sim): p for p in todo
            }
            try:
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        plan = pending.pop(fut)
                        wall, cpu = fut.result()
                        results[plan.name] = SampleResult(plan, root / plan.name, wall, cpu, False)
                        report()
            except BaseException:
                for fut in pending:
                    fut.cancel()
                raise

    # 3. the protocol's facts and timings, then the index (last: its presence means complete)
    ordered = tuple(results[p.name] for p in plans)
    records = [_read_sample(root / p.name) for p in plans]
    save_yaml(
        root / "protocol.yaml",
        {
            "scene": SCENE,
            "seed": seed,
            "scale": scale,
            "format": config.format,
            "n_baselines": n_baselines,
            "class_counts": {
                "train": class_counts(n_train, split="train") if n_train else {},
                "test": class_counts(n_test, split="test") if n_test else {},
            },
            "timing_s": _timing(records),
            "unseen_faults": unseen_faults(records),
            "samples": [
                {
                    **_plan_record(r.plan),
                    "ambient": rec.get("ambient"),
                    "fault_pixels": rec.get("fault_pixels"),
                    "wall_s": round(r.wall_s, 3),
                    "cpu_s": round(r.cpu_s, 3),
                }
                for r, rec in zip(ordered, records, strict=True)
            ],
        },
        header="# anomap change dataset: protocol and timings of this run (docs/change-data.md)",
    )
    dataset_yaml = save_yaml(
        root / "dataset.yaml",
        dataset_yaml_dict(plans),
        header="# anomap change dataset (STF-Inspector Sec. 2.2); paths relative to this file",
    )
    return ChangeDataset(root, dataset_yaml, ordered)


__all__ = [
    "DEFORMATION_FAULTS",
    "LEAK_FAULTS",
    "SEED_TEST_COUNTS",
    "SEED_TRAIN_COUNTS",
    "ChangeDataset",
    "SamplePlan",
    "SampleResult",
    "class_counts",
    "dataset_yaml_dict",
    "make_change_dataset",
    "plan_dataset",
    "unseen_faults",
]
