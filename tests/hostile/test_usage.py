"""Family 1: usage errors are the user's: one line, exit 2 (never "internal error")."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.hostile.harness import Case, cases_param, run_case
from tests.hostile.test_outputs import _clouds


def _empty_folder(tmp: Path, env: object) -> dict[str, Path]:
    (tmp / "empty").mkdir()
    return {"empty": tmp / "empty"}


def _catalog(tmp: Path, env: object) -> dict[str, Path]:
    """``{db}``: a SQLite catalog in ``{tmp}`` holding one inspection with finding F1 (new)."""
    from tests.catalog.helpers import alarm, make_output

    from anomap.jobs.catalog import run_catalog_add

    out = make_output(tmp / "inputs", "a", [alarm(1, [0.0, 0.0, 0.0])])
    run_catalog_add(out, db=f"sqlite:///{tmp / 'c.db'}")
    return {"db": tmp / "c.db"}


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
    # the catalog: bad folders, URLs, databases and steps are one line, and make no database
    Case(
        "catalog-add-no-such-folder",
        ("catalog", "add", "{tmp}/nothing", "--db", "sqlite:///{tmp}/c.db"),
        message="does not exist",
    ),
    Case(
        "catalog-add-not-an-inspect-output",
        ("catalog", "add", "{empty}", "--db", "sqlite:///{tmp}/c.db"),
        prepare=_empty_folder,
        message="not an `anomap inspect` output",
    ),
    Case(
        "catalog-add-zero-tolerance",
        ("catalog", "add", "{tmp}", "--tolerance-m", "0", "--db", "sqlite:///{tmp}/c.db"),
        message="--tolerance-m",
    ),
    Case("catalog-bad-url", ("catalog", "init", "--db", "mysql://u@h/db"), message="--db"),
    Case("catalog-url-not-a-url", ("catalog", "init", "--db", "sqlite://"), message="--db"),
    Case(
        "catalog-unreachable-server",
        ("catalog", "list", "--db", "postgresql+psycopg://nobody@127.0.0.1:1/none"),
        message="cannot open the catalog",
    ),
    Case(
        "catalog-no-catalog-yet",
        ("catalog", "list", "--db", "sqlite:///{tmp}/none.db"),
        message="catalog init",
    ),
    Case(
        "catalog-illegal-transition",
        ("catalog", "status", "F1", "resolved", "--user", "ana", "--db", "sqlite:///{db}"),
        prepare=_catalog,
        message="finding F1 is new; it can go to acknowledged or false_alarm, not resolved",
    ),
    Case(
        "catalog-no-such-finding",
        ("catalog", "status", "F9", "acknowledged", "--user", "ana", "--db", "sqlite:///{db}"),
        prepare=_catalog,
        message="no finding F9",
    ),
    Case(
        "catalog-bad-status-filter",
        ("catalog", "list", "--status", "closed", "--db", "sqlite:///{db}"),
        prepare=_catalog,
        message="--status",
    ),
    Case(
        "catalog-bad-id",
        ("catalog", "show", "X1", "--db", "sqlite:///{db}"),
        prepare=_catalog,
        message="not a catalog ID",
    ),
    # the API's users and server
    Case(
        "user-add-unknown-role",
        ("user", "add", "ana", "--role", "boss", "--db", "sqlite:///{tmp}/c.db"),
        message="--role 'boss' is not a role",
    ),
    Case(
        "user-add-viewer-without-site",
        ("user", "add", "ana", "--role", "viewer", "--db", "sqlite:///{tmp}/c.db"),
        message="needs --site",
    ),
    Case(
        "user-token-no-such-user",
        ("user", "token", "nobody", "--db", "sqlite:///{db}"),
        prepare=_catalog,
        message="no user 'nobody'",
    ),
    Case(
        "serve-bad-port",
        ("serve", "--db", "sqlite:///{tmp}/c.db", "--port", "70000"),
        message="--port 70000",
    ),
]


@cases_param(CASES)
def test_usage_error(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run_case(case, tmp_path, hostile_places, capsys)
