"""``anomap inspect --baseline``: change against earlier inspections, end to end (STF-Inspector).

A simulated plenum (stop and capture: RGB-D + thermal at eight angles) inspected four times:
the fault-free baseline, a pipe displaced by ~5 cm, a saturated leak on a ceiling tile, and a
second fault-free state (its own ambient air and AGV shifts), a bag hung below a beam. The
later ones are inspected against the first; the changed object must be reported with its class and a size of the
right order (truth/faults.json), the fault-free state without a confident change.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from tests.cli.helpers import assert_one_line_error, run

from anomap.jobs.inspect import InspectConfig, InspectionResult, run_inspection

#: Half resolution (320 x 240 depth: members of the plenum dense enough to judge), eight
#: angles at one stop, short dwell and fast turns: ~15 s of recording per inspection. Seed 3
#: displaces a pipe and wets a tile that the stop sees.
SEED = 3
SCALE = 0.5
PLATFORM = {"captures_per_point": 8, "dwell_s": 1.0, "turn_rate_deg_s": 180.0}
#: The hub's poses are the AGV's recorded odometry (RGB-D odometry has nothing to track between
#: stops 45 degrees apart).
MAPPING = {"poses": "recording"}


def _config(**change: Any) -> InspectConfig:
    return InspectConfig.model_validate({"mapping": MAPPING, "change": change})


@pytest.fixture(scope="module")
def plenum(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from anomap.sim.platforms import PlatformConfig
    from anomap.sim.simulate import (
        SimConfig,
        plan_inspection,
        resolve_config,
        simulate,
        write_inspection,
    )

    root = tmp_path_factory.mktemp("plenum_change")
    sim = root / "sim"
    cfg = SimConfig(
        scene="plenum",
        seed=SEED,
        series=3,
        faults=("displacement_large", "water_leak_saturated"),
        scale=SCALE,
        format="folder",
        platform_params=PlatformConfig(**PLATFORM),
    )
    simulate(cfg, sim)
    # a fourth inspection of the same site, fault-free: state 3 of the same engine
    write_inspection(plan_inspection(resolve_config(cfg), 3, ()), sim / "inspection_03")
    # and a fifth with a bag hung below a beam
    bag = plan_inspection(resolve_config(cfg), 4, ("foreign_object",))
    write_inspection(bag, sim / "inspection_04")
    out = root / "out"
    results: dict[str, InspectionResult] = {}
    results["00"] = run_inspection(
        sim / "inspection_00" / "recording", sim / "inspection_00" / "rig.yaml", out / "00",
        config=_config(),
    )  # fmt: skip
    for k in ("01", "02", "04"):
        results[k] = run_inspection(
            sim / f"inspection_{k}" / "recording",
            sim / f"inspection_{k}" / "rig.yaml",
            out / k,
            config=_config(baselines=[str(out / "00")]),
        )
    return {"sim": sim, "out": out, "results": results}


def _faults(sim: Path, k: str) -> list[dict[str, Any]]:
    faults: list[dict[str, Any]] = json.loads(
        (sim / f"inspection_{k}" / "truth" / "faults.json").read_text()
    )
    return faults


def _change_findings(out: Path) -> list[dict[str, Any]]:
    doc = json.loads((out / "findings.json").read_text())
    return [f for f in doc["findings"] if f["kind"] == "change"]


@pytest.mark.slow
def test_every_inspection_gets_a_manifest_and_its_rig(plenum: dict[str, Any]) -> None:
    out = plenum["out"] / "00"
    manifest = json.loads((out / "inspection.json").read_text())
    assert manifest["schema_version"] == 1
    assert manifest["recording"] == str((plenum["sim"] / "inspection_00" / "recording").resolve())
    assert Path(manifest["rig"]).is_file() and (out / "rig.yaml").is_file()
    assert manifest["recording_end_ns"] > manifest["recording_start_ns"] > 0
    assert manifest["recording_duration_s"] > 10
    assert manifest["findings"] == len(json.loads((out / "findings.json").read_text())["findings"])
    # no baseline: no change outputs
    assert not (out / "changes.json").exists() and not (out / "change_map.ply").exists()


@pytest.mark.slow
def test_a_displaced_pipe_is_a_deformation_of_the_right_size(plenum: dict[str, Any]) -> None:
    out = plenum["out"] / "01"
    (truth,) = _faults(plenum["sim"], "01")
    found = _change_findings(out)
    assert [f["defect_class"] for f in found] == ["deformation"]
    f = found[0]
    assert f["level"] == "alarm" and not f["low_confidence"]
    m = f["measurements"]
    assert f["object_id"] == truth["object_id"]
    # the percentile distance of a pipe shifted partly along itself: the right order of the
    # shift (48 mm; D measures the part across the surface)
    shift_mm = 1000 * truth["params"]["magnitude_m"]
    assert 0.2 * shift_mm < m["displacement_mm"] < 1.5 * shift_mm
    assert truth["params"]["object_name"] in f["confidence_notes"][0]
    # its centre: on the pipe (truth bounds), within a few cm across it
    objects = json.loads((plenum["sim"] / "inspection_01" / "truth" / "objects.json").read_text())
    (pipe,) = [o for o in objects if o["instance_id"] == truth["object_id"]]
    lo, hi = pipe["bounds"]["min"], pipe["bounds"]["max"]
    assert all(lo[k] - 0.1 <= f["center"][k] <= hi[k] + 0.1 for k in range(3))
    # the outputs: every compared object, the site change map, the report's before/after
    changes = json.loads((out / "changes.json").read_text())
    assert len(changes["objects"]) > 10
    assert (out / "change_map.ply").is_file() and changes["site_map"]["points"] > 1000
    page = (out / "report.html").read_text()
    assert "Change against the baselines" in page and "Site change map" in page
    assert "before (baseline)" in page and "after (this inspection)" in page
    assert "http" not in page.split("<body>", 1)[1].replace("http://www.w3.org", "")


@pytest.mark.slow
def test_a_saturated_leak_is_leakage_on_its_tile(plenum: dict[str, Any]) -> None:
    (truth,) = _faults(plenum["sim"], "02")
    found = _change_findings(plenum["out"] / "02")
    assert [f["defect_class"] for f in found] == ["leakage"]
    m = found[0]["measurements"]
    assert found[0]["object_id"] == truth["object_id"]
    # relative ΔT: the tile's cooling against its ring (truth: the wet patch's own cooling)
    assert 1.5 * truth["params"]["delta_t_c"] < m["delta_t_c"] < 0.25 * truth["params"]["delta_t_c"]


@pytest.mark.slow
def test_a_new_object_is_a_foreign_object(plenum: dict[str, Any]) -> None:
    (truth,) = _faults(plenum["sim"], "04")
    found = _change_findings(plenum["out"] / "04")
    assert [f["defect_class"] for f in found] == ["foreign_object"]
    assert found[0]["object_id"] == truth["object_id"]
    # its box: about the bag's size (truth size_m), not the beam it hangs from
    assert max(found[0]["extent"]["size_m"]) < 2 * max(truth["params"]["size_m"])
    page = (plenum["out"] / "04" / "report.html").read_text()
    assert "before (baseline)" in page  # the same stop of the baseline, outlined


@pytest.mark.slow
def test_a_fault_free_state_reports_no_confident_change(
    plenum: dict[str, Any], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    sim, out = plenum["sim"], plenum["out"]
    config = tmp_path / "inspect.yaml"
    config.write_text("mapping:\n  poses: recording\n")
    args = [
        "inspect",
        str(sim / "inspection_03" / "recording"),
        "--rig",
        str(sim / "inspection_03" / "rig.yaml"),
        "--out",
        str(out / "03"),
        "--config",
        str(config),
        "--baseline",
        str(out / "00"),
    ]
    code, text, err = run(args, capsys)
    assert code == 0, err
    confident = [f for f in _change_findings(out / "03") if not f["low_confidence"]]
    assert confident == []
    assert (out / "03" / "changes.json").is_file()
    assert "report:" in text.splitlines()[-1]


@pytest.mark.slow
def test_history_follows_the_changed_objects(plenum: dict[str, Any], tmp_path: Path) -> None:
    from anomap.change.history import site_history, write_history

    out = plenum["out"]
    history = site_history([out / "02", out / "00", out / "01"])
    assert [i.out_dir.name for i in history.inspections] == ["00", "01", "02"]
    tracks = {t.key: t for t in history.tracks if t.kind == "object"}
    pipe = tracks[str(_faults(plenum["sim"], "01")[0]["object_id"])]
    tile = tracks[str(_faults(plenum["sim"], "02")[0]["object_id"])]
    assert pipe.points[0] is None  # the baseline is not compared with itself
    assert pipe.points[1] is not None and pipe.points[1].classes == ("deformation",)
    assert pipe.points[2] is not None and pipe.points[2].classes == ()
    assert tile.points[2] is not None and tile.points[2].classes == ("leakage",)
    assert tile.points[2].delta_t_c < tile.points[1].delta_t_c  # type: ignore[union-attr]
    written = write_history(history, json_path=tmp_path / "h.json", html_path=tmp_path / "h.html")
    assert len(written) == 2 and "<svg" in (tmp_path / "h.html").read_text()


def test_a_baseline_without_a_manifest_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "old").mkdir()
    args = ["inspect", str(tmp_path / "rec"), "--rig", str(tmp_path / "rig.yaml")]
    code, _, err = run(
        [*args, "--out", str(tmp_path / "o"), "--baseline", str(tmp_path / "old")], capsys
    )
    assert_one_line_error(code, err, "has no inspection.json")
    assert not (tmp_path / "o").exists()


def test_a_baseline_whose_recording_moved_names_the_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    old = tmp_path / "old"
    old.mkdir()
    gone = tmp_path / "moved" / "recording"
    (old / "inspection.json").write_text(json.dumps({"schema_version": 1, "recording": str(gone)}))
    args = ["inspect", str(tmp_path / "rec"), "--rig", str(tmp_path / "rig.yaml")]
    code, _, err = run([*args, "--out", str(tmp_path / "o"), "--baseline", str(old)], capsys)
    assert_one_line_error(code, err, f"its recording {gone}")
    code, _, err = run([*args, "--out", str(tmp_path / "o"), "--change-model", "m.joblib"], capsys)
    assert_one_line_error(code, err, "--change-model needs at least one --baseline")


@pytest.mark.slow
def test_a_change_model_decides_and_the_rules_disagreeing_is_low_confidence(
    plenum: dict[str, Any], tmp_path: Path
) -> None:
    import numpy as np

    from anomap.change.config import FEATURE_SETS
    from anomap.change.model import save_model, train_model

    # constant heads (one class in training): deformation always, leakage never
    names = FEATURE_SETS["anomap"]
    x = np.random.default_rng(0).normal(size=(6, len(names)))
    y = np.column_stack([np.ones(6, int), np.zeros(6, int)])
    model, _ = save_model(train_model(x, y, feature_names=names), tmp_path / "m.joblib")
    sim, out = plenum["sim"], plenum["out"]
    run_inspection(
        sim / "inspection_02" / "recording",
        sim / "inspection_02" / "rig.yaml",
        tmp_path / "out",
        config=_config(baselines=[str(out / "00")], model_path=str(model)),
    )
    found = {f["defect_class"]: f for f in _change_findings(tmp_path / "out")}
    # the model's deformation goes to the object that differs most; its p is recorded
    assert found["deformation"]["level"] == "alarm"
    assert found["deformation"]["measurements"]["probability"] == 1.0
    # the rule's leak, which the model rejects: a low-confidence warning that says so
    leak = found["leakage"]
    assert leak["level"] == "warning" and leak["low_confidence"]
    assert "change model does not" in leak["confidence_notes"][-1]
