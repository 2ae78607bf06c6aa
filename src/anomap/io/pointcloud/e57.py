"""E57 point clouds through pye57 (libE57Format).

E57 holds a fixed set of per-point values; anomap writes and reads:

- positions as cartesianX/Y/Z in double precision (pye57's own ``write_scan_raw`` stores single
  precision, which would move map coordinates by millimetres, so the scan is written here with
  pye57's libe57 bindings);
- ``intensity`` (read back as float32, the type pye57 reads into);
- (N, 3) uint8 ``rgb``/``colors`` as colorRed/Green/Blue (read back as ``rgb``).

Other fields have no place in E57: they are dropped with a DataQualityWarning naming them. E57
cannot mark NaN coordinates as data either, so clouds with non-finite positions are refused.

Reading merges every scan of the file into one cloud with each scan's pose applied, and adds a
``scan`` field (uint32 scan index) when the file holds more than one scan. Points flagged invalid
(cartesianInvalidState) are left out, as pye57 does.
"""

from __future__ import annotations

import uuid
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud
from anomap.core.transforms import R_to_quat_xyzw
from anomap.errors import DataQualityWarning, FormatError, InputError
from anomap.io.pointcloud._common import COLOUR_NAMES, Encoding, check_encoding

_COLOUR_DIMS = ("colorRed", "colorGreen", "colorBlue")
_CHUNK = 1 << 20


def _scan_fields(cloud: PointCloud) -> dict[str, NDArray[np.generic]]:
    """The cloud as E57 per-point arrays; warns about the fields E57 cannot carry."""
    if not np.isfinite(cloud.positions).all():
        bad = int((~np.isfinite(cloud.positions).all(axis=1)).sum())
        msg = f"E57 cannot hold the {bad} NaN/inf positions of this cloud; write cloud.finite()"
        raise InputError(msg)
    data: dict[str, NDArray[np.generic]] = {
        "cartesianX": np.ascontiguousarray(cloud.positions[:, 0]),
        "cartesianY": np.ascontiguousarray(cloud.positions[:, 1]),
        "cartesianZ": np.ascontiguousarray(cloud.positions[:, 2]),
    }
    dropped: list[str] = []
    for name, values in cloud.fields.items():
        if name == "intensity" and values.ndim == 1 and values.dtype.kind in "iuf":
            data["intensity"] = values.astype(np.float32)
            if not np.array_equal(data["intensity"], values, equal_nan=True):
                msg = f"E57 intensity is float32; field 'intensity' ({values.dtype}) was rounded"
                warnings.warn(msg, DataQualityWarning, stacklevel=2)
        elif (
            name in COLOUR_NAMES
            and values.dtype == np.uint8
            and values.shape[1:] == (3,)
            and "colorRed" not in data
        ):
            for i, dim in enumerate(_COLOUR_DIMS):
                data[dim] = np.ascontiguousarray(values[:, i])
        else:
            dropped.append(name)
    if dropped:
        msg = (
            f"E57 holds only positions, intensity and (N, 3) uint8 rgb; fields "
            f"{', '.join(dropped)} were not written (use PLY, PCD or LAS to keep them)"
        )
        warnings.warn(msg, DataQualityWarning, stacklevel=2)
    return data


def _write_scan(
    e57: Any, data: dict[str, NDArray[np.generic]], T_file_scan: NDArray[np.float64], name: str
) -> None:
    """Append one scan to an open pye57 writer, mirroring ``write_scan_raw`` in double precision."""
    from pye57 import libe57

    imf = e57.image_file
    n = int(data["cartesianX"].shape[0])
    scan = libe57.StructureNode(imf)
    scan.set("guid", libe57.StringNode(imf, f"{{{uuid.uuid4()}}}"))
    scan.set("name", libe57.StringNode(imf, name))
    scan.set("description", libe57.StringNode(imf, "written by anomap"))

    xyz = np.stack([data[d] for d in ("cartesianX", "cartesianY", "cartesianZ")], axis=1)
    lo = xyz.min(axis=0) if n else np.zeros(3)
    hi = xyz.max(axis=0) if n else np.zeros(3)
    bounds = libe57.StructureNode(imf)
    for i, axis in enumerate("xyz"):
        bounds.set(f"{axis}Minimum", libe57.FloatNode(imf, float(lo[i])))
        bounds.set(f"{axis}Maximum", libe57.FloatNode(imf, float(hi[i])))
    scan.set("cartesianBounds", bounds)

    q_xyzw = R_to_quat_xyzw(T_file_scan[:3, :3])
    pose = libe57.StructureNode(imf)
    rotation = libe57.StructureNode(imf)
    for axis, value in zip("wxyz", (q_xyzw[3], *q_xyzw[:3]), strict=True):
        rotation.set(axis, libe57.FloatNode(imf, float(value)))
    translation = libe57.StructureNode(imf)
    for i, axis in enumerate("xyz"):
        translation.set(axis, libe57.FloatNode(imf, float(T_file_scan[i, 3])))
    pose.set("rotation", rotation)
    pose.set("translation", translation)
    scan.set("pose", pose)

    proto = libe57.StructureNode(imf)
    names = ["cartesianX", "cartesianY", "cartesianZ"]
    for i, dim in enumerate(names):
        mid = float((lo[i] + hi[i]) / 2)
        proto.set(dim, libe57.FloatNode(imf, mid, libe57.E57_DOUBLE, float(lo[i]), float(hi[i])))
    if "intensity" in data:
        values = data["intensity"]
        i_lo = float(values.min()) if n else 0.0
        i_hi = float(values.max()) if n else 0.0
        proto.set("intensity", libe57.FloatNode(imf, i_lo, libe57.E57_SINGLE, i_lo, i_hi))
        limits = libe57.StructureNode(imf)
        limits.set("intensityMinimum", libe57.FloatNode(imf, i_lo))
        limits.set("intensityMaximum", libe57.FloatNode(imf, i_hi))
        scan.set("intensityLimits", limits)
        names.append("intensity")
    if "colorRed" in data:
        limits = libe57.StructureNode(imf)
        for dim in _COLOUR_DIMS:
            proto.set(dim, libe57.IntegerNode(imf, 0, 0, 255))
            limits.set(f"{dim}Minimum", libe57.IntegerNode(imf, 0))
            limits.set(f"{dim}Maximum", libe57.IntegerNode(imf, 255))
        scan.set("colorLimits", limits)
        names += list(_COLOUR_DIMS)

    codecs = libe57.VectorNode(imf, True)
    points = libe57.CompressedVectorNode(imf, proto, codecs)
    scan.set("points", points)
    e57.data3d.append(scan)

    capacity = max(1, min(n, _CHUNK))
    buffers = libe57.VectorSourceDestBuffer()
    chunks: dict[str, NDArray[np.generic]] = {}
    for dim in names:
        chunks[dim] = np.empty(capacity, dtype=data[dim].dtype)
        buffers.append(libe57.SourceDestBuffer(imf, dim, chunks[dim], capacity, True, True))
    writer = points.writer(buffers)
    for start in range(0, n, capacity):
        stop = min(n, start + capacity)
        for dim in names:
            chunks[dim][: stop - start] = data[dim][start:stop]
        writer.write(stop - start)
    writer.close()


def write_e57_scans(
    path: Path,
    scans: Sequence[tuple[PointCloud, NDArray[np.float64]]],
    *,
    encoding: Encoding = "binary",
) -> None:
    """Write one E57 scan per ``(cloud in scan frame, T_file_scan 4x4)``."""
    import pye57

    check_encoding(encoding, ("binary",), format_name="E57")
    prepared = [(_scan_fields(cloud), np.asarray(T, dtype=np.float64)) for cloud, T in scans]
    e57 = pye57.E57(str(path), mode="w")
    try:
        for i, (data, T) in enumerate(prepared):
            _write_scan(e57, data, T, f"scan {i}")
    finally:
        e57.close()


def write_e57(path: Path, cloud: PointCloud, *, encoding: Encoding = "binary") -> None:
    """Write ``cloud`` as a single E57 scan with identity pose; see the module doc."""
    write_e57_scans(path, [(cloud, np.eye(4))], encoding=encoding)


def _first_line(err: Exception) -> str:
    # libE57 appends a multi-line debug dump to its messages.
    lines = str(err).strip().splitlines()
    return lines[0] if lines else type(err).__name__


def _empty_scan(point_fields: Sequence[str]) -> dict[str, NDArray[np.generic]]:
    dims = ["cartesianX", "cartesianY", "cartesianZ", "intensity", *_COLOUR_DIMS]
    return {d: np.zeros(0) for d in dims if d in point_fields or d.startswith("cartesian")}


def _min_record_bits(points: Any) -> int:
    """The fewest bits one point of a scan takes in the file: floats are stored whole (32 or 64
    bits), integers in the bits their declared range needs (a constant takes none)."""
    from pye57 import libe57

    proto = libe57.StructureNode(points.prototype())
    bits = 0
    for i in range(proto.childCount()):
        node = proto.get(i)
        kind = node.type()
        if kind == libe57.E57_FLOAT:
            bits += 64 if libe57.FloatNode(node).precision() == libe57.E57_DOUBLE else 32
        elif kind == libe57.E57_INTEGER:
            n = libe57.IntegerNode(node)
            bits += (int(n.maximum()) - int(n.minimum())).bit_length()
        elif kind == libe57.E57_SCALED_INTEGER:
            n = libe57.ScaledIntegerNode(node)
            bits += (int(n.maximum()) - int(n.minimum())).bit_length()
    return bits


def _check_point_count(path: Path, index: int, header: Any, file_size: int) -> None:
    """FormatError when a scan's XML declares more points than the file can hold: pye57
    allocates the declared count for every field before libE57 reads the first point."""
    need = header.point_count * _min_record_bits(header.points) // 8
    if need > file_size:
        msg = (
            f"{path}: scan {index} says it holds {header.point_count} points (at least {need} "
            f"bytes), the file holds {file_size} bytes; the file is truncated or corrupt: "
            "re-export or re-download it"
        )
        raise FormatError(msg)


def read_e57(path: Path) -> PointCloud:
    """Every scan of an E57 file merged into one cloud, each moved by its pose into the file frame.

    positions: (N, 3) float64; fields ``intensity`` (float32) and ``rgb`` (N, 3) uint8 when every
    scan has them, and ``scan`` (uint32) when there is more than one scan.
    """
    import pye57

    try:
        e57 = pye57.E57(str(path), mode="r")
    except Exception as err:  # libE57 raises its own exception types for every kind of damage
        msg = f"{path}: not a readable E57 file ({_first_line(err)}); re-export or re-download it"
        raise FormatError(msg) from err
    try:
        scans = []
        file_size = path.stat().st_size
        for i in range(e57.scan_count):
            header = e57.get_header(i)
            _check_point_count(path, i, header, file_size)
            if header.point_count == 0:
                # libE57 cannot open a reader on an empty points vector.
                scans.append(_empty_scan(header.point_fields))
                continue
            scans.append(
                e57.read_scan(
                    i, transform=True, intensity=True, colors=True, ignore_missing_fields=True
                )
            )
    except FormatError:
        raise
    except Exception as err:
        msg = (
            f"{path}: scan data of this E57 file cannot be read ({_first_line(err)}); re-export it"
        )
        raise FormatError(msg) from err
    finally:
        e57.close()
    if not scans:
        return PointCloud(np.zeros((0, 3)))
    positions = np.concatenate(
        [np.stack([s["cartesianX"], s["cartesianY"], s["cartesianZ"]], axis=1) for s in scans]
    ).astype(np.float64)
    fields: dict[str, NDArray[np.generic]] = {}
    if all("intensity" in s for s in scans):
        fields["intensity"] = np.concatenate([s["intensity"] for s in scans]).astype(np.float32)
    if all(all(d in s for d in _COLOUR_DIMS) for s in scans):
        fields["rgb"] = np.concatenate(
            [np.stack([s[d] for d in _COLOUR_DIMS], axis=1) for s in scans]
        ).astype(np.uint8)
    if len(scans) > 1:
        sizes = [len(s["cartesianX"]) for s in scans]
        fields["scan"] = np.repeat(np.arange(len(scans), dtype=np.uint32), sizes)
    return PointCloud(positions, fields)


class E57Format:
    """Registry entry for ``.e57``."""

    name = "E57"
    suffixes: tuple[str, ...] = (".e57",)
    encodings: tuple[Encoding, ...] = ("binary",)

    def read(self, path: Path) -> PointCloud:
        return read_e57(path)

    def write(self, path: Path, cloud: PointCloud, *, encoding: Encoding) -> None:
        write_e57(path, cloud, encoding=encoding)
