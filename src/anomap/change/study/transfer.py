"""Where change detection loses without the simulator's truth masks (issue 16, "measure first").

For one simulated dataset (``simdata``) and a *variant* (a perturbation of its captures, or a
dataset simulated with other settings), each inspection is loaded once with its truth masks
and prepared twice: with the truth masks as the segmenter (``imported``) and with the
geometric segmenter (``geometric``, the truth only kept aside for scoring). Per stage:

- segmentation (:func:`segmentation_quality`): per capture, each truth instance against the
  predicted instance overlapping it most (IoU on the depth pixels with a return); how often a
  truth instance is split over several predicted ones or shares one with another (merged);
- association (:func:`association_quality`): each test object's baseline match against the
  truth: the majority truth id of the test object's pixels must be that of its match's;
- features (:func:`separability`): per feature the ROC AUC of its fault's label over all
  samples (0.5: no separation, 1: perfect; taken as max(AUC, 1 - AUC));
- classifier: the ``anomap`` and ``stf`` MLPs trained on the train split, P/R/F1 on the test.

Perturbations at analysis time (what the simulator has no switch for): ``depth_noise`` adds
Gaussian depth noise (σ = 0.5 % of the depth, a D435-class stereo camera's spec at 2 m is
≤ 2 %) and drops 10 % of the depth image in 8 x 8 pixel blocks; ``localisation`` moves every
capture's pose by an independent error (σ 2 cm per axis in x/y, 0.5° in yaw: AMCL on a
prebuilt map, the independent site of issue 16); ``netd`` adds white noise per thermal pixel
(4 x 4 depth pixels) so that the NETD is 0.15 K instead of the Lepton's 0.05 K. Each is
seeded by the inspection and the capture, so truth and geometric see the same perturbation.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.change.capture import Capture, load_captures
from anomap.change.config import (
    FEATURE_SETS,
    HEAD_FEATURES,
    ChangeConfig,
    SegmenterConfig,
)
from anomap.change.extract import PreparedInspection, prepare_inspection, sample_features
from anomap.change.features import FeatureVector
from anomap.change.model import OUTPUTS
from anomap.change.study.dataset import load_dataset
from anomap.change.study.evaluate import evaluate_variants

Perturb = Callable[[Capture, np.random.Generator], Capture]


# --- perturbations -------------------------------------------------------------------------------


def _replace(cap: Capture, **kw: Any) -> Capture:
    data = {
        name: getattr(cap, name)
        for name in (
            "stamp_ns",
            "depth_m",
            "depth_camera",
            "rays_z1",
            "T_map_cam",
            "thermal_c",
            "temperature_c",
            "humidity",
            "instance_mask",
            "instance_labels",
            "rgb",
            "rgb_camera",
            "T_map_rgb",
        )
    }
    data.update(kw)
    return Capture(**data)


def depth_noise(
    cap: Capture,
    rng: np.random.Generator,
    *,
    sigma_rel: float = 0.005,
    drop_fraction: float = 0.10,
    block_px: int = 8,
) -> Capture:
    """Gaussian depth noise (σ = sigma_rel x depth) and dropouts in blocks (module doc)."""
    d = cap.depth_m.astype(np.float32, copy=True)
    d += (rng.standard_normal(d.shape) * sigma_rel * np.nan_to_num(d)).astype(np.float32)
    h, w = d.shape
    bh, bw = -(-h // block_px), -(-w // block_px)
    drop = rng.random((bh, bw)) < drop_fraction
    full = np.repeat(np.repeat(drop, block_px, axis=0), block_px, axis=1)[:h, :w]
    d[full] = np.nan
    return _replace(cap, depth_m=d)


def localisation_error(
    cap: Capture, rng: np.random.Generator, *, sigma_m: float = 0.02, sigma_yaw_deg: float = 0.5
) -> Capture:
    """The capture's pose (and its colour camera's) moved by one random planar error."""
    dx, dy = rng.normal(0.0, sigma_m, 2)
    a = math.radians(float(rng.normal(0.0, sigma_yaw_deg)))
    E = np.eye(4)
    E[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    E[:2, 3] = [dx, dy]
    # about the camera's own position, so a yaw error does not swing it around the map origin
    p = cap.T_map_cam[:3, 3]
    about = np.eye(4)
    about[:3, 3] = p
    back = np.eye(4)
    back[:3, 3] = -p
    err = about @ E @ back
    rgb = None if cap.T_map_rgb is None else err @ cap.T_map_rgb
    return _replace(cap, T_map_cam=err @ cap.T_map_cam, T_map_rgb=rgb)


def thermal_netd(
    cap: Capture, rng: np.random.Generator, *, netd_k: float = 0.15, base_netd_k: float = 0.05
) -> Capture:
    """White noise per thermal pixel (4 x 4 depth pixels) raising the NETD to ``netd_k``."""
    t = cap.thermal_c.astype(np.float32, copy=True)
    h, w = t.shape
    extra = math.sqrt(max(netd_k**2 - base_netd_k**2, 0.0))
    n = rng.standard_normal((-(-h // 4), -(-w // 4))) * extra
    t += np.repeat(np.repeat(n, 4, axis=0), 4, axis=1)[:h, :w].astype(np.float32)
    return _replace(cap, thermal_c=t)


PERTURBATIONS: dict[str, Perturb] = {
    "depth_noise": depth_noise,
    "localisation": localisation_error,
    "netd": thermal_netd,
}


def perturbed(captures: Sequence[Capture], perturb: Perturb | None, key: str) -> list[Capture]:
    """The captures with ``perturb`` applied, seeded by ``key`` (the inspection) and index."""
    if perturb is None:
        return list(captures)
    seed = zlib.crc32(key.encode())
    return [perturb(c, np.random.default_rng([seed, k])) for k, c in enumerate(captures)]


# --- stage metrics -------------------------------------------------------------------------------


@dataclass
class SegmentationTally:
    """Truth instances over captures: IoU with the best predicted instance, splits, merges."""

    ious: list[float] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)
    split: int = 0
    merged: int = 0

    def add(
        self,
        truth: NDArray[np.integer[Any]],
        predicted: NDArray[np.integer[Any]],
        valid: NDArray[np.bool_],
        *,
        min_pixels: int = 200,
        share: float = 0.2,
    ) -> None:
        """One capture. truth/predicted: (H, W) ids (0: none); valid: pixels scored (depth
        return). A truth instance with ``min_pixels`` valid pixels counts; it is *split* when
        two or more predicted instances each hold ``share`` of it, *merged* when its best
        predicted instance has ``share`` of its own pixels from another truth instance."""
        t = np.asarray(truth)[valid].astype(np.int64)
        p = np.asarray(predicted)[valid].astype(np.int64)
        t_ids, t_n = np.unique(t[t > 0], return_counts=True)
        p_ids, p_n = np.unique(p[p > 0], return_counts=True)
        p_size = dict(zip(p_ids.tolist(), p_n.tolist(), strict=True))
        both = (t > 0) & (p > 0)
        pairs, n_pair = np.unique(t[both] * (1 << 32) + p[both], return_counts=True)
        by_truth: dict[int, list[tuple[int, int]]] = {}
        by_pred: dict[int, list[tuple[int, int]]] = {}
        for key, c in zip(pairs.tolist(), n_pair.tolist(), strict=True):
            ti, pi = key >> 32, key & 0xFFFFFFFF
            by_truth.setdefault(ti, []).append((pi, c))
            by_pred.setdefault(pi, []).append((ti, c))
        for ti, n in zip(t_ids.tolist(), t_n.tolist(), strict=True):
            if n < min_pixels:
                continue
            cands = by_truth.get(ti, [])
            best_iou, best_p = 0.0, 0
            for pi, c in cands:
                iou = c / (n + p_size[pi] - c)
                if iou > best_iou:
                    best_iou, best_p = iou, pi
            self.ious.append(best_iou)
            self.weights.append(float(n))
            if sum(1 for _, c in cands if c >= share * n) >= 2:
                self.split += 1
            if best_p:
                others = sum(c for tj, c in by_pred[best_p] if tj != ti)
                if others >= share * p_size[best_p]:
                    self.merged += 1

    def summary(self) -> dict[str, float | int]:
        n = len(self.ious)
        iou = np.asarray(self.ious)
        w = np.asarray(self.weights)
        return {
            "truth_instances": n,
            "mean_iou": float(iou.mean()) if n else math.nan,
            "pixel_weighted_iou": float((iou * w).sum() / w.sum()) if n else math.nan,
            "recall_iou50": float((iou >= 0.5).mean()) if n else math.nan,
            "split_fraction": self.split / n if n else math.nan,
            "merged_fraction": self.merged / n if n else math.nan,
        }


def majority_truth(
    predicted: Sequence[NDArray[np.integer[Any]]],
    truth: Sequence[NDArray[np.integer[Any]]],
    valid: Sequence[NDArray[np.bool_]],
) -> dict[int, int]:
    """Each predicted instance id (ids distinct over the captures) -> the truth id most of its
    valid pixels carry (0: mostly no truth object)."""
    counts: dict[tuple[int, int], int] = {}
    for p, t, v in zip(predicted, truth, valid, strict=True):
        pv = np.asarray(p)[v].astype(np.int64)
        tv = np.asarray(t)[v].astype(np.int64)
        on = pv > 0
        keys, c = np.unique(pv[on] * (1 << 32) + tv[on], return_counts=True)
        for key, n in zip(keys.tolist(), c.tolist(), strict=True):
            k = (key >> 32, key & 0xFFFFFFFF)
            counts[k] = counts.get(k, 0) + n
    best: dict[int, tuple[int, int]] = {}
    for (pi, ti), n in counts.items():
        if n > best.get(pi, (0, -1))[1]:
            best[pi] = (ti, n)
    return {pi: ti for pi, (ti, _) in best.items()}


@dataclass
class AssociationTally:
    """Test objects x baselines: matched to the right baseline object, a wrong one, none."""

    right: float = 0.0
    wrong: float = 0.0
    none: float = 0.0
    right_pts: float = 0.0
    total_pts: float = 0.0

    def add(self, outcome: str, points: int) -> None:
        setattr(self, outcome, getattr(self, outcome) + 1)
        self.total_pts += points
        if outcome == "right":
            self.right_pts += points

    def summary(self) -> dict[str, float]:
        n = self.right + self.wrong + self.none
        return {
            "pairs": n,
            "right_fraction": self.right / n if n else math.nan,
            "wrong_fraction": self.wrong / n if n else math.nan,
            "unmatched_fraction": self.none / n if n else math.nan,
            "right_point_weighted": self.right_pts / self.total_pts if self.total_pts else math.nan,
        }


def association_quality(
    tally: AssociationTally,
    test: PreparedInspection,
    test_truth: dict[int, int],
    baselines: Sequence[PreparedInspection],
    base_truth: Sequence[dict[int, int]],
    matches: dict[tuple[int, int], int],
    test_ids: Sequence[int],
) -> None:
    """Score each (baseline, test object): ``matches`` (baseline index, test id) -> baseline
    id. Right: the two objects' majority truth ids agree (and are an object); an unmatched
    object counts as right when its truth object is absent from that baseline (a foreign
    object), as none otherwise."""
    for i, _ in enumerate(baselines):
        present = set(base_truth[i].values())
        for tid in test_ids:
            pts = int(test.objects[tid].points.shape[0])
            truth_id = test_truth.get(tid, 0)
            bid = matches.get((i, tid))
            if bid is None:
                tally.add("right" if truth_id and truth_id not in present else "none", pts)
            elif truth_id and base_truth[i].get(bid, 0) == truth_id:
                tally.add("right", pts)
            else:
                tally.add("wrong", pts)


def roc_auc(values: NDArray[np.float64], labels: NDArray[np.integer[Any]]) -> float:
    """ROC AUC of ``values`` for ``labels`` (Mann-Whitney, ties halved); NaN values are
    replaced by the median; NaN without both classes."""
    v = np.asarray(values, dtype=np.float64)
    y = np.asarray(labels).astype(bool)
    if y.all() or not y.any():
        return math.nan
    if not np.isfinite(v).any():
        return 0.5
    v = np.where(np.isfinite(v), v, np.nanmedian(v[np.isfinite(v)]))
    pos, neg = v[y], v[~y]
    greater = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return float(greater / (pos.size * neg.size))


def separability(
    features: dict[str, FeatureVector], labels: dict[str, tuple[int, int]]
) -> dict[str, dict[str, float]]:
    """Per fault, per feature of its ``anomap`` head: max(AUC, 1 - AUC) over the samples."""
    keys = sorted(labels)
    out: dict[str, dict[str, float]] = {}
    for k, fault in enumerate(OUTPUTS):
        y = np.array([labels[s][k] for s in keys])
        out[fault] = {}
        for name in HEAD_FEATURES["anomap"][fault]:
            v = np.array([features[s].select((name,))[0] for s in keys], dtype=np.float64)
            auc = roc_auc(v, y)
            out[fault][name] = max(auc, 1 - auc) if math.isfinite(auc) else math.nan
    return out


# --- one variant ---------------------------------------------------------------------------------


MODES: dict[str, SegmenterConfig] = {
    "truth": SegmenterConfig(source="imported"),
    "geometric": SegmenterConfig(source="geometric"),
}


def _valid(c: Capture) -> NDArray[np.bool_]:
    return np.isfinite(c.depth_m)


def run_variant(
    dataset_yaml: Path | str,
    perturbation: str | None = None,
    *,
    modes: Sequence[str] = ("truth", "geometric"),
) -> dict[str, Any]:
    """Every stage's figures for one dataset and perturbation, per mode (module docstring)."""
    ds = load_dataset(Path(dataset_yaml))
    perturb = PERTURBATIONS[perturbation] if perturbation else None
    base_cfg = ChangeConfig()
    cfgs = {m: base_cfg.model_copy(update={"segmenter": MODES[m]}) for m in modes}

    def load(path: Path) -> list[Capture]:
        caps = load_captures(path, config=base_cfg.capture_settings, masks="truth")
        return perturbed(caps, perturb, path.name + str(path.parent.name))

    base_caps = [load(Path(b)) for b in ds.baselines]
    prepared: dict[str, list[PreparedInspection]] = {}
    base_truth: dict[str, list[dict[int, int]]] = {}
    seg = {m: SegmentationTally() for m in modes}
    assoc = {m: AssociationTally() for m in modes}
    for m in modes:
        prepared[m] = [
            prepare_inspection(c, cfgs[m], name=str(b))
            for c, b in zip(base_caps, ds.baselines, strict=True)
        ]
        base_truth[m] = []
        for caps, prep in zip(base_caps, prepared[m], strict=True):
            base_truth[m].append(_truth_of(prep, caps))
    features: dict[str, dict[str, FeatureVector]] = {m: {} for m in modes}
    labels: dict[str, tuple[int, int]] = {}
    for s in ds.samples:
        caps = load(Path(s.path))
        labels[s.key] = (s.deformation, s.leakage)
        for m in modes:
            test = prepare_inspection(caps, cfgs[m], name=s.key)
            if m != "truth":
                for c_seg, c_truth in zip(test.captures, caps, strict=True):
                    assert c_seg.instance_mask is not None and c_truth.instance_mask is not None
                    seg[m].add(c_truth.instance_mask, c_seg.instance_mask, _valid(c_truth))
            sf = sample_features(test, prepared[m], cfgs[m], keep_objects=True)
            features[m][s.key] = sf.features
            ac = cfgs[m].association
            test_ids = sorted(
                j
                for j, o in test.objects.items()
                if o.points.shape[0] >= ac.min_object_points
                or o.pixel_temperatures_c.size >= ac.min_object_pixels
            )
            matches = {
                (o.baseline, o.test_id): int(o.baseline_id)
                for o in sf.objects
                if o.baseline_id is not None
            }
            association_quality(
                assoc[m],
                test,
                _truth_of(test, caps),
                prepared[m],
                base_truth[m],
                matches,
                test_ids,
            )
    train = [(s.key, s.deformation, s.leakage) for s in ds.split("train")]
    test_split = [(s.key, s.deformation, s.leakage) for s in ds.split("test")]
    out: dict[str, Any] = {
        "dataset": str(dataset_yaml),
        "perturbation": perturbation,
        "n_baselines": len(ds.baselines),
        "n_train": len(train),
        "n_test": len(test_split),
    }
    for m in modes:
        res = evaluate_variants(
            train,
            test_split,
            features[m],
            variants={"anomap": FEATURE_SETS["anomap"], "stf": FEATURE_SETS["stf"]},
        )
        out[m] = {
            "segmentation": seg[m].summary() if m != "truth" else "truth masks",
            "association": assoc[m].summary(),
            "separability_auc": separability(features[m], labels),
            "objects_per_sample": float(
                np.mean([features[m][k].n_objects for k in labels]) if labels else 0.0
            ),
            "classifier": {
                name: {
                    f: {
                        "precision": r.confusion[f].precision,
                        "recall": r.confusion[f].recall,
                        "f1": r.confusion[f].f1,
                    }
                    for f in OUTPUTS
                }
                for name, r in res.items()
            },
        }
    return out


def _truth_of(prep: PreparedInspection, truth_caps: Sequence[Capture]) -> dict[int, int]:
    """The majority truth id of each prepared object (its captures' masks vs the truth)."""
    pred = [c.instance_mask for c in prep.captures]
    truth = [c.instance_mask for c in truth_caps]
    if any(p is None for p in pred) or any(t is None for t in truth):
        return {}
    return majority_truth(
        [p for p in pred if p is not None],
        [t for t in truth if t is not None],
        [_valid(c) for c in truth_caps],
    )


__all__ = [
    "MODES",
    "PERTURBATIONS",
    "AssociationTally",
    "SegmentationTally",
    "association_quality",
    "depth_noise",
    "localisation_error",
    "majority_truth",
    "perturbed",
    "roc_auc",
    "run_variant",
    "separability",
    "thermal_netd",
]
