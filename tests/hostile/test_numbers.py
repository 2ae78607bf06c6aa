"""Family 7: NaN and ±inf are refused wherever a finite number is meant (options, rig and config
YAML), and no JSON output holds NaN."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import pytest
from tests.hostile.harness import Case, cases_param, run_case, two_findings_runs


def _rig_with(line: str) -> object:
    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        text = (
            env["tiny_rig"]
            .read_text()
            .replace(
                "{kind: lidar, topic: /velodyne_points}",
                "{kind: lidar, topic: /velodyne_points, " + line + "}",
            )
        )
        (tmp / "rig.yaml").write_text(text)
        return {"rig": tmp / "rig.yaml"}

    return prepare


def _config(text: str) -> object:
    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        (tmp / "config.yaml").write_text(text)
        return {"config": tmp / "config.yaml"}

    return prepare


CASES = [
    Case(
        "rig-time-offset-nan",
        ("info", "{tiny}", "--rig", "{rig}"),
        prepare=_rig_with("time_offset_s: .nan"),
        message="finite",
    ),
    Case(
        "rig-time-offset-inf",
        ("inspect", "{tiny}", "--rig", "{rig}", "--out", "{out}"),
        prepare=_rig_with("time_offset_s: .inf"),
        message="finite",
    ),
    Case(
        "rig-time-offset-minus-inf",
        ("map", "{tiny}", "--rig", "{rig}", "--out", "{out}"),
        prepare=_rig_with("time_offset_s: -.inf"),
        message="finite",
    ),
    Case(
        "sim-duration-inf",
        ("sim", "plenum", "--out", "{out}", "--duration", "inf"),
        message="finite",
    ),
    Case("sim-scale-nan", ("sim", "plenum", "--out", "{out}", "--scale", "nan"), message="finite"),
    Case(
        "repeat-radius-nan",
        ("repeat", "{run1}", "{run2}", "--radius-m", "nan"),
        prepare=two_findings_runs,
        message="finite",
    ),
    Case(
        "history-tolerance-nan",
        ("history", "{run1}", "{run2}", "--tolerance-m", "nan"),
        prepare=two_findings_runs,
        message="finite",
    ),
    Case(
        "history-tolerance-inf",
        ("history", "{run1}", "{run2}", "--tolerance-m", "-inf"),
        prepare=two_findings_runs,
        message="finite",
    ),
    Case("align-voxel-inf", ("align", "{tiny}", "{tiny}", "--voxel", "inf"), message="finite"),
    Case(
        "keyframes-translation-nan",
        (
            "keyframes",
            "{tiny}",
            "--rig",
            "{tiny_rig}",
            "--trajectory",
            "{tiny}",
            "--out",
            "{out}",
            "--min-translation-m",
            "nan",
        ),
        message="finite",
    ),
    Case("thermal-emissivity-nan", ("thermal", "{tiny}", "--emissivity", "NaN"), message="finite"),
    Case("demo-duration-nan", ("demo", "--out", "{out}", "--duration", "nan"), message="finite"),
    Case(
        "calibrate-baseline-nan",
        (
            "calibrate",
            "thermal-offset",
            "{tiny}",
            "--rig",
            "{tiny_rig}",
            "--out",
            "{tmp}/o.yaml",
            "--baseline",
            "0.06,nan",
        ),
        message="--baseline",
    ),
    Case(
        "inspect-config-nan",
        ("inspect", "{tiny}", "--rig", "{tiny_rig}", "--out", "{out}", "--config", "{config}"),
        prepare=_config("mapping:\n  voxel_size_m: .nan\n"),
        message="finite",
    ),
    Case(
        "map-config-inf",
        ("map", "{tiny}", "--rig", "{tiny_rig}", "--out", "{out}", "--config", "{config}"),
        prepare=_config("voxel_size_m: .inf\n"),
        message="finite",
    ),
]


@cases_param(CASES)
def test_non_finite_number_refused(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run_case(case, tmp_path, hostile_places, capsys)


def test_strict_json_has_no_nan() -> None:
    import numpy as np

    from anomap.io.jsonfile import finite_or_none, json_text

    data = {"a": math.nan, "b": [1.0, math.inf, np.float32("nan")], "c": np.array([1.0, -np.inf])}
    text = json_text(data)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": [1.0, None]}
    assert finite_or_none({"x": (np.int64(3), np.bool_(True))}) == {"x": [3, True]}


def test_every_pydantic_model_refuses_nan() -> None:
    """Each of anomap's pydantic models is configured with allow_inf_nan=False."""
    import importlib
    import pkgutil

    from pydantic import BaseModel

    import anomap

    lenient = []
    for info in pkgutil.walk_packages(anomap.__path__, "anomap."):
        if info.name.startswith("anomap.cli"):
            continue
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if (
                isinstance(obj, type)
                and issubclass(obj, BaseModel)
                and obj.__module__ == module.__name__
                and obj.model_config.get("allow_inf_nan", True)
            ):
                lenient.append(f"{module.__name__}.{obj.__name__}")
    assert lenient == []
