"""The content-addressed store: sha256 names, atomic writes, verification."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from anomap.catalog.store import BlobStore
from anomap.errors import CatalogError


def test_put_is_content_addressed_and_verified(tmp_path: Path) -> None:
    store = BlobStore(tmp_path / "store")
    src = tmp_path / "f.bin"
    src.write_bytes(b"hello map")
    sha, size, wrote = store.put_file(src)
    assert sha == hashlib.sha256(b"hello map").hexdigest() and size == 9 and wrote
    assert store.path(sha) == tmp_path / "store" / sha[:2] / sha[2:4] / sha
    assert store.put_file(src)[2] is False  # already there
    assert list(store.names()) == [sha]
    assert not any((tmp_path / "store" / "tmp").iterdir())
    assert store.check(sha) is None
    path = store.path(sha)
    path.chmod(0o644)
    path.write_bytes(b"hello mop")
    problem = store.check(sha)
    assert problem is not None and problem.problem == "mismatch"
    assert sha in problem.text() and hashlib.sha256(b"hello mop").hexdigest() in problem.text()
    path.unlink()
    missing = store.check(sha)
    assert missing is not None and missing.problem == "missing"


def test_names_must_be_sha256(tmp_path: Path) -> None:
    with pytest.raises(CatalogError, match="sha256"):
        BlobStore(tmp_path).path("../../etc/passwd")
