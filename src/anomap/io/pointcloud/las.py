"""LAS / LAZ point clouds through laspy (LAZ compression by the lazrs backend).

LAS stores positions as int32 counts of a scale plus an offset. anomap writes scale 1e-4 m on
every axis and the offset at the centre of the cloud's bounding box, so a round trip is exact to
the 0.1 mm grid (every coordinate moves by at most 0.05 mm) for clouds up to ±214 km from their
centre. LAS cannot hold NaN/inf positions: drop them first with ``cloud.finite()``.

Written as LAS 1.4, point format 6 (7 when the cloud has colours). Fields:

- ``intensity`` -> the standard uint16 dimension, ``classification`` -> uint8, ``gps_time`` ->
  float64, (N, 3) ``rgb``/``colors`` -> red/green/blue uint16 (uint8 colours scaled by 257, the
  usual convention). A field goes to its standard dimension only when no value changes (e.g. a
  float ``intensity`` of integers 0..65535); otherwise InputError says how to convert it.
  They read back in LAS dtypes (uint16, uint8, float64; colours that are all multiples of 257 as
  uint8, else uint16).
- every other field -> an extra-bytes dimension of its own dtype ((N, k) as ``name_0..``).

On read, standard dimensions that are zero for every point carry nothing and are left out, so a
cloud without intensity does not come back with a zero ``intensity``; the other standard
dimensions of a foreign file (``return_number``, ``scan_angle``, ...) come back by laspy's names.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud
from anomap.errors import FormatError, InputError
from anomap.io.pointcloud._common import (
    COLOUR_NAMES,
    Encoding,
    check_encoding,
    check_field_names,
    field_columns,
    group_columns,
    narrow_dtype,
)

SCALE_M = 1e-4
"""LAS position grid anomap writes: positions round-trip to within SCALE_M / 2."""

_STANDARD: dict[str, np.dtype[np.generic]] = {
    "intensity": np.dtype(np.uint16),
    "classification": np.dtype(np.uint8),
    "gps_time": np.dtype(np.float64),
}
_EXTRA_ALLOWED = [np.dtype(d) for d in ("u1", "i1", "u2", "i2", "u4", "i4", "u8", "i8", "f4", "f8")]
_RGB_DIMS = ("red", "green", "blue")
# public header block sizes: LAS 1.2 (the counts this reads are in it) and 1.4 (EVLRs)
_HEADER_12 = 227
_HEADER_14 = 375
_MAX_EXTRA_NAME = 32
_INT32_MAX = 2**31 - 1


def _standard(name: str, values: NDArray[np.generic], dtype: np.dtype[np.generic]) -> NDArray[Any]:
    cast = values.astype(dtype)
    same = np.array_equal(cast, values, equal_nan=False) if values.size else True
    if not same:
        limits = ""
        if dtype.kind in "iu":
            info = np.iinfo(dtype.str)
            limits = f" integers {info.min}..{info.max}"
        msg = (
            f"LAS stores {name!r} as {dtype}{limits}, and field {name!r} ({values.dtype}) has "
            f"values that would change; scale and round it first (e.g. "
            f"np.round(v * 65535).astype(np.uint16) for intensity in 0..1) or rename the field "
            f"to keep it as an extra dimension"
        )
        raise InputError(msg)
    return cast


def _quantize(positions: NDArray[np.float64]) -> tuple[NDArray[np.int32], NDArray[np.float64]]:
    """Integer counts of SCALE_M and the offset they are counted from."""
    if not np.isfinite(positions).all():
        bad = int((~np.isfinite(positions).all(axis=1)).sum())
        msg = f"LAS cannot hold the {bad} NaN/inf positions of this cloud; write cloud.finite()"
        raise InputError(msg)
    if positions.shape[0] == 0:
        return np.zeros((0, 3), np.int32), np.zeros(3)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    offset = np.round((lo + hi) / 2.0)
    counts = np.round((positions - offset) / SCALE_M)
    if np.abs(counts).max() > _INT32_MAX:
        span = float((hi - lo).max())
        msg = (
            f"the cloud spans {span:.0f} m, more than LAS can hold at {SCALE_M} m resolution "
            f"({2 * _INT32_MAX * SCALE_M:.0f} m); split it into tiles"
        )
        raise InputError(msg)
    return counts.astype(np.int32), offset


def write_las(
    path: Path, cloud: PointCloud, *, encoding: Encoding = "binary", compress: bool
) -> None:
    """Write ``cloud`` as LAS 1.4 (LAZ when ``compress``); see the module doc for the mapping."""
    import laspy

    check_encoding(encoding, ("binary",), format_name="LAS")
    colour_fields = [n for n in COLOUR_NAMES if n in cloud.fields]
    if len(colour_fields) > 1:
        msg = "the cloud has both 'rgb' and 'colors'; LAS holds one colour: drop one of them"
        raise InputError(msg)
    rgb = cloud.fields[colour_fields[0]] if colour_fields else None
    if rgb is not None and (rgb.shape[1:] != (3,) or rgb.dtype not in (np.uint8, np.uint16)):
        msg = (
            f"LAS colours are (N, 3) uint8 or uint16; field {colour_fields[0]!r} is "
            f"{rgb.shape[1:]} {rgb.dtype}: convert it, or rename it to keep it as extra dimensions"
        )
        raise InputError(msg)
    standard: dict[str, NDArray[Any]] = {}
    extra: list[tuple[str, NDArray[Any]]] = []
    for name, values in cloud.fields.items():
        if name in colour_fields:
            continue
        if name in _STANDARD:
            if values.ndim != 1:
                msg = f"LAS {name!r} is one value per point; field {name!r} has {values.shape}"
                raise InputError(msg)
            standard[name] = _standard(name, values, _STANDARD[name])
        else:
            extra += field_columns(name, values)
    reserved = {d.lower() for d in laspy.PointFormat(7).standard_dimension_names} | {"x", "y", "z"}
    check_field_names([n for n, _ in extra], format_name="LAS", reserved=reserved)
    for name, _ in extra:
        if len(name) > _MAX_EXTRA_NAME:
            msg = f"LAS extra dimension names hold {_MAX_EXTRA_NAME} characters; shorten {name!r}"
            raise InputError(msg)
    extra = [(n, narrow_dtype(n, v, _EXTRA_ALLOWED, format_name="LAS")) for n, v in extra]

    counts, offset = _quantize(cloud.positions)
    header = laspy.LasHeader(point_format=7 if rgb is not None else 6, version="1.4")
    header.scales = np.full(3, SCALE_M)
    header.offsets = offset
    header.add_extra_dims([laspy.ExtraBytesParams(name=n, type=v.dtype) for n, v in extra])
    las = laspy.LasData(header)
    # Fill a zeroed record directly: assigning a dimension of a 0-point LasData resizes it.
    las.points = laspy.ScaleAwarePointRecord.zeros(len(cloud), header=header)
    las.X, las.Y, las.Z = counts[:, 0], counts[:, 1], counts[:, 2]
    for name, values in standard.items():
        las[name] = values
    if rgb is not None:
        rgb16 = rgb.astype(np.uint16) * np.uint16(257) if rgb.dtype == np.uint8 else rgb
        for i, dim in enumerate(_RGB_DIMS):
            las[dim] = rgb16[:, i]
    for name, values in extra:
        las[name] = values
    import laspy.errors

    try:
        las.write(str(path), do_compress=compress, laz_backend=laspy.LazBackend.Lazrs)
    except laspy.errors.LaspyException as err:
        msg = f"laspy could not write {path}: {err}"
        raise InputError(msg) from err


def _check_record_counts(path: Path) -> None:
    """FormatError when the header's VLR or EVLR count cannot fit in the file.

    laspy reads as many records as the header counts without looking at the file's size, so a
    count of 4e9 in a 1 KiB file loops (and allocates) for hours. Each VLR has a 54-byte header,
    each EVLR (LAS 1.4) a 60-byte one; the public header block gives the counts and offsets.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(_HEADER_14)
    if len(head) < _HEADER_12 or head[:4] != b"LASF":
        return  # laspy says what is wrong with it
    (header_size,) = struct.unpack_from("<H", head, 94)
    (n_vlrs,) = struct.unpack_from("<I", head, 100)
    if n_vlrs * 54 > size - header_size:
        msg = (
            f"{path}: header says {n_vlrs} variable-length records (at least {n_vlrs * 54} "
            f"bytes), the file holds {size} bytes; the file is corrupt: re-export or "
            "re-download it"
        )
        raise FormatError(msg)
    if head[25] >= 4 and len(head) >= _HEADER_14:
        (start,) = struct.unpack_from("<Q", head, 235)
        (n_evlrs,) = struct.unpack_from("<I", head, 243)
        if n_evlrs and (start > size or n_evlrs * 60 > size - start):
            msg = (
                f"{path}: header says {n_evlrs} extended variable-length records from byte "
                f"{start}, the file holds {size} bytes; the file is corrupt: re-export or "
                "re-download it"
            )
            raise FormatError(msg)
    if head[104] & 0xC0:  # LAZ: the point format's compression bits
        (offset,) = struct.unpack_from("<I", head, 96)
        (record,) = struct.unpack_from("<H", head, 105)
        _check_chunk_count(path, offset, max(1, record), size)


def _check_chunk_count(path: Path, points_at: int, record: int, size: int) -> None:
    """FormatError when a LAZ chunk table counts more chunks than the file can hold.

    lazrs allocates 16 bytes per counted chunk before it reads one, and aborts the whole
    process (a Rust allocation failure, no exception) when that fails. Every chunk starts with
    one raw point record, so the count is at most the file's size over the record size.
    The table's offset is the int64 at the start of the point data (-1: in the last 8 bytes).
    """
    with path.open("rb") as f:
        f.seek(points_at)
        raw = f.read(8)
        if len(raw) < 8:
            return  # cut before the point data: lazrs says so
        (table_at,) = struct.unpack("<q", raw)
        if table_at == -1 and size >= 8:
            f.seek(size - 8)
            (table_at,) = struct.unpack("<q", f.read(8))
        if not 0 <= table_at <= size - 8:
            return  # no table to read: lazrs decodes the chunks in order
        f.seek(table_at)
        _version, chunks = struct.unpack("<II", f.read(8))
    if chunks * record > size:
        msg = (
            f"{path}: the LAZ chunk table says {chunks} chunks, more than a {size}-byte file "
            "can hold; the file is corrupt: re-export or re-download it"
        )
        raise FormatError(msg)


def _check_body_size(path: Path) -> None:
    """FormatError when an uncompressed LAS body holds fewer points than its header says."""
    import laspy

    _check_record_counts(path)
    with laspy.open(str(path)) as reader:
        header = reader.header
    if header.are_points_compressed:
        _check_chunk_table(path, header)
        return  # LAZ chunks are decoded by lazrs, which reports a short body itself
    record = header.point_format.size
    have = max(0, path.stat().st_size - header.offset_to_point_data) // record
    if have < header.point_count:
        msg = (
            f"{path}: header says {header.point_count} points ({header.point_count * record} "
            f"bytes), body holds {have}; the file is truncated: re-export or re-download it"
        )
        raise FormatError(msg)


def _check_chunk_table(path: Path, header: Any) -> None:
    """FormatError when a LAZ header declares more points than its chunk table holds.

    laspy allocates the header's point count before lazrs decodes a chunk (a lying count of 4e9
    would ask for 100 GiB); the chunk table says how many points the chunks hold (for fixed-size
    chunks, at most chunk size times their number). A file without a readable table (cut off
    before it) is left to lazrs.
    """
    import lazrs

    try:
        vlr = header.vlrs.get("LasZipVlr")[0]
        with path.open("rb") as f:
            f.seek(header.offset_to_point_data)
            table = lazrs.read_chunk_table(f, lazrs.LazVlr(vlr.record_data))
    except (IndexError, AttributeError, lazrs.LazrsError, OSError, ValueError):
        return
    most = sum(int(n) for n, _ in table)
    if header.point_count > most:
        msg = (
            f"{path}: header says {header.point_count} points, its chunk table holds at most "
            f"{most}; the file is corrupt: re-export or re-download it"
        )
        raise FormatError(msg)


def read_las(path: Path) -> PointCloud:
    """A LAS/LAZ file as a cloud: positions (N, 3) float64 (scale and offset applied), fields."""
    import laspy
    import laspy.errors
    import lazrs

    try:
        _check_body_size(path)
        las = laspy.read(str(path), laz_backend=laspy.LazBackend.Lazrs)
        positions = np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1)
        fmt = las.point_format
        extra_names = list(fmt.extra_dimension_names)
        standard_names = [
            d for d in fmt.dimension_names if d not in extra_names and d not in ("X", "Y", "Z")
        ]
        fields: dict[str, NDArray[np.generic]] = {}
        rgb = None
        if all(d in standard_names for d in _RGB_DIMS):
            rgb = np.stack([np.asarray(las[d]) for d in _RGB_DIMS], axis=1).astype(np.uint16)
        for dim in standard_names:
            if dim in _RGB_DIMS:
                if dim == "red" and rgb is not None and rgb.any():
                    fields["rgb"] = (rgb // 257).astype(np.uint8) if not (rgb % 257).any() else rgb
                continue
            values = np.asarray(las[dim])
            if values.any():
                fields[dim] = np.array(values)
        columns = {name: np.array(las[name]) for name in extra_names}
    except (
        laspy.errors.LaspyException,
        lazrs.LazrsError,
        ValueError,
        EOFError,
        struct.error,
        OverflowError,
    ) as err:
        # laspy parses headers with struct, int.from_bytes and datetime: a damaged one fails
        # in those
        msg = f"{path}: not a readable LAS/LAZ file ({err}); re-export or re-download it"
        raise FormatError(msg) from err
    except MemoryError as err:  # a LAZ without a chunk table to check its point count against
        msg = (
            f"{path}: its header declares more points than fit in memory ({err}); the header "
            "is corrupt: re-export or re-download the file"
        )
        raise FormatError(msg) from err
    except BaseException as err:
        # lazrs is Rust: a damaged LAZ VLR can make it panic, which pyo3 raises as
        # PanicException, a BaseException (so that ``except Exception`` does not swallow it)
        if type(err).__name__ != "PanicException":
            raise
        msg = f"{path}: not a readable LAZ file ({err}); re-export or re-download it"
        raise FormatError(msg) from err
    if positions.shape[0] != las.header.point_count:
        msg = (
            f"{path}: header says {las.header.point_count} points, body holds "
            f"{positions.shape[0]}; the file is truncated"
        )
        raise FormatError(msg)
    return PointCloud(positions, {**fields, **group_columns(columns)})


class LasFormat:
    """Registry entry for ``.las`` and ``.laz`` (compressed by suffix)."""

    name = "LAS"
    suffixes: tuple[str, ...] = (".las", ".laz")
    encodings: tuple[Encoding, ...] = ("binary",)

    def read(self, path: Path) -> PointCloud:
        return read_las(path)

    def write(self, path: Path, cloud: PointCloud, *, encoding: Encoding) -> None:
        write_las(path, cloud, encoding=encoding, compress=path.suffix.lower() == ".laz")
