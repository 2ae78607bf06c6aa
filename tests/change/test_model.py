"""The MLP (STF-Inspector Sec. 2.3.1, 3): training, save/load round trip, outcomes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from anomap.change.config import ClassifierConfig
from anomap.change.features import FeatureVector
from anomap.change.model import decide, load_model, save_model, train_model
from anomap.errors import FormatError, InputError

NAMES = ("eta", "delta_d_m", "delta_t_rel_c")


def _data(n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 2, (n, 2))
    X = np.c_[
        rng.uniform(0, 0.01, n),
        0.005 + 0.03 * y[:, 0] + rng.normal(0, 0.003, n),
        -0.1 - 2.0 * y[:, 1] + rng.normal(0, 0.2, n),
    ]
    return X, y


def test_train_separates_and_round_trips(tmp_path: Path) -> None:
    X, y = _data()
    model = train_model(X, y, feature_names=NAMES, config=ClassifierConfig(epochs=400))
    p = model.predict_proba(X)
    assert p.shape == (60, 2)
    assert ((p >= 0.5) == y.astype(bool)).mean() > 0.95
    path, side = save_model(model, tmp_path / "m.joblib")
    meta = json.loads(side.read_text())
    assert meta["feature_names"] == list(NAMES)
    assert meta["metadata"]["n_samples"] == 60
    assert meta["config"]["hidden_layer_sizes"] == [32, 32]
    loaded = load_model(path, feature_names=NAMES)
    assert np.allclose(loaded.predict_proba(X), p)
    with pytest.raises(FormatError, match="reads features"):
        load_model(path, feature_names=("eta",))
    with pytest.raises(InputError, match="not found"):
        load_model(tmp_path / "none.joblib")


def test_a_head_with_one_class_is_constant() -> None:
    X, y = _data()
    y[:, 1] = 0
    model = train_model(X, y, feature_names=NAMES)
    assert model.metadata["constant_heads"] == ["leakage"]
    assert np.all(model.predict_proba(X)[:, 1] == 0.0)


def test_bad_training_input() -> None:
    X, y = _data()
    X[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        train_model(X, y, feature_names=NAMES)
    with pytest.raises(InputError, match="labels"):
        train_model(X[:, :3], y[:, :1], feature_names=NAMES)


def _fv(**kw: float) -> FeatureVector:
    base = dict.fromkeys(FeatureVector.names(), 0.0)
    base.update(
        geometry_judged_fraction=0.5,
        thermal_judged_fraction=0.5,
        wet_bulb_depression_c=6.0,
        n_objects=10,
        n_baselines=3,
    )
    base.update(kw)
    return FeatureVector.from_dict(base)


def test_outcomes_include_undecidable() -> None:
    assert decide(np.array([0.9, 0.1]), _fv()).deformation == "fault"
    assert decide(np.array([0.9, 0.1]), _fv()).leakage == "normal"
    # saturated air: a wet surface cannot cool below the NETD -> cannot say "no leak"
    humid = decide(np.array([0.1, 0.1]), _fv(wet_bulb_depression_c=0.5))
    assert humid.leakage == "undecidable"
    assert decide(np.array([0.1, 0.9]), _fv(wet_bulb_depression_c=0.5)).leakage == "fault"
    sparse = decide(np.array([0.1, 0.1]), _fv(geometry_judged_fraction=0.0))
    assert sparse.deformation == "undecidable"


def test_head_features_survive_save_and_load(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    y = np.array([[k % 2, (k // 2) % 2] for k in range(40)])
    X = np.column_stack([y[:, 0] + rng.normal(0, 0.1, 40), y[:, 1] + rng.normal(0, 0.1, 40)])
    names = ("a", "b")
    heads = {"deformation": ("a",), "leakage": ("b",)}
    model = train_model(X, y, feature_names=names, head_features=heads)
    assert model.head_columns("deformation") == [0]
    path, _ = save_model(model, tmp_path / "m.joblib")
    loaded = load_model(path, feature_names=names)
    assert loaded.head_columns("leakage") == [1]
    assert np.allclose(loaded.predict_proba(X), model.predict_proba(X))
    # each head ignores the other's column
    X2 = X.copy()
    X2[:, 1] = 0.0
    assert np.allclose(loaded.predict_proba(X2)[:, 0], model.predict_proba(X)[:, 0])
    with pytest.raises(InputError):
        train_model(X, y, feature_names=names, head_features={"deformation": ("c",)})
