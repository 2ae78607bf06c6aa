"""PCD point clouds (PCL's format, v0.7; v0.5/v0.6 headers read too): ascii, binary and
binary_compressed (LZF, fields stored column by column).

Fields map to PCD columns with SIZE/TYPE/COUNT:

- (N,) field -> COUNT 1, (N, k) -> COUNT k (read back (N, k)); (N, 1) -> COUNT 1 (read back (N,));
- (N, 3) uint8 ``rgb``/``colors`` -> packed ``rgb`` (0xAARRGGBB, alpha 255, TYPE F like PCL's
  PointXYZRGB; TYPE U in ascii, where a float cannot carry every bit pattern); with an (N,) uint8
  ``alpha`` field -> packed ``rgba`` TYPE U. Packed ``rgb``/``rgba`` columns read back as ``rgb``
  (N, 3) uint8 (and ``alpha`` for ``rgba``);
- (N, 3) float ``normals`` -> ``normal_x normal_y normal_z`` (PCL's PointNormal), read back as
  ``normals``;
- padding columns ``_`` are skipped on read.

Positions are stored as float32 (TYPE F SIZE 4, what PCL's point types expect) when that is
lossless, i.e. every coordinate is a float32 value, else as float64; either way they read back
bit for bit. The VIEWPOINT is read past, not applied (PCL does not apply it to points either).
Organised clouds (HEIGHT > 1) come back as a flat list of WIDTH * HEIGHT points in row-major
order. NaN points are kept as stored (``cloud.finite()`` drops them).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from anomap.core.pointcloud import PointCloud
from anomap.errors import FormatError, InputError
from anomap.io.pointcloud._common import (
    COLOUR_NAMES,
    Encoding,
    check_encoding,
    check_field_names,
    corrupt,
    field_columns,
)

_TYPE_CODES = {("F", 4): "f4", ("F", 8): "f8"} | {
    (t, s): f"{t.lower()}{s}" for t in ("I", "U") for s in (1, 2, 4, 8)
}
_DTYPE_TYPES = {np.dtype(v): k for k, v in _TYPE_CODES.items()}
_PACKED = ("rgb", "rgba")
_NORMALS = ("normal_x", "normal_y", "normal_z")
_MAX_HEADER_LINES = 64


# --- LZF ----------------------------------------------------------------------------------------
# PCL's binary_compressed body is one liblzf stream; python-neo-lzf wraps liblzf itself (C, BSD),
# some 100-360x faster than the pure-Python codec this replaced, and the streams are the same.


def _lzf_max_size(n: int) -> int:
    """liblzf's LZF_MAX_COMPRESSED_SIZE: literal runs of 32 bytes cost one control byte each."""
    return ((n * 33) >> 5) + 1


def lzf_decompress(src: bytes, size: int) -> bytes:
    """The ``size`` bytes an LZF stream decodes to; ValueError when the stream is corrupt or
    decodes to another size."""
    import lzf

    if size <= 0:
        if src:
            msg = f"decodes to at least 1 byte, the header says {size}"
            raise ValueError(msg)
        return b""
    try:
        out = lzf.decompress(bytes(src), size)
    except ValueError as err:
        msg = f"the LZF stream is corrupt ({err})"
        raise ValueError(msg) from err
    if out is None:  # liblzf stops where the output would pass ``size``
        msg = f"decodes to more bytes than the header's {size}, or is corrupt"
        raise ValueError(msg)
    if len(out) != size:
        msg = f"decodes to {len(out)} bytes, the header says {size}"
        raise ValueError(msg)
    return bytes(out)


def lzf_compress(data: bytes) -> bytes:
    """An LZF stream of ``data`` (liblzf), also when it does not get smaller (PCL reads only
    compressed bodies, so incompressible data is stored as literal runs)."""
    import lzf

    if not data:
        return b""
    out = lzf.compress(bytes(data), _lzf_max_size(len(data)))
    if out is None:  # pragma: no cover - liblzf's bound holds for every input
        msg = f"liblzf could not compress {len(data)} bytes within its own bound"
        raise ValueError(msg)
    return bytes(out)


# --- header -------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Column:
    name: str  # "_" for padding
    size: int
    type: str  # F, I, U
    count: int

    @property
    def dtype(self) -> np.dtype[np.generic]:
        if self.name == "_":
            return np.dtype(f"V{self.size}")
        return np.dtype("<" + _TYPE_CODES[(self.type, self.size)])


@dataclass(frozen=True, slots=True)
class _Header:
    columns: tuple[_Column, ...]
    points: int
    data: str
    body_offset: int
    lines: int


def _parse_header(path: Path, raw: bytes) -> _Header:
    values: dict[str, list[str]] = {}
    pos = 0
    lines = 0
    while "DATA" not in values:
        end = raw.find(b"\n", pos)
        if end < 0 or lines > _MAX_HEADER_LINES:
            raise corrupt(path, "no 'DATA' line: the PCD header is incomplete")
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        lines += 1
        if not line or line.startswith("#"):
            continue
        key, *rest = line.split()
        values[key.upper()] = rest
    fields = values.get("FIELDS") or values.get("COLUMNS")
    if not fields:
        raise corrupt(path, "the PCD header has no FIELDS line")
    nf = len(fields)
    try:
        sizes = [int(s) for s in values.get("SIZE", [])]
        types = [t.upper() for t in values.get("TYPE", [])]
        counts = [int(c) for c in values.get("COUNT", ["1"] * nf)]
        width = int(values["WIDTH"][0]) if "WIDTH" in values else None
        height = int(values["HEIGHT"][0]) if "HEIGHT" in values else 1
        if "POINTS" in values:
            points = int(values["POINTS"][0])
        elif width is not None:
            points = width * height
        else:
            raise corrupt(path, "the PCD header has neither POINTS nor WIDTH")
        data = values["DATA"][0].lower()
    except (ValueError, IndexError) as err:
        msg = f"{path}: a number in the PCD header is malformed ({err}); re-export the file"
        raise FormatError(msg) from err
    if not (len(sizes) == len(types) == len(counts) == nf):
        raise corrupt(
            path,
            f"FIELDS names {nf} fields but SIZE/TYPE/COUNT give {len(sizes)}/{len(types)}/"
            f"{len(counts)} entries",
        )
    columns = []
    for name, size, type_, count in zip(fields, sizes, types, counts, strict=True):
        if name != "_" and (type_, size) not in _TYPE_CODES:
            raise corrupt(path, f"field {name!r} has TYPE {type_} SIZE {size}, not a PCD type")
        if count < 1 or points < 0:
            raise corrupt(path, f"field {name!r} has COUNT {count}")
        columns.append(_Column(name, size, type_, count))
    named = [c.name for c in columns if c.name != "_"]
    if len(set(named)) != len(named):
        raise corrupt(path, f"FIELDS repeats a name: {' '.join(fields)}")
    if data not in ("ascii", "binary", "binary_compressed"):
        raise corrupt(path, f"DATA {data!r} is not ascii, binary or binary_compressed")
    return _Header(tuple(columns), points, data, pos, lines)


# --- read ---------------------------------------------------------------------------------------


def _record_dtype(columns: tuple[_Column, ...]) -> np.dtype[np.void]:
    spec: list[tuple[str, np.dtype[np.generic], tuple[int, ...]]] = []
    for j, c in enumerate(columns):
        name = f"__pad{j}" if c.name == "_" else c.name
        spec.append((name, c.dtype, (c.count,) if c.count > 1 else ()))
    return np.dtype(spec)


def _read_binary(path: Path, raw: bytes, h: _Header) -> dict[str, NDArray[np.generic]]:
    dt = _record_dtype(h.columns)
    body = memoryview(raw)[h.body_offset :]
    have = len(body) // dt.itemsize if dt.itemsize else h.points
    if have < h.points:
        raise corrupt(
            path,
            f"header says {h.points} points ({h.points * dt.itemsize} bytes), body holds {have}",
        )
    rec = np.frombuffer(body, dtype=dt, count=h.points)
    return {c.name: rec[c.name].copy() for c in h.columns if c.name != "_"}


def _read_compressed(path: Path, raw: bytes, h: _Header) -> dict[str, NDArray[np.generic]]:
    head = raw[h.body_offset : h.body_offset + 8]
    if len(head) < 8:
        raise corrupt(path, "binary_compressed body has no size words")
    csize, usize = (int(v) for v in np.frombuffer(head, dtype="<u4"))
    point_size = sum(c.size * c.count for c in h.columns)
    if usize != h.points * point_size:
        raise corrupt(
            path,
            f"header says {h.points} points ({h.points * point_size} bytes), the compressed "
            f"body decodes to {usize} bytes",
        )
    comp = raw[h.body_offset + 8 : h.body_offset + 8 + csize]
    if len(comp) < csize:
        raise corrupt(path, f"compressed body should be {csize} bytes, file holds {len(comp)}")
    try:
        data = lzf_decompress(comp, usize) if usize else b""
    except ValueError as err:
        msg = f"{path}: the LZF-compressed body is corrupt ({err}); re-export the file"
        raise FormatError(msg) from err
    out: dict[str, NDArray[np.generic]] = {}
    offset = 0
    for c in h.columns:
        nbytes = h.points * c.size * c.count
        if c.name != "_":
            col = np.frombuffer(data, dtype=c.dtype, count=h.points * c.count, offset=offset)
            out[c.name] = (col.reshape(h.points, c.count) if c.count > 1 else col).copy()
        offset += nbytes
    return out


def _read_ascii(path: Path, raw: bytes, h: _Header) -> dict[str, NDArray[np.generic]]:
    rows = raw[h.body_offset :].splitlines()
    rows = [r for r in rows if r.strip()]
    if len(rows) < h.points:
        raise corrupt(path, f"header says {h.points} points, body holds {len(rows)}")
    rows = rows[: h.points]
    width = sum(c.count for c in h.columns)
    tokens = np.array(b" ".join(rows).split())
    if tokens.size != h.points * width:
        for i, row in enumerate(rows):
            if len(row.split()) != width:
                raise corrupt(
                    path,
                    f"point {i} (line {h.lines + i + 1}) has {len(row.split())} values, "
                    f"the header names {width}",
                )
    table = tokens.reshape(h.points, width)
    out: dict[str, NDArray[np.generic]] = {}
    j = 0
    for c in h.columns:
        cols = table[:, j : j + c.count]
        j += c.count
        if c.name == "_":
            continue
        try:
            if c.name in _PACKED and c.size == 4 and c.count == 1 and c.type == "F":
                values = _parse_packed_ascii(cols[:, 0])
            else:
                values = cols.astype(c.dtype)
        except (ValueError, OverflowError) as err:
            # OverflowError: an integer beyond the field's type (5284991837 in a U4 field)
            msg = f"{path}: field {c.name!r} holds a value that is not {c.type}{c.size}: {err}"
            raise FormatError(msg) from err
        out[c.name] = values[:, 0] if values.ndim == 2 and c.count == 1 else values
    return out


def _parse_packed_ascii(tokens: NDArray[np.bytes_]) -> NDArray[np.float32]:
    """Packed colours in ascii: PCL writes them as the uint32 integer, older tools as a float."""
    as_int = np.char.isdigit(tokens)
    bits = np.zeros(tokens.shape[0], dtype=np.uint32)
    bits[as_int] = tokens[as_int].astype(np.uint64).astype(np.uint32)
    bits[~as_int] = tokens[~as_int].astype(np.float32).view(np.uint32)
    return bits.view(np.float32)


def _unpack(columns: dict[str, NDArray[np.generic]]) -> dict[str, NDArray[np.generic]]:
    """Packed colours as ``rgb`` (N, 3) uint8 (+ ``alpha``), normal_x.. as ``normals``."""
    out: dict[str, NDArray[np.generic]] = {}
    has_normals = (
        "normals" not in columns
        and all(n in columns for n in _NORMALS)
        and len({columns[n].dtype for n in _NORMALS}) == 1
        and columns[_NORMALS[0]].dtype.kind == "f"
    )
    packed = [
        n for n in _PACKED if n in columns and columns[n].ndim == 1 and columns[n].itemsize == 4
    ]
    for name, values in columns.items():
        if name in packed and len(packed) == 1 and "rgb" not in out:
            bgra = np.ascontiguousarray(values).view(np.uint8).reshape(-1, 4)
            out["rgb"] = np.ascontiguousarray(bgra[:, 2::-1])
            if name == "rgba" and "alpha" not in columns:
                out["alpha"] = bgra[:, 3].copy()
        elif has_normals and name in _NORMALS:
            if name == _NORMALS[0]:
                out["normals"] = np.stack([columns[n] for n in _NORMALS], axis=1)
        else:
            out[name] = values
    return out


def read_pcd(path: Path) -> PointCloud:
    """A PCD file as a cloud: positions (N, 3) float64 from x/y/z and the other fields by name."""
    raw = path.read_bytes()
    h = _parse_header(path, raw)
    names = {c.name for c in h.columns}
    missing = [c for c in "xyz" if c not in names]
    if missing:
        raise corrupt(path, f"the PCD file has no {'/'.join(missing)} field", fix="is it a cloud?")
    if h.data == "binary":
        columns = _read_binary(path, raw, h)
    elif h.data == "binary_compressed":
        columns = _read_compressed(path, raw, h)
    else:
        columns = _read_ascii(path, raw, h)
    xyz = [columns.pop(c) for c in "xyz"]
    if any(v.ndim != 1 for v in xyz):
        raise corrupt(path, "x, y and z must have COUNT 1")
    positions = np.stack([v.astype(np.float64) for v in xyz], axis=1)
    return PointCloud(positions, _unpack(columns))


# --- write --------------------------------------------------------------------------------------


def _pcd_columns(cloud: PointCloud, encoding: Encoding) -> list[tuple[str, NDArray[np.generic]]]:
    """(name, (N,) or (N, k) array in its PCD dtype), x/y/z first."""
    pos = cloud.positions
    with np.errstate(over="ignore", invalid="ignore"):  # out-of-range values just fail the test
        pos32 = pos.astype(np.float32)
    lossless = np.array_equal(pos32.astype(np.float64).view(np.uint64), pos.view(np.uint64))
    xyz = pos32 if lossless else pos
    columns: list[tuple[str, NDArray[np.generic]]] = [(c, xyz[:, i]) for i, c in enumerate("xyz")]
    colour_fields = [n for n in COLOUR_NAMES if n in cloud.fields]
    if len(colour_fields) > 1:
        msg = "the cloud has both 'rgb' and 'colors'; PCD holds one colour: drop one of them"
        raise InputError(msg)
    colour = colour_fields[0] if colour_fields else None
    rgb = cloud.fields[colour] if colour else None
    packed = rgb is not None and rgb.dtype == np.uint8 and rgb.shape[1:] == (3,)
    alpha = cloud.fields.get("alpha")
    use_alpha = packed and alpha is not None and alpha.dtype == np.uint8 and alpha.ndim == 1
    for name, values in cloud.fields.items():
        if packed and name == colour:
            assert rgb is not None
            a = alpha if use_alpha and alpha is not None else np.full(len(cloud), 255, np.uint8)
            bgra = np.empty((len(cloud), 4), dtype=np.uint8)
            bgra[:, :3] = rgb[:, ::-1]
            bgra[:, 3] = a
            bits = bgra.view("<u4")[:, 0]
            if use_alpha:
                columns.append(("rgba", bits))
            else:
                columns.append(("rgb", bits if encoding == "ascii" else bits.view("<f4")))
        elif use_alpha and name == "alpha":
            continue
        elif name == "normals" and values.dtype.kind == "f" and values.shape[1:] == (3,):
            columns += [(n, values[:, i]) for i, n in enumerate(_NORMALS)]
        else:
            if values.ndim == 2 and values.shape[1] == 1:
                values = values[:, 0]
            elif values.ndim > 2:
                field_columns(name, values)  # raises with the message for every format
            columns.append((name, _pcd_dtype(name, values)))
    check_field_names([n for n, _ in columns[3:]], format_name="PCD", reserved="xyz")
    return columns


def _pcd_dtype(name: str, values: NDArray[np.generic]) -> NDArray[np.generic]:
    dt = values.dtype
    if dt == np.bool_:
        return values.astype(np.uint8)
    if dt == np.float16:
        return values.astype(np.float32)
    native = dt.newbyteorder("<")
    if dt.kind not in "iuf" or native not in _DTYPE_TYPES:
        msg = f"point field {name!r} has dtype {dt}, which PCD cannot hold; convert it to a number"
        raise InputError(msg)
    return values.astype(native, copy=False)


def _header(columns: list[tuple[str, NDArray[np.generic]]], n: int, encoding: Encoding) -> bytes:
    specs = [_DTYPE_TYPES[v.dtype.newbyteorder("<")] for _, v in columns]
    counts = [1 if v.ndim == 1 else v.shape[1] for _, v in columns]
    lines = [
        "# .PCD v0.7 - Point Cloud Data file format (written by anomap)",
        "VERSION 0.7",
        "FIELDS " + " ".join(name for name, _ in columns),
        "SIZE " + " ".join(str(s) for _, s in specs),
        "TYPE " + " ".join(t for t, _ in specs),
        "COUNT " + " ".join(str(c) for c in counts),
        f"WIDTH {n}",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {n}",
        f"DATA {encoding}",
    ]
    return ("\n".join(lines) + "\n").encode("ascii")


def write_pcd(path: Path, cloud: PointCloud, *, encoding: Encoding = "binary") -> None:
    """Write ``cloud`` as PCD v0.7 in ``binary``, ``ascii`` or ``binary_compressed``."""
    check_encoding(encoding, ("binary", "ascii", "binary_compressed"), format_name="PCD")
    columns = _pcd_columns(cloud, encoding)
    n = len(cloud)
    with path.open("wb") as f:
        f.write(_header(columns, n, encoding))
        if encoding == "binary":
            dt = np.dtype([(name, v.dtype.newbyteorder("<"), v.shape[1:]) for name, v in columns])
            rec = np.empty(n, dtype=dt)
            for name, v in columns:
                rec[name] = v
            f.write(rec.tobytes())
        elif encoding == "binary_compressed":
            data = b"".join(
                np.ascontiguousarray(v, dtype=v.dtype.newbyteorder("<")).tobytes()
                for _, v in columns
            )
            comp = lzf_compress(data) if data else b""
            f.write(np.array([len(comp), len(data)], dtype="<u4").tobytes())
            f.write(comp)
        elif n:
            fmts: list[str] = []
            table = np.empty((n, sum(1 if v.ndim == 1 else v.shape[1] for _, v in columns)), object)
            j = 0
            for _, v in columns:
                v2 = v.reshape(n, -1)
                table[:, j : j + v2.shape[1]] = v2.astype(object)
                fmts += [_ascii_format(v.dtype)] * v2.shape[1]
                j += v2.shape[1]
            np.savetxt(f, table, fmt=" ".join(fmts))


def _ascii_format(dtype: np.dtype[np.generic]) -> str:
    # 9 / 17 significant digits are the fewest that bring every float32 / float64 back exactly.
    if dtype.kind == "f":
        return "%.9g" if dtype.itemsize == 4 else "%.17g"
    return "%d"


class PcdFormat:
    """Registry entry for ``.pcd``."""

    name = "PCD"
    suffixes: tuple[str, ...] = (".pcd",)
    encodings: tuple[Encoding, ...] = ("binary", "ascii", "binary_compressed")

    def read(self, path: Path) -> PointCloud:
        return read_pcd(path)

    def write(self, path: Path, cloud: PointCloud, *, encoding: Encoding) -> None:
        write_pcd(path, cloud, encoding=encoding)
