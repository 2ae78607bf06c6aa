"""Strict JSON out: what anomap writes as JSON parses in every JSON reader.

Python's ``json`` writes NaN and Infinity, which are not JSON (browsers, ``jq`` and PostgreSQL
refuse them). A value that is not a finite number (an empty region's mean, a measurement that
could not be made) is written as ``null``, the JSON for "no value".
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from anomap.io.atomic import atomic_write_text


def finite_or_none(data: Any) -> Any:
    """``data`` as plain JSON types: every NaN/±inf float (also inside mappings, lists, tuples,
    dataclasses and numpy scalars or arrays) becomes None, numpy values Python ones, paths
    strings; other values as they are."""
    if isinstance(data, bool | int | str) or data is None:
        return data
    if isinstance(data, float | np.floating):
        return float(data) if math.isfinite(data) else None
    if isinstance(data, np.bool_):
        return bool(data)
    if isinstance(data, np.integer):
        return int(data)
    if isinstance(data, np.ndarray):
        return finite_or_none(data.tolist())
    if isinstance(data, np.generic):
        return finite_or_none(data.item())
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        return {f.name: finite_or_none(getattr(data, f.name)) for f in dataclasses.fields(data)}
    if isinstance(data, Mapping):
        return {str(k): finite_or_none(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [finite_or_none(v) for v in data]
    if isinstance(data, PurePath):
        return str(data)
    return data


def json_text(data: Any, *, indent: int | None = 2) -> str:
    """Strict JSON text of ``data`` (NaN/inf as null), ending in a newline."""
    return json.dumps(finite_or_none(data), indent=indent, allow_nan=False) + "\n"


def write_json(path: Path | str, data: Any, *, indent: int | None = 2) -> Path:
    """Write ``data`` to ``path`` as strict JSON, atomically."""
    return atomic_write_text(path, json_text(data, indent=indent))
