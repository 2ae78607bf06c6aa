"""The content-addressed store: the catalog's files (maps, images, JSON) in a folder beside the
database, each named by the sha256 of its bytes (``ab/cd/abcd...``), so the same file added by
two inspections is kept once and :meth:`BlobStore.verify` can re-hash what it holds.

Every write is a temporary file in ``tmp/`` of the store, renamed into place once whole: a
reader never sees half a blob. A blob already there is not written again.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from anomap.errors import CatalogError

_CHUNK = 1 << 20


def sha256_file(path: Path) -> tuple[str, int]:
    """(sha256 hex, size in bytes) of the file at ``path``, read in 1 MiB blocks."""
    h = hashlib.sha256()
    size = 0
    with path.open("rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            h.update(block)
            size += len(block)
    return h.hexdigest(), size


@dataclass(frozen=True, slots=True)
class BlobProblem:
    """A blob the store does not hold as it should: ``missing`` or ``mismatch`` (its bytes
    hash to ``actual``)."""

    sha256: str
    problem: str
    actual: str = ""

    def text(self) -> str:
        if self.problem == "missing":
            return f"blob {self.sha256} is missing"
        return f"blob {self.sha256} is corrupt (its bytes hash to {self.actual})"


class BlobStore:
    """The store folder ``root`` (made on the first write)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def path(self, sha256: str) -> Path:
        """Where the blob ``sha256`` lives (whether or not it is there)."""
        if len(sha256) != 64 or any(c not in "0123456789abcdef" for c in sha256):
            msg = f"{sha256!r} is not a sha256 (64 lower-case hex digits)"
            raise CatalogError(msg)
        return self.root / sha256[:2] / sha256[2:4] / sha256

    def has(self, sha256: str) -> bool:
        return self.path(sha256).is_file()

    def put_file(self, src: Path) -> tuple[str, int, bool]:
        """Copy ``src`` into the store. Returns (sha256, size in bytes, whether this call
        wrote it: False when the blob was there already)."""
        tmp_dir = self.root / "tmp"
        tmp_dir.mkdir(parents=True, exist_ok=True)
        h = hashlib.sha256()
        size = 0
        fd, tmp_name = tempfile.mkstemp(prefix=".blob.", dir=tmp_dir)
        tmp = Path(tmp_name)
        try:
            with os.fdopen(fd, "wb") as out, src.open("rb") as f:
                for block in iter(lambda: f.read(_CHUNK), b""):
                    h.update(block)
                    size += len(block)
                    out.write(block)
                out.flush()
                os.fsync(out.fileno())
            digest = h.hexdigest()
            target = self.path(digest)
            if target.is_file():
                return digest, size, False
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp.chmod(0o444)
            tmp.replace(target)
            return digest, size, True
        finally:
            if tmp.exists():
                tmp.unlink()

    def remove(self, sha256: str) -> None:
        """Delete a blob (an add that failed takes back the blobs it wrote)."""
        self.path(sha256).unlink(missing_ok=True)

    def read_bytes(self, sha256: str) -> bytes:
        path = self.path(sha256)
        if not path.is_file():
            msg = f"blob {sha256} is not in the store {self.root}; run `anomap catalog verify`"
            raise CatalogError(msg)
        return path.read_bytes()

    def check(self, sha256: str) -> BlobProblem | None:
        """Re-hash one blob: None when its bytes still hash to its name."""
        path = self.path(sha256)
        if not path.is_file():
            return BlobProblem(sha256, "missing")
        actual, _ = sha256_file(path)
        return None if actual == sha256 else BlobProblem(sha256, "mismatch", actual)

    def names(self) -> Iterator[str]:
        """Every blob name in the folder (referenced or not)."""
        if not self.root.is_dir():
            return
        for p in self.root.glob("??/??/*"):
            if p.is_file() and len(p.name) == 64:
                yield p.name
