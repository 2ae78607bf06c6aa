"""The seed's tables (Tables 5-8) and the CLI on cached features (resumable features)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from anomap.change.config import ChangeConfig
from anomap.change.extract import FEATURE_FILE_FORMAT, config_digest, dataset_features, feature_file
from anomap.change.features import FeatureVector
from anomap.change.study.dataset import load_dataset
from anomap.change.study.evaluate import Confusion, evaluate_variants, tables


def test_confusion_rates_as_the_seed() -> None:
    c = Confusion.of(np.array([1, 1, 1, 0, 0]), np.array([True, True, False, False, True]))
    assert (c.tp, c.fp, c.tn, c.fn) == (2, 1, 1, 1)
    assert c.precision == pytest.approx(2 / 3)
    assert c.recall == pytest.approx(2 / 3)
    r = c.rates()
    assert r["tp"] + r["fn"] == pytest.approx(1.0)
    assert r["fp"] + r["tn"] == pytest.approx(1.0)


def _features(d: int, w: int, rng: np.random.Generator) -> FeatureVector:
    v = dict.fromkeys(FeatureVector.names(), 0.0)
    v.update(
        eta=0.0,
        delta_d_m=0.004 + 0.02 * d + rng.normal(0, 0.002),
        delta_d_raw_m=0.01 + 0.02 * d + rng.normal(0, 0.002),
        delta_d_excess_m=0.02 * d + rng.normal(0, 0.002),
        delta_h_m=0.3 + rng.normal(0, 0.1),  # Hausdorff: swamped by partial views
        delta_t_rel_c=-0.2 - 2.0 * w + rng.normal(0, 0.3),
        delta_t_abs_c=rng.normal(0, 1.0) - 0.5 * w,
        delta_t_spot_z=-2.0 - 20.0 * w + rng.normal(0, 1.0),
        delta_t_spot_abs_z=rng.normal(0, 5.0),
        view_cold_patch_c=-0.4 - 2.0 * w + rng.normal(0, 0.2),
        view_cold_object_c=-0.4 + rng.normal(0, 0.1),
        view_cold_patch_excess_c=-0.1 - 1.5 * w + rng.normal(0, 0.2),
        view_near_area_m2=abs(rng.normal(0, 0.001)),
        geometry_judged_fraction=0.6,
        thermal_judged_fraction=0.8,
        wet_bulb_depression_c=6.0,
        n_objects=80,
        n_baselines=3,
    )
    return FeatureVector.from_dict(v)


def _split(n: int, seed: int) -> tuple[list[tuple[str, int, int]], dict[str, FeatureVector]]:
    rng = np.random.default_rng(seed)
    rows, feats = [], {}
    for k in range(n):
        d, w = k % 2, (k // 2) % 2
        key = f"s{seed}_{k:03d}"
        rows.append((key, d, w))
        feats[key] = _features(d, w, rng)
    return rows, feats


def test_variants_and_tables() -> None:
    train, f1 = _split(40, 0)
    test, f2 = _split(40, 1)
    results = evaluate_variants(train, test, {**f1, **f2})
    t = tables(results)
    assert t["table5"]["stf"]["deformation"]["f1"] > 0.9
    assert t["table5"]["anomap"]["leakage"]["f1"] > 0.9
    # the comparison variants carry less information here, as in the seed
    assert t["table6"]["stf"]["tp"] >= t["table6"]["hausdorff"]["tp"]
    assert t["table7"]["seed"]["stf"]["tn"] == 1.0
    assert set(t["table8"]) == {"deformation", "leakage", "seed"}


def _dataset(tmp_path: Path) -> tuple[Path, Path]:
    rows = []
    for d in ("b0", "b1"):
        (tmp_path / d).mkdir()
    for split, seed in (("train", 0), ("test", 1)):
        r, _ = _split(24, seed)
        for key, d, w in r:
            (tmp_path / key).mkdir()
            rows.append(
                f"  - {{recording: {key}, split: {split}, labels: {{deformation: {d}, leakage: {w}}}}}"
            )
    p = tmp_path / "dataset.yaml"
    p.write_text("baselines: [b0, b1]\nsamples:\n" + "\n".join(rows) + "\n")
    return p, tmp_path / "work"


def _cache(ds_path: Path, work: Path) -> None:
    ds = load_dataset(ds_path)
    digest = config_digest(ChangeConfig())
    for _name, seed in (("train", 0), ("test", 1)):
        _, feats = _split(24, seed)
        for key, fv in feats.items():
            f = feature_file(work, key)
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(
                json.dumps(
                    {
                        "format": FEATURE_FILE_FORMAT,
                        "config_digest": digest,
                        "baselines": [str(b) for b in ds.baselines],
                        "features": fv.as_dict(),
                    }
                )
            )


def test_cached_features_are_reused(tmp_path: Path) -> None:
    ds_path, work = _dataset(tmp_path)
    _cache(ds_path, work)
    calls = []
    got = dataset_features(load_dataset(ds_path), work, progress=lambda *a: calls.append(a))
    assert len(got) == 48
    assert calls == [("cached", 48, 48)]  # no baseline was even opened


def test_cli_train_and_eval(tmp_path: Path) -> None:
    from anomap.cli.main import app

    ds_path, work = _dataset(tmp_path)
    _cache(ds_path, work)
    runner = CliRunner()
    res = runner.invoke(app, ["change", "train", str(ds_path), "--out", str(work)])
    assert res.exit_code == 0, res.output
    assert (work / "models" / "stf.joblib").is_file()
    assert (work / "models" / "stf.joblib.json").is_file()
    res = runner.invoke(app, ["change", "eval", str(ds_path), "--out", str(work)])
    assert res.exit_code == 0, res.output
    assert "Table 5" in res.output and "Table 8" in res.output
    report = json.loads((work / "eval.json").read_text())
    assert report["n_test"] == 24
    assert report["table5"]["anomap"]["deformation"]["f1"] > 0.8


def test_cli_bad_dataset_is_one_line(tmp_path: Path) -> None:
    from anomap.cli.main import main

    p = tmp_path / "d.yaml"
    p.write_text("baselines: []\nsamples: []\n")
    assert main(["change", "eval", str(p)]) == 2
