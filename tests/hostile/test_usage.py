"""Family 1: usage errors are the user's: one line, exit 2 (never "internal error")."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.hostile.harness import Case, cases_param, run_case
from tests.hostile.test_outputs import _clouds

CASES = [
    # family 8: a voxel larger than the maps asked for a *larger* one
    Case(
        "align-voxel-larger-than-the-map",
        ("align", "{A}", "{B}", "--voxel", "1e9"),
        prepare=_clouds,
        message="give a smaller --voxel",
    ),
    Case("unknown-option", ("info", "{tiny}", "--jsn"), message="--jsn"),
    Case("missing-rig", ("inspect", "{tiny}", "--out", "{out}"), message="--rig"),
    Case(
        "duration-not-a-number",
        ("sim", "plenum", "--out", "{out}", "--duration", "abc"),
        message="--duration",
    ),
    Case("unknown-command", ("inspekt", "{tiny}"), message="inspekt"),
    Case("history-without-folders", ("history",), message="missing"),
    Case("align-negative-voxel", ("align", "{tiny}", "{tiny}", "--voxel", "-1"), message="voxel"),
    Case("align-nan-voxel", ("align", "{tiny}", "{tiny}", "--voxel", "nan"), message="voxel"),
    Case("bare-anomap", (), message="a command"),
    Case("unknown-subcommand", ("change", "frobnicate"), message="frobnicate"),
    Case("extra-argument", ("info", "{tiny}", "{tiny}"), message="unexpected extra argument"),
    Case(
        "int-option-float", ("sim", "plenum", "--out", "{out}", "--seed", "1.5"), message="--seed"
    ),
]


@cases_param(CASES)
def test_usage_error(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run_case(case, tmp_path, hostile_places, capsys)
