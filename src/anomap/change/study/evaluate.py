"""The paper's evaluation (STF-Inspector Sec. 3, Tables 5-8) on a dataset's test split.

- Table 5: precision, recall and F1 per fault of the STF-Inspector model;
- Table 6: TP/FP/TN/FN rates of deformation, percentile distance (Eq. 8) vs Hausdorff (Eq. 7);
- Table 7: the same for leakage, relative thermal difference (Fig. 9) vs absolute;
- Table 8: the ablation without ambient temperature and humidity.

Each variant is a feature set (config.FEATURE_SETS / ANOMAP_VARIANTS) with its own MLP trained
on the train split. Rates as in the seed: TP rate = TP / positives, FN rate = FN / positives,
FP rate = FP / negatives, TN rate = TN / negatives.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.change.config import (
    ANOMAP_VARIANTS,
    FEATURE_SETS,
    HEAD_FEATURES,
    ChangeConfig,
    ClassifierConfig,
)
from anomap.change.extract import dataset_features
from anomap.change.features import FeatureVector
from anomap.change.model import OUTPUTS, FaultModel, save_model, train_model
from anomap.config.loading import load_model, read_yaml
from anomap.errors import InputError
from anomap.io.jsonfile import write_json

#: The seed's figures (Tables 5-8), for printing beside ours.
SEED_TABLES: dict[str, Any] = {
    "table5": {
        "deformation": {"precision": 0.9726, "recall": 0.9355, "f1": 0.9537},
        "leakage": {"precision": 1.0, "recall": 0.9143, "f1": 0.9552},
    },
    "table6": {
        "stf": {"tp": 0.9355, "fp": 0.0263, "tn": 0.9737, "fn": 0.0645},
        "hausdorff": {"tp": 0.8387, "fp": 0.1316, "tn": 0.8684, "fn": 0.1613},
    },
    "table7": {
        "stf": {"tp": 0.9143, "fp": 0.0, "tn": 1.0, "fn": 0.0857},
        "absolute": {"tp": 0.8857, "fp": 0.0588, "tn": 0.9412, "fn": 0.1143},
    },
    "table8": {
        "deformation": {
            "stf": {"tp": 0.9355, "fp": 0.0263, "tn": 0.9737, "fn": 0.0645},
            "no_env": {"tp": 0.8710, "fp": 0.0263, "tn": 0.9737, "fn": 0.1290},
        },
        "leakage": {
            "stf": {"tp": 0.9143, "fp": 0.0, "tn": 1.0, "fn": 0.0857},
            "no_env": {"tp": 0.9429, "fp": 0.0, "tn": 1.0, "fn": 0.0571},
        },
    },
}


@dataclass(frozen=True, slots=True)
class Confusion:
    """Counts of one binary decision over the test split."""

    tp: int
    fp: int
    tn: int
    fn: int

    @classmethod
    def of(cls, truth: NDArray[np.integer[Any]], predicted: NDArray[np.bool_]) -> Confusion:
        t = np.asarray(truth).astype(bool)
        p = np.asarray(predicted).astype(bool)
        return cls(
            int((t & p).sum()), int((~t & p).sum()), int((~t & ~p).sum()), int((t & ~p).sum())
        )

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 0.0

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 0.0

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    def rates(self) -> dict[str, float]:
        """The seed's TP/FP/TN/FN rates (Tables 6-8)."""
        pos, neg = self.tp + self.fn, self.fp + self.tn
        return {
            "tp": self.tp / pos if pos else 0.0,
            "fp": self.fp / neg if neg else 0.0,
            "tn": self.tn / neg if neg else 0.0,
            "fn": self.fn / pos if pos else 0.0,
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "tp": self.tp,
            "fp": self.fp,
            "tn": self.tn,
            "fn": self.fn,
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "rates": self.rates(),
        }


@dataclass(frozen=True)
class VariantResult:
    """One feature set: its trained model and the confusion of each fault on the test split."""

    name: str
    feature_names: tuple[str, ...]
    model: FaultModel
    confusion: dict[str, Confusion]
    probabilities: NDArray[np.float64]


def _matrix(
    keys: list[str], features: dict[str, FeatureVector], names: tuple[str, ...]
) -> NDArray[np.float64]:
    return np.stack([features[k].select(names) for k in keys])


def evaluate_variants(
    train: list[tuple[str, int, int]],
    test: list[tuple[str, int, int]],
    features: dict[str, FeatureVector],
    *,
    config: ClassifierConfig | None = None,
    variants: dict[str, tuple[str, ...]] | None = None,
) -> dict[str, VariantResult]:
    """Train each variant on ``train`` and score it on ``test``.

    train, test: (sample key, deformation label, leakage label); features: by key.
    variants: name -> feature names (default: every FEATURE_SETS and ANOMAP_VARIANTS entry).
    """
    cfg = config or ClassifierConfig()
    if not train or not test:
        msg = "evaluation needs samples in both the train and the test split"
        raise InputError(msg)
    missing = [k for k, _, _ in (*train, *test) if k not in features]
    if missing:
        msg = f"no features for sample {missing[0]!r}; run `anomap change features` first"
        raise InputError(msg)
    sets = variants or {**FEATURE_SETS, **ANOMAP_VARIANTS}
    y_train = np.array([[d, w] for _, d, w in train], dtype=int)
    y_test = np.array([[d, w] for _, d, w in test], dtype=int)
    keys_train = [k for k, _, _ in train]
    keys_test = [k for k, _, _ in test]
    out: dict[str, VariantResult] = {}
    for name, names in sets.items():
        model = train_model(
            _matrix(keys_train, features, names),
            y_train,
            feature_names=names,
            config=cfg,
            metadata={"variant": name},
            head_features=HEAD_FEATURES.get(name),
        )
        proba = model.predict_proba(_matrix(keys_test, features, names))
        pred = proba >= cfg.threshold
        conf = {fault: Confusion.of(y_test[:, k], pred[:, k]) for k, fault in enumerate(OUTPUTS)}
        out[name] = VariantResult(name, names, model, conf, proba)
    return out


def tables(results: dict[str, VariantResult]) -> dict[str, Any]:
    """The seed's Tables 5-8 from the variants' results (JSON-ready), with ours beside."""

    def rates(variant: str, fault: str) -> dict[str, float] | None:
        r = results.get(variant)
        return None if r is None else r.confusion[fault].rates()

    def prf(variant: str) -> dict[str, Any] | None:
        r = results.get(variant)
        if r is None:
            return None
        return {
            f: {
                "precision": r.confusion[f].precision,
                "recall": r.confusion[f].recall,
                "f1": r.confusion[f].f1,
            }
            for f in OUTPUTS
        }

    return {
        "table5": {"stf": prf("stf"), "anomap": prf("anomap"), "seed": SEED_TABLES["table5"]},
        "table6": {
            "stf": rates("stf", "deformation"),
            "hausdorff": rates("hausdorff", "deformation"),
            "anomap": rates("anomap", "deformation"),
            "anomap_hausdorff": rates("anomap_hausdorff", "deformation"),
            "seed": SEED_TABLES["table6"],
        },
        "table7": {
            "stf": rates("stf", "leakage"),
            "absolute": rates("absolute", "leakage"),
            "anomap": rates("anomap", "leakage"),
            "anomap_absolute": rates("anomap_absolute", "leakage"),
            "seed": SEED_TABLES["table7"],
        },
        "table8": {
            fault: {
                "stf": rates("stf", fault),
                "no_env": rates("no_env", fault),
                "anomap": rates("anomap", fault),
                "anomap_no_env": rates("anomap_no_env", fault),
            }
            for fault in OUTPUTS
        }
        | {"seed": SEED_TABLES["table8"]},
        "confusion": {
            name: {f: r.confusion[f].to_json() for f in OUTPUTS} for name, r in results.items()
        },
    }


# --- a dataset -----------------------------------------------------------------------------------


def _splits(dataset: Any) -> tuple[list[tuple[str, int, int]], list[tuple[str, int, int]]]:
    train = [(s.key, s.deformation, s.leakage) for s in dataset.split("train")]
    test = [(s.key, s.deformation, s.leakage) for s in dataset.split("test")]
    return train, test


def load_change_config(path: Any | None) -> Any:
    """The ChangeConfig of a YAML file (None: the defaults)."""
    from pathlib import Path

    if path is None:
        return ChangeConfig()
    data = read_yaml(Path(path)) or {}
    return load_model(ChangeConfig, data, source=str(path), error=InputError)


def train_dataset_models(
    dataset: Any, out_dir: Any, config: Any | None = None, *, progress: Any | None = None
) -> dict[str, Any]:
    """Features (cached) of every sample, then one model per variant trained on the train
    split, written to ``out_dir/models/<variant>.joblib`` (+ ``.json``). Returns {variant: path}."""
    from pathlib import Path

    cfg = config or ChangeConfig()
    features = dataset_features(dataset, out_dir, cfg, progress=progress)
    train, _ = _splits(dataset)
    if not train:
        msg = f"{dataset.path} has no samples with split: train"
        raise InputError(msg)
    y = np.array([[d, w] for _, d, w in train], dtype=int)
    keys = [k for k, _, _ in train]
    paths: dict[str, Any] = {}
    for name, names in {**FEATURE_SETS, **ANOMAP_VARIANTS}.items():
        model = train_model(
            _matrix(keys, features, names),
            y,
            feature_names=names,
            config=cfg.classifier,
            metadata={"variant": name, "dataset": str(dataset.path)},
            head_features=HEAD_FEATURES.get(name),
        )
        paths[name] = save_model(model, Path(out_dir) / "models" / f"{name}.joblib")[0]
    return paths


def evaluate_dataset(
    dataset: Any, out_dir: Any, config: Any | None = None, *, progress: Any | None = None
) -> dict[str, Any]:
    """Features (cached), every variant trained on the train split and scored on the test
    split, the seed's tables; written to ``out_dir/eval.json`` and returned."""
    from pathlib import Path

    cfg = config or ChangeConfig()
    features = dataset_features(dataset, out_dir, cfg, progress=progress)
    train, test = _splits(dataset)
    results = evaluate_variants(train, test, features, config=cfg.classifier)
    report = {
        "dataset": str(dataset.path),
        "n_train": len(train),
        "n_test": len(test),
        "n_baselines": len(dataset.baselines),
        **tables(results),
        "test_predictions": {
            name: {k: [float(p) for p in r.probabilities[i]] for i, (k, _, _) in enumerate(test)}
            for name, r in results.items()
            if name in ("stf", "anomap")
        },
    }
    write_json(Path(out_dir) / "eval.json", report, indent=1)
    return report
