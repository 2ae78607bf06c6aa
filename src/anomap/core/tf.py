"""A tf buffer without ROS: static and time-stamped transforms between named frames.

Fed with :class:`~anomap.core.records.TransformRecord` (``/tf``, ``/tf_static``, odometry) and
asked for ``T_target_source`` at a stamp, like tf2's ``lookupTransform``. The frames form an
undirected graph (tf's tree, plus whatever extra edges a rig adds); a lookup walks the shortest
path, composing the edges and inverting those walked against their direction.

Dynamic edges are interpolated at the stamp (linear translation, SLERP rotation, see
:func:`anomap.core.transforms.interpolate_T`). Unlike tf2, which refuses any extrapolation, a
stamp up to ``extrapolation_ns`` (default 0.05 s, TA-Mapping's sync tolerance: data that close in
time counts as simultaneous) before the first or after the last sample takes that end sample
(clamped, not extrapolated); further out is a CalibrationError. Each dynamic edge keeps its
samples in numpy arrays that grow geometrically, not one Python object per message, and can be
bounded to a time window with ``history_ns``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.records import TransformRecord, TransformsRecord
from anomap.core.time import DEFAULT_SYNC_TOLERANCE_NS, bracket, ns_to_s
from anomap.core.transforms import interpolate_T, invert_T
from anomap.errors import CalibrationError, InputError

FloatArray = NDArray[np.float64]

DEFAULT_TF_EXTRAPOLATION_NS = DEFAULT_SYNC_TOLERANCE_NS
"""How far outside a dynamic edge's samples a lookup still succeeds (clamped to the end)."""

_INITIAL_CAPACITY = 256
_FRAMES_SHOWN = 12  # per tree in error messages; a robot description can have hundreds


def normalize_frame(frame_id: str) -> str:
    """Frame id without the leading '/' of ROS 1 (``/base_link`` -> ``base_link``)."""
    name = frame_id.strip().lstrip("/")
    if not name:
        msg = f"empty frame id {frame_id!r} in a transform; fix the publisher's header.frame_id"
        raise InputError(msg)
    return name


@dataclass(frozen=True, slots=True)
class TfEdge:
    """One edge of the tree, for ``anomap info``: ``p_parent = T_parent_child @ p_child``.

    count: samples held (1 for a static edge); first/last_stamp_ns: their time range.
    """

    parent_frame: str
    child_frame: str
    static: bool
    count: int
    first_stamp_ns: int
    last_stamp_ns: int


class _Samples:
    """Time-stamped poses of one dynamic edge: stamps (n,) int64, T rows (n, 3, 4) float64.

    Appends are O(1) amortised; sorting (bags interleave publishers) and de-duplication
    (a repeated stamp keeps the newest sample) wait until the next read.
    """

    __slots__ = ("_T34", "_dirty", "_n", "_stamps")

    def __init__(self) -> None:
        self._stamps = np.empty(_INITIAL_CAPACITY, dtype=np.int64)
        self._T34 = np.empty((_INITIAL_CAPACITY, 3, 4), dtype=np.float64)
        self._n = 0
        self._dirty = False

    def __len__(self) -> int:
        return self._n

    def append(self, stamp_ns: int, T: FloatArray, history_ns: int | None) -> None:
        if self._n == self._stamps.shape[0]:
            self._compact(history_ns)
            if self._n > self._stamps.shape[0] // 2:
                cap = 2 * self._stamps.shape[0]
                stamps = np.empty(cap, dtype=np.int64)
                T34 = np.empty((cap, 3, 4), dtype=np.float64)
                stamps[: self._n] = self._stamps[: self._n]
                T34[: self._n] = self._T34[: self._n]
                self._stamps, self._T34 = stamps, T34
        if self._n and stamp_ns <= self._stamps[self._n - 1]:
            self._dirty = True
        self._stamps[self._n] = stamp_ns
        self._T34[self._n] = T[:3]
        self._n += 1

    def _compact(self, history_ns: int | None) -> None:
        n = self._n
        if self._dirty:
            # Stable sort, then keep the last of each run of equal stamps: the newest message.
            order = np.argsort(self._stamps[:n], kind="stable")
            stamps = self._stamps[:n][order]
            keep = np.ones(n, dtype=bool)
            keep[:-1] = stamps[1:] != stamps[:-1]
            order = order[keep]
            n = order.size
            self._stamps[:n] = stamps[keep]
            self._T34[:n] = self._T34[order]
            self._dirty = False
        if history_ns is not None and n:
            first = int(np.searchsorted(self._stamps[:n], self._stamps[n - 1] - history_ns))
            if first:
                self._stamps[: n - first] = self._stamps[first:n]
                self._T34[: n - first] = self._T34[first:n]
                n -= first
        self._n = n

    def view(self, history_ns: int | None) -> tuple[NDArray[np.int64], FloatArray]:
        """Sorted, unique stamps (n,) and T rows (n, 3, 4) (views, do not modify)."""
        if self._dirty:
            self._compact(history_ns)
        return self._stamps[: self._n], self._T34[: self._n]


def _T44(T34: FloatArray) -> FloatArray:
    T = np.zeros((T34.shape[0], 4, 4), dtype=np.float64)
    T[:, :3] = T34
    T[:, 3, 3] = 1.0
    return T


class TfTree:
    """Buffer of static and dynamic transforms with path lookup between any two frames.

    extrapolation_ns: tolerance for stamps just outside a dynamic edge's samples (clamped).
    max_gap_ns: if set, a stamp between two samples further apart than this is not served
        (a tf dropout; interpolating across it would invent motion).
    history_ns: if set, a dynamic edge keeps only about this much time before its newest
        sample (bounded memory when streaming); None keeps everything (offline processing).
    """

    def __init__(
        self,
        *,
        extrapolation_ns: int = DEFAULT_TF_EXTRAPOLATION_NS,
        max_gap_ns: int | None = None,
        history_ns: int | None = None,
    ) -> None:
        if extrapolation_ns < 0 or (max_gap_ns is not None and max_gap_ns < 0):
            msg = f"extrapolation_ns, max_gap_ns must be >= 0, got {extrapolation_ns}, {max_gap_ns}"
            raise InputError(msg)
        if history_ns is not None and history_ns <= 0:
            msg = f"history_ns must be > 0 or None, got {history_ns}"
            raise InputError(msg)
        self.extrapolation_ns = int(extrapolation_ns)
        self.max_gap_ns = max_gap_ns
        self.history_ns = history_ns
        # Keyed by (parent, child) as first seen; the reverse pair maps onto the same edge.
        self._static: dict[tuple[str, str], tuple[int, FloatArray]] = {}
        self._dynamic: dict[tuple[str, str], _Samples] = {}
        self._adjacent: dict[str, set[str]] = {}
        self._paths: dict[tuple[str, str], list[tuple[tuple[str, str], bool]]] = {}

    @classmethod
    def from_records(
        cls,
        records: Iterable[TransformRecord | TransformsRecord],
        *,
        extrapolation_ns: int = DEFAULT_TF_EXTRAPOLATION_NS,
        max_gap_ns: int | None = None,
        history_ns: int | None = None,
    ) -> TfTree:
        """A tree fed with ``records``; options as for the constructor."""
        tree = cls(extrapolation_ns=extrapolation_ns, max_gap_ns=max_gap_ns, history_ns=history_ns)
        tree.extend(records)
        return tree

    # -- feeding --------------------------------------------------------------------------

    def extend(self, records: Iterable[TransformRecord | TransformsRecord]) -> None:
        """Add every record (see :meth:`add`)."""
        for record in records:
            self.add(record)

    def add(self, record: TransformRecord | TransformsRecord) -> None:
        """Add one transform, or each of a TFMessage's (static ones from ``record.static``)."""
        if isinstance(record, TransformsRecord):
            for tr in record.transforms:
                self.add(tr)
            return
        self.add_transform(
            record.parent_frame,
            record.child_frame,
            record.T_parent_child,
            stamp_ns=record.stamp_ns,
            static=record.static,
        )

    def add_transform(
        self,
        parent_frame: str,
        child_frame: str,
        T_parent_child: ArrayLike,
        *,
        stamp_ns: int = 0,
        static: bool = True,
    ) -> None:
        """Add ``T_parent_child: (4, 4)``; a static one replaces an earlier static one.

        This is also how a rig's extrinsics override ``/tf_static``. One frame pair is either
        static or dynamic: mixing them is a CalibrationError (two sources disagree).
        """
        parent = normalize_frame(parent_frame)
        child = normalize_frame(child_frame)
        if parent == child:
            msg = f"transform from frame {parent!r} to itself; fix the publisher or the rig"
            raise CalibrationError(msg)
        T = np.asarray(T_parent_child, dtype=np.float64)
        if T.shape != (4, 4) or not bool(np.all(np.isfinite(T))):
            msg = f"transform {parent!r} <- {child!r} must be a finite (4, 4) matrix, got {T.shape}"
            raise InputError(msg)
        key = (parent, child)
        if key not in self._static and key not in self._dynamic:
            rev = (child, parent)
            if rev in self._static or rev in self._dynamic:
                key, T = rev, invert_T(T)
        kind_clash = key in self._dynamic if static else key in self._static
        if kind_clash:
            was = "dynamic (/tf)" if static else "static (/tf_static)"
            now = "static" if static else "dynamic"
            msg = (
                f"transform {key[0]!r} <- {key[1]!r} is {was} and now also {now}; two sources "
                "publish it: drop one (or override it in the rig, which replaces /tf_static)"
            )
            raise CalibrationError(msg)
        if key not in self._static and key not in self._dynamic:
            self._adjacent.setdefault(key[0], set()).add(key[1])
            self._adjacent.setdefault(key[1], set()).add(key[0])
            self._paths.clear()
        if static:
            self._static[key] = (int(stamp_ns), T.copy())
        else:
            self._dynamic.setdefault(key, _Samples()).append(int(stamp_ns), T, self.history_ns)

    # -- inspection -----------------------------------------------------------------------

    def frames(self) -> list[str]:
        """All frame ids, sorted."""
        return sorted(self._adjacent)

    def edges(self) -> list[TfEdge]:
        """Every edge with its kind and time range, sorted by (parent, child)."""
        out = [TfEdge(p, c, True, 1, s, s) for (p, c), (s, _) in self._static.items()]
        for (p, c), samples in self._dynamic.items():
            stamps, _ = samples.view(self.history_ns)
            out.append(TfEdge(p, c, False, len(stamps), int(stamps[0]), int(stamps[-1])))
        return sorted(out, key=lambda e: (e.parent_frame, e.child_frame))

    def trees(self) -> dict[str, list[str]]:
        """Connected groups of frames keyed by their root (the first frame with no parent);
        several trees mean some extrinsics are missing."""
        has_parent = {c for _, c in (*self._static, *self._dynamic)}
        seen: set[str] = set()
        out: dict[str, list[str]] = {}
        for start in self.frames():
            if start in seen:
                continue
            group = sorted(self._component(start))
            seen.update(group)
            roots = [f for f in group if f not in has_parent] or group[:1]
            out[roots[0]] = group
        return out

    def _component(self, start: str) -> set[str]:
        todo, seen = [start], {start}
        while todo:
            for nxt in self._adjacent[todo.pop()]:
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    # -- lookup ---------------------------------------------------------------------------

    def _describe_trees(self) -> str:
        if not self._adjacent:
            return "the tf tree is empty"
        parts = []
        for root, group in self.trees().items():
            shown = ", ".join(group[:_FRAMES_SHOWN])
            more = f" and {len(group) - _FRAMES_SHOWN} more" if len(group) > _FRAMES_SHOWN else ""
            parts.append(f"tree rooted at {root!r}: {shown}{more}")
        return "known frames: " + "; ".join(parts)

    def _find_path(self, target: str, source: str) -> list[tuple[tuple[str, str], bool]] | None:
        """Edges from target to source, (key, forward) with forward when key == (f_i, f_i+1);
        None when the frames are unknown or not connected. Breadth-first, so shortest."""
        cached = self._paths.get((target, source))
        if cached is not None:
            return cached
        if target not in self._adjacent or source not in self._adjacent:
            return None
        came_from: dict[str, str] = {target: target}
        queue = deque([target])
        while queue and source not in came_from:
            here = queue.popleft()
            for nxt in sorted(self._adjacent[here]):
                if nxt not in came_from:
                    came_from[nxt] = here
                    queue.append(nxt)
        if source not in came_from:
            return None
        path: list[tuple[tuple[str, str], bool]] = []
        node = source
        while node != target:
            prev = came_from[node]
            forward = (prev, node) in self._static or (prev, node) in self._dynamic
            path.append(((prev, node) if forward else (node, prev), forward))
            node = prev
        path.reverse()
        self._paths[(target, source)] = path
        return path

    def _path(self, target: str, source: str) -> list[tuple[tuple[str, str], bool]]:
        """As _find_path, raising CalibrationError with what is known and what to do."""
        path = self._find_path(target, source)
        if path is not None:
            return path
        advice = (
            "add /tf_static to the recording (robot_state_publisher / static_transform_publisher)"
            ", or give the missing extrinsics in the rig"
        )
        missing = [f for f in (target, source) if f not in self._adjacent]
        if missing:
            msg = f"frame {missing[0]!r} is not in the tf tree ({self._describe_trees()}); {advice}"
        else:
            msg = (
                f"no tf path from {source!r} to {target!r}: they are in different trees "
                f"({self._describe_trees()}); {advice}"
            )
        raise CalibrationError(msg)

    def can_transform(self, target_frame: str, source_frame: str) -> bool:
        """True when the two frames are connected (at some time); cheap, builds no error."""
        target = normalize_frame(target_frame)
        source = normalize_frame(source_frame)
        return target == source or self._find_path(target, source) is not None

    def latest_common_stamp_ns(self, target_frame: str, source_frame: str) -> int | None:
        """Newest stamp every dynamic edge on the path has reached (tf2's "time 0");
        None when the path is all static."""
        path = self._path(normalize_frame(target_frame), normalize_frame(source_frame))
        lasts = [
            int(self._dynamic[key].view(self.history_ns)[0][-1])
            for key, _ in path
            if key in self._dynamic
        ]
        return min(lasts) if lasts else None

    def lookup_many(
        self, target_frame: str, source_frame: str, stamps_ns: ArrayLike
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """``T_target_source`` at many stamps: ``p_target = T[i] @ p_source`` at ``stamps_ns[i]``.

        stamps_ns: (M,) int64. Returns T: (M, 4, 4) float64 (NaN where not ok) and ok: (M,)
        bool, False where a dynamic edge on the path has no sample close enough (see the
        class options). Disconnected or unknown frames raise CalibrationError.
        """
        target = normalize_frame(target_frame)
        source = normalize_frame(source_frame)
        stamps = np.asarray(stamps_ns)
        if stamps.ndim != 1 or (stamps.size and not np.issubdtype(stamps.dtype, np.integer)):
            msg = f"stamps_ns must be (M,) integer nanoseconds, got {stamps.dtype} {stamps.shape}"
            raise InputError(msg)
        stamps = stamps.astype(np.int64, copy=False)
        m = stamps.shape[0]
        T = np.broadcast_to(np.eye(4), (m, 4, 4)).copy()
        ok = np.ones(m, dtype=bool)
        if target == source:
            return T, ok
        for key, forward in self._path(target, source):
            if key in self._static:
                T_edge = np.broadcast_to(self._static[key][1], (m, 4, 4))
            else:
                knots, T34 = self._dynamic[key].view(self.history_ns)
                i0, i1, alpha, ok_edge = bracket(
                    stamps,
                    knots,
                    max_gap_ns=self.max_gap_ns,
                    extrapolate_ns=self.extrapolation_ns,
                )
                T_edge = interpolate_T(_T44(T34[i0]), _T44(T34[i1]), alpha)
                ok &= ok_edge
            T = T @ (T_edge if forward else invert_T(T_edge))
        T[~ok] = np.nan
        return T, ok

    def lookup(
        self, target_frame: str, source_frame: str, stamp_ns: int | None = None
    ) -> FloatArray:
        """``T_target_source: (4, 4)`` float64 at ``stamp_ns``, so ``p_target = T @ p_source``.

        stamp_ns None takes the latest time all dynamic edges on the path share (tf2's
        "time 0"); irrelevant for an all-static path. Raises CalibrationError when the frames
        are not connected, or the stamp is outside a dynamic edge's samples by more than
        ``extrapolation_ns`` (or inside a gap wider than ``max_gap_ns``).
        """
        if stamp_ns is None:
            stamp_ns = self.latest_common_stamp_ns(target_frame, source_frame) or 0
        T, ok = self.lookup_many(target_frame, source_frame, np.array([stamp_ns], dtype=np.int64))
        if bool(ok[0]):
            result: FloatArray = T[0]
            return result
        target = normalize_frame(target_frame)
        source = normalize_frame(source_frame)
        spans = []
        for key, _ in self._path(target, source):
            if key in self._dynamic:
                knots, _T = self._dynamic[key].view(self.history_ns)
                spans.append(
                    f"{key[0]!r} <- {key[1]!r} has {knots.size} samples from "
                    f"{ns_to_s(int(knots[0])):.3f} s to {ns_to_s(int(knots[-1])):.3f} s"
                )
        msg = (
            f"no tf from {source!r} to {target!r} at {ns_to_s(int(stamp_ns)):.3f} s: "
            f"{'; '.join(spans)} (tolerance {ns_to_s(self.extrapolation_ns):.3f} s"
            f"{'' if self.max_gap_ns is None else f', max gap {ns_to_s(self.max_gap_ns):.3f} s'}); "
            "use data inside that time range, or record tf over the whole run"
        )
        raise CalibrationError(msg)
