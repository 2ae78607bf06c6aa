"""Point-cloud files with named per-point fields: PLY, PCD, LAS/LAZ, E57.

``read_point_cloud`` / ``write_point_cloud`` pick the format by the file's extension
(case-insensitive) from :data:`POINT_CLOUD_FORMATS`, a plain dict of registry entries.

What survives a round trip (write, then read):

- PLY, PCD: positions and every field bit for bit, dtypes included (NaN points are kept; call
  ``cloud.finite()`` to drop them). (N, 1) fields come back as (N,); bool fields as uint8.
- LAS/LAZ: positions to the 0.1 mm grid LAS stores (integers times a 1e-4 m scale), standard
  dimensions (``intensity``, ``classification``, ``gps_time``, ``rgb``) in their LAS dtypes, all
  other fields exactly as extra dimensions.
- E57: positions, ``intensity`` (float32) and ``rgb``; other fields are dropped with a
  DataQualityWarning, since E57 has no place for them.

Fields named ``name_0 .. name_{k-1}`` in a file come back as one (N, k) field ``name``.
Writes are atomic: the file is written beside the target and moved over it when complete.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import Protocol

from anomap.core.pointcloud import PointCloud
from anomap.errors import FormatError, InputError
from anomap.inputs import check_input_file
from anomap.io.pointcloud._common import Encoding
from anomap.io.pointcloud.e57 import E57Format
from anomap.io.pointcloud.las import LasFormat
from anomap.io.pointcloud.pcd import PcdFormat
from anomap.io.pointcloud.ply import PlyFormat

__all__ = [
    "POINT_CLOUD_FORMATS",
    "Encoding",
    "PointCloudFormat",
    "format_for_path",
    "read_point_cloud",
    "write_point_cloud",
]


class PointCloudFormat(Protocol):
    """One point-cloud file format: the suffixes it owns and how to read and write it."""

    @property
    def name(self) -> str: ...

    @property
    def suffixes(self) -> tuple[str, ...]:
        """Lower-case file suffixes with the dot (``.las``, ``.laz``)."""
        ...

    @property
    def encodings(self) -> tuple[Encoding, ...]:
        """The ``encoding`` values ``write`` accepts."""
        ...

    def read(self, path: Path) -> PointCloud:
        """The cloud in an existing file; FormatError when the file is corrupt."""
        ...

    def write(self, path: Path, cloud: PointCloud, *, encoding: Encoding) -> None:
        """Write ``cloud`` to ``path`` (the caller makes it atomic); never modifies ``cloud``."""
        ...


_FORMATS: tuple[PointCloudFormat, ...] = (PlyFormat(), PcdFormat(), LasFormat(), E57Format())

POINT_CLOUD_FORMATS: dict[str, PointCloudFormat] = {
    suffix: fmt for fmt in _FORMATS for suffix in fmt.suffixes
}
"""Suffix (lower case, with the dot) -> format."""


def format_for_path(path: Path | str) -> PointCloudFormat:
    """The registry entry for ``path``'s extension; FormatError naming the supported ones."""
    suffix = Path(path).suffix.lower()
    fmt = POINT_CLOUD_FORMATS.get(suffix)
    if fmt is None:
        msg = (
            f"{path}: unknown point-cloud extension {suffix or '(none)'!r}; "
            f"use one of {', '.join(POINT_CLOUD_FORMATS)}"
        )
        raise FormatError(msg)
    return fmt


def read_point_cloud(path: Path | str) -> PointCloud:
    """The cloud stored in ``path`` (.ply .pcd .las .laz .e57, any case).

    Returns positions (N, 3) float64 in the file's frame and its per-point fields by name.
    Raises FormatError (unknown extension, corrupt or truncated file) or InputError (missing).
    """
    path = Path(path)
    fmt = format_for_path(path)
    check_input_file(path, what="point-cloud file")
    try:
        return fmt.read(path)
    except OSError as err:
        msg = f"cannot read point-cloud file {path}: {err}; check it is readable"
        raise InputError(msg) from err


def write_point_cloud(
    path: Path | str, cloud: PointCloud, *, encoding: Encoding = "binary"
) -> Path:
    """Write ``cloud`` to ``path`` in the format its extension names; returns the path.

    encoding: ``binary`` (all formats), ``ascii`` (PLY, PCD), ``binary_compressed`` (PCD, LZF).
    The file appears complete or not at all: it is written to a hidden file in the same folder
    and moved over ``path``. ``cloud`` is never modified.
    """
    path = Path(path)
    fmt = format_for_path(path)
    if encoding not in fmt.encodings:
        msg = (
            f"{path}: {fmt.name} cannot be written with encoding={encoding!r}; "
            f"use one of {', '.join(map(repr, fmt.encodings))}"
        )
        raise InputError(msg)
    if not path.parent.is_dir():
        msg = f"cannot write {path}: folder {path.parent} does not exist; create it first"
        raise InputError(msg)
    if path.is_dir():
        msg = f"cannot write {path}: it is a folder; choose a file name"
        raise InputError(msg)
    # Same folder, so os.replace is a rename on one file system; the suffix is kept for writers
    # (libraries) that look at it.
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.tmp{path.suffix}")
    try:
        fmt.write(tmp, cloud, encoding=encoding)
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        msg = f"cannot write {path}: {err}; check the folder is writable and has space"
        raise InputError(msg) from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
