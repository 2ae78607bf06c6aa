"""Helpers the point-cloud formats share: field naming, dtype narrowing, header errors."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from anomap.errors import FormatError, InputError

Encoding = Literal["binary", "ascii", "binary_compressed"]

# Tokens every format can carry as a property/field/dimension name.
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_INDEXED_RE = re.compile(r"^(.+)_(0|[1-9][0-9]*)$")

COLOUR_NAMES = ("rgb", "colors")


def check_encoding(encoding: str, allowed: Iterable[str], *, format_name: str) -> None:
    """InputError unless ``encoding`` is one the format can write."""
    allowed = tuple(allowed)
    if encoding not in allowed:
        msg = (
            f"{format_name} files cannot be written with encoding={encoding!r}; "
            f"use one of {', '.join(map(repr, allowed))}"
        )
        raise InputError(msg)


def check_field_names(names: Iterable[str], *, format_name: str, reserved: Iterable[str]) -> None:
    """InputError for names the format cannot hold or that collide with its own columns."""
    taken = set(reserved)
    seen: set[str] = set()
    for name in names:
        if not _NAME_RE.match(name):
            msg = (
                f"point field {name!r} cannot be stored in {format_name}: names must be letters, "
                "digits and underscores, not starting with a digit; rename the field"
            )
            raise InputError(msg)
        if name in taken or name in seen:
            msg = (
                f"point field {name!r} collides with another column of the {format_name} file "
                f"(reserved: {', '.join(sorted(taken))}); rename the field"
            )
            raise InputError(msg)
        seen.add(name)


def field_columns(name: str, values: NDArray[np.generic]) -> list[tuple[str, NDArray[np.generic]]]:
    """A field as 1-D columns: (N,) and (N, 1) keep the name, (N, k) become ``name_0..``."""
    if values.ndim == 1:
        return [(name, values)]
    if values.ndim == 2 and values.shape[1] == 1:
        return [(name, values[:, 0])]
    if values.ndim == 2:
        return [(f"{name}_{i}", values[:, i]) for i in range(values.shape[1])]
    msg = (
        f"point field {name!r} has shape {values.shape}; point-cloud files hold (N,) or (N, k) "
        "fields: reshape it to (N, k)"
    )
    raise InputError(msg)


def group_columns(columns: Mapping[str, NDArray[np.generic]]) -> dict[str, NDArray[np.generic]]:
    """Columns ``name_0..name_{k-1}`` (k >= 2, one dtype, no column ``name``) as one (N, k) field.

    The inverse of :func:`field_columns`; other columns pass through in their order.
    """
    groups: dict[str, dict[int, str]] = {}
    for col in columns:
        m = _INDEXED_RE.match(col)
        if m:
            groups.setdefault(m.group(1), {})[int(m.group(2))] = col
    merged: dict[str, list[str]] = {}
    for base, members in groups.items():
        k = len(members)
        if k < 2 or base in columns or set(members) != set(range(k)):
            continue
        if len({columns[c].dtype for c in members.values()}) != 1:
            continue
        merged[members[0]] = [members[i] for i in range(k)]
    grouped_away = {c for cols in merged.values() for c in cols}
    out: dict[str, NDArray[np.generic]] = {}
    for col, values in columns.items():
        if col in merged:
            base = col[: -len("_0")]
            out[base] = np.stack([columns[c] for c in merged[col]], axis=1)
        elif col not in grouped_away:
            out[col] = values
    return out


def narrow_dtype(
    name: str,
    values: NDArray[np.generic],
    allowed: Iterable[np.dtype[np.generic]],
    *,
    format_name: str,
) -> NDArray[np.generic]:
    """``values`` in a dtype the format can hold, converted only when no value changes.

    bool -> uint8, float16 -> float32, and 64-bit integers -> 32-bit when every value fits;
    anything else the format lacks is an InputError that says how to convert.
    """
    allowed = tuple(np.dtype(d) for d in allowed)
    dt = values.dtype.newbyteorder("=") if values.dtype.byteorder == ">" else values.dtype
    if dt in allowed:
        return values.astype(dt, copy=False)
    candidates: list[np.dtype[np.generic]] = []
    if dt == np.bool_:
        candidates = [np.dtype(np.uint8)]
    elif dt == np.float16:
        candidates = [np.dtype(np.float32), np.dtype(np.float64)]
    elif dt.kind in "iu":
        candidates = [d for d in allowed if d.kind in "iu" and d.itemsize < dt.itemsize]
        # Same signedness first, widest first: int64 -> int32 before uint32.
        candidates.sort(key=lambda d: (d.kind != dt.kind, -d.itemsize))
    for cand in candidates:
        if cand not in allowed:
            continue
        if dt.kind in "iu" and values.size:
            info = np.iinfo(cand.str)
            if values.min() < info.min or values.max() > info.max:
                continue
        return values.astype(cand)
    msg = (
        f"point field {name!r} has dtype {values.dtype}, which {format_name} cannot hold without "
        f"changing values (it holds {', '.join(str(d) for d in allowed)}); convert the field "
        "first, e.g. to float64"
    )
    raise InputError(msg)


def corrupt(
    path: Path, what: str, *, fix: str = "re-export or re-download the file"
) -> FormatError:
    """A FormatError naming the file and what is wrong with it."""
    return FormatError(f"{path}: {what}; {fix}")
