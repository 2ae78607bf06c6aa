"""Status transitions, the append-only audit log, optimistic concurrency, merge and split."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import select
from tests.catalog.helpers import alarm, make_output

from anomap.catalog.db import Catalog
from anomap.catalog.ingest import add_output
from anomap.catalog.lifecycle import (
    audit_trail,
    merge_assets,
    set_status,
    split_asset,
)
from anomap.catalog.models import Asset, AssetOperation, Finding
from anomap.errors import CatalogError, ConflictError, InputError, TransitionError


@pytest.fixture
def two(catalog: Catalog, tmp_path: Path) -> Catalog:
    add_output(catalog, make_output(tmp_path, "a", [alarm(1, [0, 0, 0]), alarm(2, [5, 0, 0])]))
    return catalog


def test_the_lifecycle_and_its_audit_log(two: Catalog) -> None:
    f, _ = set_status(two, 1, "acknowledged", user="ana", comment="seen on site")
    assert (f.status, f.version) == ("acknowledged", 2)
    set_status(two, 1, "in_work", user="bo")
    f, _ = set_status(two, 1, "resolved", user="bo", comment="fixed")
    assert f.version == 4
    with two.sessions() as s:
        trail = [(a.user_name, a.from_status, a.to_status, a.comment) for a in audit_trail(s, 1)]
    assert trail == [
        ("anomap", None, "new", "found in inspection I1"),
        ("ana", "new", "acknowledged", "seen on site"),
        ("bo", "acknowledged", "in_work", ""),
        ("bo", "in_work", "resolved", "fixed"),
    ]
    set_status(two, 2, "false_alarm", user="ana", comment="sun glint")


def test_illegal_transitions_are_refused_with_one_line(two: Catalog) -> None:
    with pytest.raises(TransitionError) as err:
        set_status(two, 1, "resolved", user="ana")
    assert str(err.value) == (
        "finding F1 is new; it can go to acknowledged or false_alarm, not resolved"
    )
    with pytest.raises(InputError, match="not a status"):
        set_status(two, 1, "done", user="ana")
    with pytest.raises(CatalogError, match="no finding F99"):
        set_status(two, 99, "acknowledged", user="ana")
    with two.sessions() as s:
        assert s.get(Finding, 1).status == "new"  # type: ignore[union-attr]
        assert len(audit_trail(s, 1)) == 1


def test_a_stale_version_is_a_conflict(two: Catalog) -> None:
    set_status(two, 1, "acknowledged", user="ana", expected_version=1)
    with pytest.raises(ConflictError, match="version 2, not 1"):
        set_status(two, 1, "in_work", user="bo", expected_version=1)


def test_the_audit_log_is_append_only(two: Catalog) -> None:
    with two.sessions() as s:
        entry = audit_trail(s, 1)[0]
        entry.comment = "rewritten"
        with pytest.raises(CatalogError, match="append-only"):
            s.commit()
        s.rollback()
        s.delete(audit_trail(s, 1)[0])
        with pytest.raises(CatalogError, match="append-only"):
            s.commit()


def test_merge_and_split_are_recorded(two: Catalog) -> None:
    with two.sessions() as s:
        a1, a2 = (f.asset_id for f in s.scalars(select(Finding).order_by(Finding.id)))
    merge_assets(two, a1, [a2], user="ana", comment="one radiator")
    with two.sessions() as s:
        assert {f.asset_id for f in s.scalars(select(Finding))} == {a1}
        assert s.get(Asset, a2).merged_into_id == a1  # type: ignore[union-attr]
    op = split_asset(two, a1, [2], user="ana", comment="two after all")
    with two.sessions() as s:
        assert s.get(Finding, 2).asset_id == op.target_id != a1  # type: ignore[union-attr]
        ops = [(o.op, o.user_name) for o in s.scalars(select(AssetOperation))]
    assert ops == [("merge", "ana"), ("split", "ana")]
    with pytest.raises(CatalogError, match="merged"):
        merge_assets(two, a1, [a2], user="ana")


def _acknowledge(url: str, store: str, version: int) -> str:
    from anomap.catalog.db import open_catalog

    with open_catalog(url, store_dir=Path(store)) as c:
        try:
            set_status(c, 1, "acknowledged", user="p", expected_version=version)
        except ConflictError:
            return "conflict"
        except TransitionError:
            return "refused"
        return "done"


def test_two_people_changing_one_finding_at_once_one_wins(
    two: Catalog, db_url: str, tmp_path: Path
) -> None:
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        got = pool.starmap(_acknowledge, [(db_url, str(two.store.root), 1)] * 2)
    assert sorted(got) == ["conflict", "done"]
    with two.sessions() as s:
        assert [a.to_status for a in audit_trail(s, 1)] == ["new", "acknowledged"]


def test_the_database_itself_refuses_to_rewrite_the_audit_log(two: Catalog) -> None:
    from sqlalchemy import text
    from sqlalchemy.exc import DatabaseError

    for sql in ("UPDATE audit_log SET comment = 'x'", "DELETE FROM audit_log"):
        with pytest.raises(DatabaseError, match="append-only"), two.writes.begin() as s:
            s.execute(text(sql))
    with two.sessions() as s:
        assert len(audit_trail(s, 1)) == 1
