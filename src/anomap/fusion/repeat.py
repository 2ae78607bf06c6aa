"""Repeatability across repeated runs of one route (TA-Mapping Sec. 5.4: five missions).

The seed repeats its inspection five times and compares where the maxima of each modality lie
and how large they are (Fig. 14: thermal maxima on the test board every time; acoustic maxima on
the leaking actuator only 2 of 5 times). Here the findings of the runs are associated by their
centers (each run's findings matched to the running mean centers of the associations so far by
minimum total distance, Hungarian, pairs farther than ``radius_m`` refused; the rest start new
associations), and each associated finding gets, per modality, the spread of its peak location
and of its peak value:

* ``std_m``: sqrt(Σ |p_i − p̄|² / (n − 1)), the sample standard deviation of the 3-D location
  (0 for a single run), with the per-axis sample standard deviations beside it;
* ``max_deviation_m``: max |p_i − p̄|, the worst run's distance from the mean;
* the value's mean, sample standard deviation, minimum and maximum.

``maxima`` says, per modality and run, which associated finding holds that run's highest peak
(the seed's question "was the maximum on the right asset?").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from anomap.core.findings import MODALITIES, UNITS, Finding, Modality
from anomap.errors import InputError

Vec3 = tuple[float, float, float]


def _xyz(a: Any) -> Vec3:
    x, y, z = (float(v) for v in np.asarray(a, dtype=np.float64).reshape(3))
    return x, y, z


@dataclass(frozen=True)
class Spread:
    """Spread of a location (and a value) over the runs that have it (module docstring)."""

    runs: int
    mean_m: Vec3
    std_m: float
    axis_std_m: Vec3
    max_deviation_m: float
    value_mean: float | None = None
    value_std: float | None = None
    value_min: float | None = None
    value_max: float | None = None
    unit: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "runs": self.runs,
            "mean": list(self.mean_m),
            "std_m": self.std_m,
            "axis_std_m": list(self.axis_std_m),
            "max_deviation_m": self.max_deviation_m,
            "value_mean": self.value_mean,
            "value_std": self.value_std,
            "value_min": self.value_min,
            "value_max": self.value_max,
            "unit": self.unit,
        }


def spread(positions: Any, values: Any | None = None, *, unit: str | None = None) -> Spread:
    """The spread of (n, 3) positions, and of (n,) values if given (module docstring)."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    if n == 0:
        msg = "a spread needs at least one run"
        raise InputError(msg)
    mean = p.mean(axis=0)
    dev = np.linalg.norm(p - mean, axis=1)
    ddof = 1 if n > 1 else 0
    std = float(np.sqrt(np.sum(dev**2) / (n - ddof))) if n > 1 else 0.0
    axis = p.std(axis=0, ddof=ddof) if n > 1 else np.zeros(3)
    out = Spread(n, _xyz(mean), std, _xyz(axis), float(dev.max()))
    if values is None:
        return out
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    return Spread(
        n,
        out.mean_m,
        out.std_m,
        out.axis_std_m,
        out.max_deviation_m,
        float(v.mean()),
        float(v.std(ddof=1)) if n > 1 else 0.0,
        float(v.min()),
        float(v.max()),
        unit,
    )


@dataclass(frozen=True)
class RepeatedFinding:
    """One place found across runs.

    id: 1, 2, ... (most often found first); finding_ids / levels: per run, the finding's id and
    level in that run (None where it was not found); modalities: those it held in any run;
    center: the spread of its centers; peaks: per modality, the spread of its peak location and
    value over the runs whose finding held that modality.
    """

    id: int
    finding_ids: tuple[int | None, ...]
    levels: tuple[str | None, ...]
    modalities: tuple[Modality, ...]
    center: Spread
    peaks: tuple[tuple[Modality, Spread], ...]

    @property
    def found(self) -> int:
        return sum(1 for f in self.finding_ids if f is not None)

    def peak(self, modality: Modality) -> Spread | None:
        return next((s for m, s in self.peaks if m == modality), None)

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "found": self.found,
            "runs": len(self.finding_ids),
            "finding_ids": list(self.finding_ids),
            "levels": list(self.levels),
            "modalities": list(self.modalities),
            "center": self.center.to_json(),
            "peak": {m: s.to_json() for m, s in self.peaks},
        }


@dataclass(frozen=True)
class RepeatReport:
    """Repeatability of findings over ``runs`` (names, e.g. the output folders).

    maxima: per modality, for each run, the id of the repeated finding holding that run's
    highest peak of the modality (None: the run has no finding with it).
    """

    runs: tuple[str, ...]
    radius_m: float
    findings: tuple[RepeatedFinding, ...]
    maxima: tuple[tuple[Modality, tuple[int | None, ...]], ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "runs": list(self.runs),
            "association_radius_m": self.radius_m,
            "findings": [f.to_json() for f in self.findings],
            "maxima": {m: list(ids) for m, ids in self.maxima},
        }


def associate_runs(centers: Sequence[Any], *, radius_m: float) -> list[list[tuple[int, int]]]:
    """Associations of findings across runs by their centers (module docstring).

    centers: per run, a (k_r, 3) array of finding centers. Returns a list of associations, each
    a list of (run index, finding index) with at most one finding per run, in order of
    creation.
    """
    from scipy.optimize import linear_sum_assignment

    tracks: list[list[tuple[int, int]]] = []
    sums: list[np.ndarray] = []
    for r, c in enumerate(centers):
        pts = np.asarray(c, dtype=np.float64).reshape(-1, 3)
        matched: set[int] = set()
        if tracks and len(pts):
            means = np.array([s / len(t) for s, t in zip(sums, tracks, strict=True)])
            cost = np.linalg.norm(means[:, None, :] - pts[None, :, :], axis=2)
            big = 1e6
            rows, cols = linear_sum_assignment(np.where(cost <= radius_m, cost, big))
            for i, j in zip(rows.tolist(), cols.tolist(), strict=True):
                if cost[i, j] <= radius_m:
                    tracks[i].append((r, j))
                    sums[i] = sums[i] + pts[j]
                    matched.add(j)
        for j in range(len(pts)):
            if j not in matched:
                tracks.append([(r, j)])
                sums.append(pts[j].copy())
    return tracks


def repeatability(
    runs: Sequence[Sequence[Finding]],
    *,
    names: Sequence[str] | None = None,
    radius_m: float = 0.5,
) -> RepeatReport:
    """Repeatability of the findings of repeated runs of one route (module docstring).

    runs: per run, its findings (e.g. read back from each run's findings.json); names: one
    label per run (default ``run 1``, ...); radius_m: association radius of centers.
    """
    if len(runs) < 2:
        msg = f"repeatability needs at least 2 runs of the route, got {len(runs)}"
        raise InputError(msg)
    labels = tuple(names) if names is not None else tuple(f"run {k + 1}" for k in range(len(runs)))
    if len(labels) != len(runs):
        msg = f"{len(labels)} names for {len(runs)} runs"
        raise InputError(msg)
    if radius_m <= 0:
        msg = f"association radius must be > 0 m, got {radius_m}"
        raise InputError(msg)
    tracks = associate_runs(
        [np.array([f.center_m for f in fs], dtype=np.float64).reshape(-1, 3) for fs in runs],
        radius_m=radius_m,
    )
    order = sorted(range(len(tracks)), key=lambda t: (-len(tracks[t]), t))
    out: list[RepeatedFinding] = []
    where: dict[tuple[int, int], int] = {}
    for new_id, t in enumerate(order, start=1):
        members = [(r, runs[r][j]) for r, j in tracks[t]]
        ids: list[int | None] = [None] * len(runs)
        levels: list[str | None] = [None] * len(runs)
        for r, f in members:
            ids[r] = f.id
            levels[r] = f.level
        for r, j in tracks[t]:
            where[(r, j)] = new_id
        peaks: list[tuple[Modality, Spread]] = []
        for m in MODALITIES:
            stats = [s for _, f in members if (s := f.stat(m)) is not None]
            if stats:
                peaks.append(
                    (
                        m,
                        spread(
                            [s.peak_position_m for s in stats],
                            [s.peak for s in stats],
                            unit=UNITS[m],
                        ),
                    )
                )
        out.append(
            RepeatedFinding(
                id=new_id,
                finding_ids=tuple(ids),
                levels=tuple(levels),
                modalities=tuple(m for m, _ in peaks),
                center=spread([f.center_m for _, f in members]),
                peaks=tuple(peaks),
            )
        )
    maxima: list[tuple[Modality, tuple[int | None, ...]]] = []
    for m in MODALITIES:
        per_run: list[int | None] = []
        for r, fs in enumerate(runs):
            best = [(s.peak, j) for j, f in enumerate(fs) if (s := f.stat(m)) is not None]
            per_run.append(where[(r, max(best)[1])] if best else None)
        if any(x is not None for x in per_run):
            maxima.append((m, tuple(per_run)))
    return RepeatReport(labels, float(radius_m), tuple(out), tuple(maxima))


def format_repeat_table(report: RepeatReport) -> str:
    """The report as a plain-text table: one row for each finding's center and one per
    modality (peak location spread, peak value mean ± std and range), then the maxima."""
    n = len(report.runs)
    lines = [
        f"repeatability over {n} runs (association radius {report.radius_m:.2f} m)",
        f"{'id':>3}  {'row':<8} {'found':>5}  {'x':>7} {'y':>7} {'z':>7}  {'std_m':>6} "
        f"{'maxdev_m':>8}  value",
    ]

    def row(fid: int, name: str, found: int, s: Spread) -> str:
        x, y, z = s.mean_m
        text = (
            f"{fid:>3}  {name:<8} {f'{found}/{n}':>5}  {x:7.2f} {y:7.2f} {z:7.2f}  "
            f"{s.std_m:6.3f} {s.max_deviation_m:8.3f}"
        )
        if s.value_mean is not None:
            text += (
                f"  {s.value_mean:.1f} ± {s.value_std or 0.0:.1f} {s.unit} "
                f"({s.value_min:.1f}–{s.value_max:.1f})"
            )
        return text

    for f in report.findings:
        lines.append(row(f.id, "center", f.found, f.center))
        for m, s in f.peaks:
            lines.append(row(f.id, m, s.runs, s))
    for m, ids in report.maxima:
        counts: dict[int, int] = {}
        for i in ids:
            if i is not None:
                counts[i] = counts.get(i, 0) + 1
        top = max(counts.items(), key=lambda kv: kv[1]) if counts else None
        shown = " ".join("-" if i is None else str(i) for i in ids)
        summary = f" ({top[1]}/{n} on finding {top[0]})" if top else ""
        lines.append(f"{m} maximum per run: {shown}{summary}")
    return "\n".join(lines) + "\n"
