"""PLY point clouds (binary little/big endian, ascii) with every per-point field as a property.

Layout written: ``element vertex N`` with ``double x, y, z`` (so positions round-trip exactly)
then one scalar property per field column, in the field's own dtype:

- (N,) field ``name`` -> property ``name``; (N, k) -> ``name_0 .. name_{k-1}``; (N, 1) -> ``name``
  (read back as (N,));
- (N, 3) uint8 ``rgb`` or ``colors`` -> ``red green blue`` uchar (colours in CloudCompare, Open3D,
  MeshLab); read back as ``rgb``;
- (N, 3) float ``normals`` -> ``nx ny nz``; read back as ``normals``;
- bool -> uchar and float16 -> float; int64/uint64 -> int/uint when every value fits (PLY has no
  64-bit integers), else InputError. These come back in the stored dtype.

On read, non-vertex elements (faces, edges) are skipped and left out of the cloud.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import IO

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
    group_columns,
    narrow_dtype,
)

# PLY type names (both the classic and the sized spellings) -> numpy dtype.
_PLY_TYPES: dict[str, str] = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_WRITE_NAMES: dict[str, str] = {
    "i1": "char",
    "u1": "uchar",
    "i2": "short",
    "u2": "ushort",
    "i4": "int",
    "u4": "uint",
    "f4": "float",
    "f8": "double",
}
_ALLOWED = [np.dtype(d) for d in _WRITE_NAMES]
_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_GROUPS = {"rgb": ("red", "green", "blue"), "normals": ("nx", "ny", "nz")}
_HEADER_CHUNK = 1 << 16
_MAX_HEADER = 1 << 24


@dataclass(frozen=True, slots=True)
class _Property:
    name: str
    type: str  # numpy dtype code, without byte order
    list_count_type: str | None = None  # set for ``property list <count> <item> name``


@dataclass(frozen=True, slots=True)
class _Element:
    name: str
    count: int
    properties: tuple[_Property, ...]


@dataclass(frozen=True, slots=True)
class _Header:
    format: str
    elements: tuple[_Element, ...]
    body_offset: int
    lines: int  # header lines, for line numbers in ascii errors


def _read_header(path: Path, f: IO[bytes]) -> _Header:
    buf = b""
    end = -1
    while end < 0:
        chunk = f.read(_HEADER_CHUNK)
        if not chunk or len(buf) > _MAX_HEADER:
            raise corrupt(path, "no 'end_header' line: the PLY header is incomplete")
        buf += chunk
        if not buf.startswith(b"ply"):
            first = buf.split(b"\n", 1)[0][:40]
            raise corrupt(path, f"not a PLY file (it starts with {first!r}, not 'ply')")
        end = buf.find(b"end_header")
    newline = buf.find(b"\n", end)
    if newline < 0:
        buf += f.read(2)
        newline = buf.find(b"\n", end)
        if newline < 0:
            raise corrupt(path, "the PLY header ends without a newline after 'end_header'")
    text = buf[:end].decode("ascii", errors="replace")
    fmt = ""
    elements: list[_Element] = []
    props: list[_Property] = []
    current: tuple[str, int] | None = None
    for lineno, raw in enumerate(text.splitlines()[1:], start=2):
        tok = raw.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        where = f"header line {lineno} ({raw.strip()!r})"
        try:
            if tok[0] == "format":
                fmt = tok[1]
                if fmt not in _FORMATS:
                    raise corrupt(path, f"{where}: unknown PLY format {fmt!r}")
            elif tok[0] == "element":
                if current is not None:
                    elements.append(_Element(current[0], current[1], tuple(props)))
                current, props = (tok[1], int(tok[2])), []
                if current[1] < 0:
                    raise ValueError
            elif tok[0] == "property":
                if current is None:
                    raise corrupt(path, f"{where}: property before any element")
                if tok[1] == "list":
                    props.append(_Property(tok[4], _PLY_TYPES[tok[3]], _PLY_TYPES[tok[2]]))
                else:
                    props.append(_Property(tok[2], _PLY_TYPES[tok[1]]))
            else:
                raise corrupt(path, f"{where}: unknown keyword {tok[0]!r}")
        except (IndexError, ValueError, KeyError) as err:
            msg = f"{path}: {where} is malformed ({err!r}); re-export the file"
            raise FormatError(msg) from err
    if current is not None:
        elements.append(_Element(current[0], current[1], tuple(props)))
    if not fmt:
        raise corrupt(path, "the PLY header has no 'format' line")
    return _Header(fmt, tuple(elements), newline + 1, buf[: newline + 1].count(b"\n"))


def _skip_binary_element(
    path: Path, f: IO[bytes], element: _Element, order: str, size: int
) -> None:
    """Move past an element that comes before the vertices (rare: most files put them first)."""
    if all(p.list_count_type is None for p in element.properties):
        dt = np.dtype([(p.name, order + p.type) for p in element.properties])
        f.seek(dt.itemsize * element.count, 1)
        return
    # every row holds at least its scalars and list counts: a count the file cannot hold is a
    # corrupt header, refused before walking billions of rows
    min_row = sum(np.dtype(p.list_count_type or p.type).itemsize for p in element.properties)
    if element.count * min_row > size - f.tell():
        raise corrupt(
            path,
            f"header says {element.count} {element.name!r} rows (at least "
            f"{element.count * min_row} bytes), body holds {max(0, size - f.tell())} bytes",
        )
    # List properties have a per-row length, so the rows must be walked one by one.
    for _ in range(element.count):
        for p in element.properties:
            if p.list_count_type is None:
                f.seek(np.dtype(p.type).itemsize, 1)
                continue
            ct = np.dtype(order + p.list_count_type)
            raw = f.read(ct.itemsize)
            if len(raw) < ct.itemsize:
                raise corrupt(path, f"the body ends inside element {element.name!r}")
            n = int(np.frombuffer(raw, ct)[0])
            f.seek(n * np.dtype(p.type).itemsize, 1)


def _vertex_dtype(path: Path, vertex: _Element, order: str) -> np.dtype[np.void]:
    names = [p.name for p in vertex.properties]
    if len(set(names)) != len(names):
        raise corrupt(path, f"vertex properties repeat a name: {names}")
    listed = [p.name for p in vertex.properties if p.list_count_type is not None]
    if listed:
        raise corrupt(
            path,
            f"vertex element has list properties {listed}, which a point cloud cannot hold",
            fix="convert it to scalar properties",
        )
    return np.dtype([(p.name, order + p.type) for p in vertex.properties])


def _read_ascii_rows(
    path: Path, body: bytes, header: _Header, vertex_index: int
) -> NDArray[np.bytes_]:
    lines = body.splitlines()
    start = sum(e.count for e in header.elements[:vertex_index])
    vertex = header.elements[vertex_index]
    rows = lines[start : start + vertex.count]
    if len(rows) < vertex.count:
        have = max(0, len(lines) - start)
        raise corrupt(path, f"header says {vertex.count} vertices, body holds {have}")
    nprop = len(vertex.properties)
    tokens = np.array(b" ".join(rows).split())
    if tokens.size != vertex.count * nprop:
        for i, row in enumerate(rows):
            if len(row.split()) != nprop:
                lineno = header.lines + start + i + 1
                raise corrupt(
                    path,
                    f"vertex {i} (line {lineno}) has {len(row.split())} values, "
                    f"the header names {nprop} properties",
                )
    return tokens.reshape(vertex.count, nprop)


def read_ply(path: Path) -> PointCloud:
    """A PLY file's vertices as a cloud: positions (N, 3) float64, one field per property."""
    with path.open("rb") as f:
        header = _read_header(path, f)
        order = _FORMATS[header.format]
        idx = next((i for i, e in enumerate(header.elements) if e.name == "vertex"), None)
        if idx is None:
            raise corrupt(path, "no 'element vertex' in the header", fix="is it a PLY point file?")
        vertex = header.elements[idx]
        dt = _vertex_dtype(path, vertex, order or "<")
        missing = [c for c in "xyz" if c not in (dt.names or ())]
        if missing:
            raise corrupt(path, f"vertex element has no {'/'.join(missing)} property")
        f.seek(header.body_offset)
        columns: dict[str, NDArray[np.generic]]
        if order:
            size = os.fstat(f.fileno()).st_size
            for e in header.elements[:idx]:
                _skip_binary_element(path, f, e, order, size)
            # checked against the file's size before numpy allocates what the header declares
            # (a header of 4e9 vertices would ask for 100 GiB)
            have = max(0, size - f.tell())
            if vertex.count * dt.itemsize > have:
                raise corrupt(
                    path,
                    f"header says {vertex.count} vertices ({vertex.count * dt.itemsize} bytes), "
                    f"body holds {have // dt.itemsize} ({have} bytes)",
                    fix="the file is truncated or its header is corrupt: re-export it",
                )
            arr = np.fromfile(f, dtype=dt, count=vertex.count)
            if arr.shape[0] < vertex.count:
                raise corrupt(
                    path,
                    f"header says {vertex.count} vertices ({vertex.count * dt.itemsize} bytes), "
                    f"body holds {arr.shape[0]}",
                )
            columns = {
                name: arr[name].astype(arr.dtype[name].newbyteorder("=")) for name in dt.names or ()
            }
        else:
            rows = _read_ascii_rows(path, f.read(), header, idx)
            columns = {}
            for j, p in enumerate(vertex.properties):
                try:
                    columns[p.name] = rows[:, j].astype(np.dtype(p.type))
                except ValueError as err:
                    msg = f"{path}: property {p.name!r} holds a value that is not a {p.type}: {err}"
                    raise FormatError(msg) from err
    positions = np.stack([columns.pop(c).astype(np.float64) for c in "xyz"], axis=1)
    return PointCloud(positions, _group_named(columns))


def _group_named(columns: dict[str, NDArray[np.generic]]) -> dict[str, NDArray[np.generic]]:
    out: dict[str, NDArray[np.generic]] = {}
    groups = {
        name: parts
        for name, parts in _GROUPS.items()
        if name not in columns
        and all(p in columns for p in parts)
        and len({columns[p].dtype for p in parts}) == 1
        and columns[parts[0]].dtype.kind == ("u" if name == "rgb" else "f")
        and (name != "rgb" or columns[parts[0]].dtype.itemsize == 1)
    }
    firsts = {parts[0]: name for name, parts in groups.items()}
    grouped = {p for parts in groups.values() for p in parts}
    for col, values in columns.items():
        if col in firsts:
            name = firsts[col]
            out[name] = np.stack([columns[p] for p in groups[name]], axis=1)
        elif col not in grouped:
            out[col] = values
    return group_columns(out)


def _vertex_columns(cloud: PointCloud) -> list[tuple[str, NDArray[np.generic]]]:
    columns: list[tuple[str, NDArray[np.generic]]] = [
        (c, cloud.positions[:, i]) for i, c in enumerate("xyz")
    ]
    colour_fields = [n for n in COLOUR_NAMES if n in cloud.fields]
    if len(colour_fields) > 1:
        msg = "the cloud has both 'rgb' and 'colors'; PLY holds one colour: drop one of them"
        raise InputError(msg)
    for name, values in cloud.fields.items():
        if name in COLOUR_NAMES and values.dtype == np.uint8 and values.shape[1:] == (3,):
            parts: tuple[str, ...] | None = _GROUPS["rgb"]
        elif name == "normals" and values.dtype.kind == "f" and values.shape[1:] == (3,):
            parts = _GROUPS["normals"]
        else:
            parts = None
        if parts is not None:
            columns += [(p, values[:, i]) for i, p in enumerate(parts)]
        else:
            columns += field_columns(name, values)
    check_field_names([n for n, _ in columns[3:]], format_name="PLY", reserved="xyz")
    return [(n, narrow_dtype(n, v, _ALLOWED, format_name="PLY")) for n, v in columns]


def _header_bytes(fmt: str, n: int, columns: list[tuple[str, NDArray[np.generic]]]) -> bytes:
    lines = ["ply", f"format {fmt} 1.0", "comment written by anomap", f"element vertex {n}"]
    for name, values in columns:
        type_name = _WRITE_NAMES[values.dtype.str[1:]]
        lines.append(f"property {type_name} {name}")
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode("ascii")


def _ascii_format(dtype: np.dtype[np.generic]) -> str:
    # 9 / 17 significant digits are the fewest that bring every float32 / float64 back exactly.
    if dtype.kind == "f":
        return "%.9g" if dtype.itemsize == 4 else "%.17g"
    return "%d"


def write_ply(path: Path, cloud: PointCloud, *, encoding: Encoding = "binary") -> None:
    """Write ``cloud`` as PLY: ``binary`` (little endian) or ``ascii``; see the module doc."""
    check_encoding(encoding, ("binary", "ascii"), format_name="PLY")
    columns = _vertex_columns(cloud)
    n = len(cloud)
    fmt = "binary_little_endian" if encoding == "binary" else "ascii"
    with path.open("wb") as f:
        f.write(_header_bytes(fmt, n, columns))
        if encoding == "binary":
            dt = np.dtype([(name, "<" + values.dtype.str[1:]) for name, values in columns])
            rec = np.empty(n, dtype=dt)
            for name, values in columns:
                rec[name] = values
            f.write(rec.tobytes())
        elif n:
            fmt_row = " ".join(_ascii_format(v.dtype) for _, v in columns)
            table = np.empty((n, len(columns)), dtype=object)
            for j, (_, values) in enumerate(columns):
                table[:, j] = values.astype(object)
            np.savetxt(f, table, fmt=fmt_row)


class PlyFormat:
    """Registry entry for ``.ply``."""

    name = "PLY"
    suffixes: tuple[str, ...] = (".ply",)
    encodings: tuple[Encoding, ...] = ("binary", "ascii")

    def read(self, path: Path) -> PointCloud:
        return read_ply(path)

    def write(self, path: Path, cloud: PointCloud, *, encoding: Encoding) -> None:
        write_ply(path, cloud, encoding=encoding)
