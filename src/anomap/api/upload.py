"""An uploaded output folder -> a folder on disk that ``catalog add`` reads: a zip (one
``file`` part ending in .zip) or the folder's files as multipart parts whose file names are
their paths in it (a browser's folder upload). Paths are checked (relative, no ``..``, no
links), and sizes and counts are bounded before anything is written.
"""

from __future__ import annotations

import shutil
import stat
import zipfile
from collections.abc import Sequence
from pathlib import Path, PurePosixPath
from typing import BinaryIO

from anomap.errors import InputError

MAX_FILES = 100_000
#: The most an upload may unpack to (bytes).
MAX_BYTES = 32 * 2**30


def safe_relative(name: str) -> PurePosixPath:
    """``name`` as a relative path inside the folder; InputError for anything else."""
    p = PurePosixPath(name.replace("\\", "/"))
    if not name or p.is_absolute() or any(part in ("", "..") for part in p.parts) or ":" in name:
        msg = f"upload: {name[:200]!r} is not a relative path inside the folder"
        raise InputError(msg)
    return p


def _root_of(dest: Path) -> Path:
    """The folder that holds inspection.json: ``dest`` or its one sub-folder."""
    if (dest / "inspection.json").is_file():
        return dest
    subs = [p for p in dest.iterdir() if p.is_dir()]
    if len(subs) == 1 and (subs[0] / "inspection.json").is_file():
        return subs[0]
    return dest


def unpack_zip(src: BinaryIO, dest: Path, *, max_bytes: int = MAX_BYTES) -> Path:
    """Unpack the zip ``src`` into ``dest``; returns the output folder inside it."""
    try:
        archive = zipfile.ZipFile(src)
    except zipfile.BadZipFile as err:
        msg = f"upload: not a zip file ({err}); zip the output folder or send its files"
        raise InputError(msg) from err
    with archive:
        members = archive.infolist()
        if len(members) > MAX_FILES:
            msg = f"upload: {len(members)} files; at most {MAX_FILES}"
            raise InputError(msg)
        if sum(m.file_size for m in members) > max_bytes:
            msg = f"upload: it unpacks to more than {max_bytes} bytes"
            raise InputError(msg)
        for m in members:
            rel = safe_relative(m.filename.rstrip("/") if m.is_dir() else m.filename)
            mode = m.external_attr >> 16
            if stat.S_ISLNK(mode):
                msg = f"upload: {m.filename!r} is a link; links are not taken"
                raise InputError(msg)
            target = dest / rel
            if m.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                with archive.open(m) as fin, target.open("wb") as fout:
                    shutil.copyfileobj(fin, fout, 1 << 20)
            except (zipfile.BadZipFile, OSError, EOFError) as err:
                msg = f"upload: {m.filename!r} cannot be unpacked ({err})"
                raise InputError(msg) from err
    return _root_of(dest)


def write_parts(
    parts: Sequence[tuple[str, BinaryIO]], dest: Path, *, max_bytes: int = MAX_BYTES
) -> Path:
    """Write each (path in the folder, data) part under ``dest``; returns the output folder."""
    if len(parts) > MAX_FILES:
        msg = f"upload: {len(parts)} files; at most {MAX_FILES}"
        raise InputError(msg)
    total = 0
    for name, data in parts:
        target = dest / safe_relative(name)
        target.parent.mkdir(parents=True, exist_ok=True)
        with target.open("wb") as fout:
            while block := data.read(1 << 20):
                total += len(block)
                if total > max_bytes:
                    msg = f"upload: more than {max_bytes} bytes"
                    raise InputError(msg)
                fout.write(block)
    return _root_of(dest)
