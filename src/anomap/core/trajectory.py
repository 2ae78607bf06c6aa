"""A trajectory: stamped rigid poses of a body in a reference frame."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.records import TransformRecord
from anomap.core.time import bracket
from anomap.core.transforms import interpolate_T
from anomap.errors import InputError


@dataclass(frozen=True, slots=True)
class Trajectory:
    """Poses ``T_ref_body`` of ``child_frame`` in ``frame_id`` at increasing stamps.

    stamps_ns: (N,) int64, strictly increasing sensor time.
    T_ref_body: (N, 4, 4) float64, ``p_ref = T_ref_body[i] @ p_body``.
    """

    stamps_ns: NDArray[np.int64]
    T_ref_body: NDArray[np.float64]
    frame_id: str = "map"
    child_frame: str = "base_link"

    def __post_init__(self) -> None:
        stamps = np.asarray(self.stamps_ns, dtype=np.int64)
        T = np.asarray(self.T_ref_body, dtype=np.float64)
        if stamps.ndim != 1 or T.shape != (stamps.shape[0], 4, 4):
            msg = f"trajectory needs (N,) stamps and (N, 4, 4) poses, got {stamps.shape}, {T.shape}"
            raise InputError(msg)
        if stamps.size > 1 and not bool(np.all(np.diff(stamps) > 0)):
            msg = "trajectory stamps must be strictly increasing; sort them and drop duplicates"
            raise InputError(msg)
        object.__setattr__(self, "stamps_ns", stamps)
        object.__setattr__(self, "T_ref_body", T)

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])


def interpolate_poses(
    trajectory: Trajectory,
    stamps_ns: ArrayLike,
    *,
    max_gap_ns: int | None = None,
    extrapolate_ns: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Poses ``T_ref_body`` of ``trajectory`` at ``stamps_ns``: linear translation, SLERP rotation.

    stamps_ns: (M,) int64, any order.
    max_gap_ns: a stamp between two poses further apart than this is not ok (a tracking
        dropout: interpolating across it would invent motion). A stamp on a pose is always ok.
    extrapolate_ns: a stamp at most this far before the first / after the last pose gets that
        end pose (clamped, not extrapolated) and is ok; the default 0 serves only the range.
    Returns T: (M, 4, 4) float64 and ok: (M,) bool; where not ok, T is NaN so that a caller
    who ignores ``ok`` gets NaN points rather than silently wrong ones. At a knot T is the
    stored pose bit for bit. Exact for motion with constant linear and angular velocity.
    """
    i0, i1, alpha, ok = bracket(
        stamps_ns, trajectory.stamps_ns, max_gap_ns=max_gap_ns, extrapolate_ns=extrapolate_ns
    )
    if len(trajectory) == 0:
        return np.full((i0.shape[0], 4, 4), np.nan), ok
    T = interpolate_T(trajectory.T_ref_body[i0], trajectory.T_ref_body[i1], alpha)
    T[~ok] = np.nan
    return T, ok


def trajectory_from_transforms(records: Iterable[TransformRecord]) -> Trajectory:
    """A trajectory from transforms of one frame pair (odometry, a /tf edge, a TUM file).

    Records may come in any order; they are sorted by stamp and, for a repeated stamp, the
    last one read wins. ``frame_id``/``child_frame`` are the records' parent/child frames
    (leading '/' dropped). Raises InputError when the records are empty or name several pairs.
    """
    items = list(records)
    if not items:
        msg = "no transforms to build a trajectory from; check the topic or frame names"
        raise InputError(msg)
    pairs = {(r.parent_frame.lstrip("/"), r.child_frame.lstrip("/")) for r in items}
    if len(pairs) != 1:
        msg = (
            f"a trajectory needs transforms of one frame pair, got {sorted(pairs)}; "
            "select the pair (e.g. odom -> base_link) before building it"
        )
        raise InputError(msg)
    ((parent, child),) = pairs
    stamps = np.array([r.stamp_ns for r in items], dtype=np.int64)
    T = np.stack([np.asarray(r.T_parent_child, dtype=np.float64) for r in items])
    # Stable sort, then keep the last of each run of equal stamps.
    order = np.argsort(stamps, kind="stable")
    stamps, T = stamps[order], T[order]
    keep = np.ones(stamps.shape[0], dtype=bool)
    keep[:-1] = stamps[1:] != stamps[:-1]
    return Trajectory(stamps[keep], T[keep], frame_id=parent, child_frame=child)
