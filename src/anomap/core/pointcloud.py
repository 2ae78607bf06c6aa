"""The point cloud record: positions plus named per-point fields."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from anomap.errors import InputError


@dataclass(frozen=True, slots=True)
class PointCloud:
    """Points with named fields.

    positions: (N, 3) float64, in the frame the producer names (scan: sensor frame; map: map).
    fields: name -> (N,) or (N, k) array of any numeric dtype (``intensity``, ``ring``,
        ``time_s``, ``temperature_c``, ``rgb`` as (N, 3) uint8, ...). Field dtypes are kept as
        read, so a file round trip is exact.
    """

    positions: NDArray[np.float64]
    fields: Mapping[str, NDArray[np.generic]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions)
        if pos.ndim != 2 or pos.shape[1] != 3:
            msg = f"point positions must have shape (N, 3), got {pos.shape}"
            raise InputError(msg)
        if pos.dtype != np.float64:
            pos = pos.astype(np.float64)
        n = pos.shape[0]
        checked: dict[str, NDArray[np.generic]] = {}
        for name, values in self.fields.items():
            arr = np.asarray(values)
            if arr.ndim == 0 or arr.shape[0] != n:
                msg = f"point field {name!r} has {arr.shape} values for {n} points"
                raise InputError(msg)
            checked[name] = arr
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "fields", MappingProxyType(checked))

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    def select(self, index: NDArray[np.bool_] | NDArray[np.integer]) -> PointCloud:
        """The points (and their fields) picked by a boolean mask or integer index."""
        return PointCloud(self.positions[index], {k: v[index] for k, v in self.fields.items()})

    def with_fields(self, **new_fields: NDArray[np.generic]) -> PointCloud:
        """A copy with fields added or replaced."""
        return PointCloud(self.positions, {**self.fields, **new_fields})

    def transformed(self, T_to_from: NDArray[np.float64]) -> PointCloud:
        """The cloud moved by a 4x4 transform: ``p_to = T_to_from @ p_from``."""
        T = np.asarray(T_to_from, dtype=np.float64)
        return PointCloud(self.positions @ T[:3, :3].T + T[:3, 3], self.fields)

    def finite(self) -> PointCloud:
        """Only the points whose position is finite (drivers mark no-return with NaN)."""
        ok = np.isfinite(self.positions).all(axis=1)
        return self if bool(ok.all()) else self.select(np.asarray(ok))
