"""The fault classifier (STF-Inspector Sec. 2.3.1, Fig. 10, Sec. 3): an MLP on the feature vector.

Two hidden layers of 32 ReLU units and two sigmoid outputs (deformation, leakage), BCE loss,
Adam at a fixed learning rate of 0.001, full batch, 400 epochs, no early stopping. Here: one
scikit-learn ``MLPClassifier`` per output (a logistic output unit trained on log-loss is the
seed's sigmoid + BCELoss; the two heads do not share hidden layers, which the seed's Fig. 10
does), behind a rank-based ``QuantileTransformer`` (to normal scores, clipped to
``ClassifierConfig.score_clip``) and a ``StandardScaler``
(the seed does not say how it scales metres against °C; ours: the features are heavy-tailed,
a few samples millimetres or degrees beyond the rest, and 400 full-batch Adam steps at 1e-3
do not learn thresholds among the many near zero from raw or standardised values; measured on
the seed-protocol dataset: deformation F1 0.77 -> 0.88).

A model file is a joblib pickle of the fitted estimators; beside it ``<file>.json`` says which
features it reads, the configuration and the training metadata; :func:`load_model` checks that
the names match what the caller will feed it.

:func:`decide` turns probabilities into the three outcomes ``fault``, ``normal`` and
``undecidable`` (the seed's failure modes, Sec. 3.1): leakage is undecidable rather than normal
when the air is too humid for a wet surface to cool by more than a few NETD, or when no object
could be compared thermally; deformation when no object was dense enough to judge.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap import __version__
from anomap.change.config import ClassifierConfig, FeatureConfig
from anomap.change.features import FeatureVector
from anomap.errors import FormatError, InputError
from anomap.io.atomic import atomic_path
from anomap.io.jsonfile import write_json

FloatArray = NDArray[np.float64]
OUTPUTS: tuple[str, str] = ("deformation", "leakage")
Outcome = Literal["fault", "normal", "undecidable"]
MODEL_FORMAT = 1


@dataclass(frozen=True)
class FaultModel:
    """Fitted estimators, one per output, and what they read."""

    feature_names: tuple[str, ...]
    estimators: dict[str, Any]
    config: ClassifierConfig
    metadata: dict[str, Any]

    def predict_proba(self, X: FloatArray) -> FloatArray:
        """(n, len(feature_names)) -> (n, 2) probabilities of deformation and leakage."""
        x = np.asarray(X, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != len(self.feature_names):
            msg = f"the model reads {len(self.feature_names)} features, got an array {x.shape}"
            raise InputError(msg)
        cols = []
        for name in OUTPUTS:
            est = self.estimators[name]
            if isinstance(est, float):  # a constant head (one class in training)
                cols.append(np.full(x.shape[0], est))
            else:
                cols.append(est.predict_proba(x[:, self.head_columns(name)])[:, 1])
        return np.stack(cols, axis=1)

    def head_columns(self, output: str) -> list[int]:
        """Columns of ``feature_names`` the head of ``output`` reads (all unless the model
        was trained with ``head_features``; kept in the metadata)."""
        names = self.metadata.get("head_features", {}).get(output)
        if not names:
            return list(range(len(self.feature_names)))
        return [self.feature_names.index(n) for n in names]

    def predict_features(self, features: list[FeatureVector]) -> FloatArray:
        return self.predict_proba(np.stack([f.select(self.feature_names) for f in features]))


def _make_estimator(config: ClassifierConfig, n_samples: int) -> Any:
    from sklearn.neural_network import MLPClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    mlp = MLPClassifier(
        hidden_layer_sizes=config.hidden_layer_sizes,
        activation="relu",
        solver="adam",
        learning_rate_init=config.learning_rate,
        batch_size=max(n_samples, 1),
        max_iter=config.epochs,
        alpha=config.alpha,
        shuffle=False,
        tol=0.0,
        n_iter_no_change=config.epochs + 1,
        random_state=config.seed,
    )
    from sklearn.preprocessing import FunctionTransformer, QuantileTransformer

    steps: list[Any] = [
        QuantileTransformer(n_quantiles=max(min(n_samples, 100), 2), output_distribution="normal")
    ]
    if config.score_clip is not None:
        # the training's extreme ranks map to +-5.2 sigma, far from the next ones (+-2.1 with
        # 58 samples): unclipped, the MLP draws its boundary out there, and a test sample
        # beyond the training range (a smaller distance than any seen) lands on whichever
        # class the most extreme training sample had
        lim = float(config.score_clip)
        steps.append(FunctionTransformer(np.clip, kw_args={"a_min": -lim, "a_max": lim}))
    return make_pipeline(*steps, StandardScaler(), mlp)


def train_model(
    X: FloatArray,
    y: NDArray[np.integer[Any]],
    *,
    feature_names: tuple[str, ...],
    config: ClassifierConfig | None = None,
    metadata: dict[str, Any] | None = None,
    head_features: dict[str, tuple[str, ...]] | None = None,
) -> FaultModel:
    """Fit the two heads on X (n, k) and labels y (n, 2) (deformation, leakage; 0/1).

    head_features: per output, the subset of ``feature_names`` its head reads (ours: each
    fault's own cues; the seed feeds all five features to one network). Default: all.

    A head whose labels are all one class cannot be learnt; it predicts that class with
    probability 1 (or 0) and the metadata says so.
    """
    from sklearn.exceptions import ConvergenceWarning

    cfg = config or ClassifierConfig()
    x = np.asarray(X, dtype=np.float64)
    labels = np.asarray(y)
    if x.ndim != 2 or x.shape[0] == 0 or x.shape[1] != len(feature_names):
        msg = f"training needs an (n, {len(feature_names)}) feature array, got {x.shape}"
        raise InputError(msg)
    if labels.shape != (x.shape[0], 2):
        msg = f"training needs (n, 2) labels (deformation, leakage), got {labels.shape}"
        raise InputError(msg)
    if not np.isfinite(x).all():
        msg = "the training features hold NaN or infinite values; recompute the features"
        raise InputError(msg)
    heads = {k: tuple(v) for k, v in (head_features or {}).items() if v}
    unknown = [n for v in heads.values() for n in v if n not in feature_names]
    if unknown or set(heads) - set(OUTPUTS):
        msg = (
            f"head_features must name outputs of {list(OUTPUTS)} and features of the model; "
            f"got {sorted(heads)} with unknown features {unknown}"
        )
        raise InputError(msg)
    estimators: dict[str, Any] = {}
    constant: list[str] = []
    for k, name in enumerate(OUTPUTS):
        yk = labels[:, k].astype(int)
        if np.unique(yk).size < 2:
            estimators[name] = float(yk[0])
            constant.append(name)
            continue
        est = _make_estimator(cfg, x.shape[0])
        cols = [feature_names.index(n) for n in heads[name]] if name in heads else slice(None)
        with warnings.catch_warnings():
            # 400 epochs without early stopping is the seed's schedule, not a failure
            warnings.simplefilter("ignore", ConvergenceWarning)
            est.fit(x[:, cols], yk)
        estimators[name] = est

    meta = {
        "n_samples": int(x.shape[0]),
        "positives": {n: int(labels[:, k].sum()) for k, n in enumerate(OUTPUTS)},
        "constant_heads": constant,
        "trained_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "anomap_version": __version__,
        **({"head_features": {k: list(v) for k, v in heads.items()}} if heads else {}),
        **(metadata or {}),
    }
    return FaultModel(tuple(feature_names), estimators, cfg, meta)


def save_model(model: FaultModel, path: Path | str) -> tuple[Path, Path]:
    """Write the estimators (joblib) to ``path`` and the sidecar ``<path>.json``, atomically."""
    import joblib

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(p) as tmp:
        joblib.dump(model.estimators, tmp)
    side = p.with_name(p.name + ".json")
    sidecar = {
        "format": MODEL_FORMAT,
        "outputs": list(OUTPUTS),
        "feature_names": list(model.feature_names),
        "config": model.config.model_dump(mode="json"),
        "metadata": model.metadata,
    }
    write_json(side, sidecar)
    return p, side


def load_model(path: Path | str, *, feature_names: tuple[str, ...] | None = None) -> FaultModel:
    """Read a model written by :func:`save_model`. feature_names: what the caller will feed;
    a mismatch raises FormatError naming both lists."""
    import joblib

    p = Path(path)
    side = p.with_name(p.name + ".json")
    if not p.is_file() or not side.is_file():
        msg = f"model {p} (and its {side.name}) not found; run `anomap change train` first"
        raise InputError(msg)
    try:
        sidecar = json.loads(side.read_text())
        names = tuple(str(n) for n in sidecar["feature_names"])
        config = ClassifierConfig.model_validate(sidecar["config"])
        if int(sidecar.get("format", 0)) != MODEL_FORMAT:
            msg = (
                f"{side} is model format {sidecar.get('format')}, this anomap reads {MODEL_FORMAT}"
            )
            raise FormatError(msg)
    except (ValueError, KeyError, TypeError, OverflowError) as err:
        msg = f"{side} is not an anomap change model sidecar ({err}); retrain the model"
        raise FormatError(msg) from err
    if feature_names is not None and tuple(feature_names) != names:
        msg = (
            f"model {p} reads features {', '.join(names)}, but {', '.join(feature_names)} were "
            "given; retrain it for this feature set"
        )
        raise FormatError(msg)
    try:
        estimators = joblib.load(p)
    except Exception as err:  # joblib raises anything a pickle can
        msg = f"cannot read the model {p} ({err}); retrain it"
        raise FormatError(msg) from err
    if set(estimators) != set(OUTPUTS):
        msg = f"model {p} holds heads {sorted(estimators)}, expected {list(OUTPUTS)}"
        raise FormatError(msg)
    return FaultModel(names, estimators, config, dict(sidecar.get("metadata", {})))


@dataclass(frozen=True, slots=True)
class Decision:
    """The verdict of one sample: per fault its probability and outcome."""

    deformation_probability: float
    leakage_probability: float
    deformation: Outcome
    leakage: Outcome


def decide(
    probabilities: FloatArray,
    features: FeatureVector,
    *,
    threshold: float = 0.5,
    feature_config: FeatureConfig | None = None,
) -> Decision:
    """Outcomes from the (2,) probabilities of one sample (see the module docstring)."""
    fc = feature_config or FeatureConfig()
    p_def, p_leak = float(probabilities[0]), float(probabilities[1])
    deformation: Outcome = "fault" if p_def >= threshold else "normal"
    if deformation == "normal" and features.geometry_judged_fraction <= 0:
        deformation = "undecidable"
    leakage: Outcome = "fault" if p_leak >= threshold else "normal"
    if leakage == "normal":
        detectable_c = features.wet_bulb_depression_c * fc.min_leak_cooling_fraction
        if features.thermal_judged_fraction <= 0 or (
            math.isfinite(detectable_c) and detectable_c < fc.netd_factor * fc.netd_c
        ):
            leakage = "undecidable"
    return Decision(p_def, p_leak, deformation, leakage)
