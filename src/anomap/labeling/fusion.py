"""Multi-view fusion of per-point values, one frame at a time, in O(points) memory.

Every accumulator takes, per frame, a :class:`~anomap.labeling.project.Projection` (which points
the frame labels, from which pixel) and the values of those points (``sample_image``), and keeps
only per-point state: a stream is never held whole.

- :class:`ScalarAccumulator` (temperature_c, spl_db): maximum, mean, count and the frame of the
  maximum (TA-Mapping Sec. 5.4 maps "maximum values of these quantities ... extracted from
  subsequent acquisition results"; the mean shows what is typical, the count how well seen).
- :class:`ClassAccumulator` (class or instance masks): per-class log-odds with the detector's
  precision, where a view of anything else is negative evidence, or a majority vote over the
  views (any number of ids in O(points)).
- :class:`ColorAccumulator` (RGB): the colour of the finest view of each point, the one whose
  pixel covers the least surface: smallest ``range / cos(obliquity)``, obliquity the angle to
  the surface normal when normals are given, else to the optical axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError
from anomap.labeling.project import Projection

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Obliquity cosines below this count as this (a view within 3 degrees of grazing is as bad as
#: any other grazing view, and the score stays finite).
_MIN_COS = 0.05


def _check(projection: Projection, n_points: int, values: NDArray[np.generic], what: str) -> None:
    if projection.n_points != n_points:
        msg = (
            f"the projection is of a map with {projection.n_points} points, the {what} "
            f"accumulator of one with {n_points}; use one map for the whole stream"
        )
        raise InputError(msg)
    if values.shape[0] != len(projection):
        msg = (
            f"{values.shape[0]} {what} values for {len(projection)} labelled points; sample the "
            "frame's image with sample_image(projection, image)"
        )
        raise InputError(msg)


@dataclass(frozen=True, slots=True)
class ScalarField:
    """Fused scalar per map point; NaN / 0 / -1 where no view gave a value.

    name: the quantity (``temperature_c``, ``spl_db``). max, mean: (N,) float64 in its unit.
    count: (N,) int32 views with a value. max_frame: (N,) int32 frame index of the maximum.
    """

    name: str
    max: FloatArray
    mean: FloatArray
    count: NDArray[np.int32]
    max_frame: NDArray[np.int32]

    @property
    def seen(self) -> NDArray[np.bool_]:
        out: NDArray[np.bool_] = self.count > 0
        return out


class ScalarAccumulator:
    """Maximum, mean, count and frame of the maximum of a scalar per map point."""

    def __init__(self, n_points: int, *, name: str) -> None:
        self.name = name
        self.n_points = int(n_points)
        self._max = np.full(self.n_points, -np.inf)
        self._sum = np.zeros(self.n_points)
        self._count = np.zeros(self.n_points, dtype=np.int32)
        self._max_frame = np.full(self.n_points, -1, dtype=np.int32)

    def update(self, projection: Projection, values: ArrayLike, frame_index: int) -> None:
        """Add one frame. values: (K,) in the unit of ``name``; NaN values are skipped."""
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        _check(projection, self.n_points, v, self.name)
        ok = np.isfinite(v)
        idx, v = projection.point_index[ok], v[ok]
        # one value per point per frame (a projection labels a point once)
        higher = v > self._max[idx]
        self._max[idx[higher]] = v[higher]
        self._max_frame[idx[higher]] = frame_index
        self._sum[idx] += v
        self._count[idx] += 1

    def result(self) -> ScalarField:
        seen = self._count > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(seen, self._sum / np.maximum(self._count, 1), np.nan)
        return ScalarField(
            name=self.name,
            max=np.where(seen, self._max, np.nan),
            mean=mean,
            count=self._count.copy(),
            max_frame=self._max_frame.copy(),
        )


@dataclass(frozen=True, slots=True)
class ClassField:
    """Fused class (or instance) label per map point.

    label: (N,) int64, the winning id; ``background_id`` where the evidence is for background,
        and also where no view saw the point (``seen`` tells them apart).
    probability: (N,) float32, log_odds mode: the winner's probability (for background, one
        minus the best class's); vote mode: the winner's share of the views.
    seen: (N,) int32 number of views of the point.
    class_ids: (C,) ids of the ``log_odds`` columns (empty for ``vote``).
    log_odds: (N, C) float32 per-class log-odds (None for ``vote``).
    """

    label: IntArray
    probability: NDArray[np.float32]
    seen: NDArray[np.int32]
    background_id: int
    class_ids: IntArray
    log_odds: NDArray[np.float32] | None


class ClassAccumulator:
    """Per-point class evidence from masks, frame by frame.

    fusion: ``log_odds`` (per class ``L += logit(p)`` for a view of the class, ``L -= logit(p)``
    for a view of anything else, background included: a binary Bayes filter with the detector's
    precision p as the accuracy of each view, prior 0.5; kept as per-class view counts, since
    ``L = logit(p) (2 views_c - views)``) or ``vote`` (Boyer-Moore majority over
    the views: for each point a candidate id and a counter, exact whenever one id holds more
    than half of the views; background views take part, so negative evidence counts).
    class_ids: the ids tracked by log_odds (None: every id met, up to ``max_classes``).
    """

    def __init__(
        self,
        n_points: int,
        *,
        fusion: Literal["log_odds", "vote"] = "log_odds",
        detector_precision: float = 0.7,
        background_id: int = 0,
        class_ids: tuple[int, ...] | None = None,
        max_classes: int = 64,
    ) -> None:
        if fusion not in ("log_odds", "vote"):
            msg = f"mask fusion {fusion!r} is not one of log_odds, vote"
            raise InputError(msg)
        if not 0.5 < detector_precision < 1.0:
            msg = f"detector_precision must be in (0.5, 1), got {detector_precision}"
            raise InputError(msg)
        self.n_points = int(n_points)
        self.fusion = fusion
        self.background_id = int(background_id)
        self._step = np.float32(math.log(detector_precision / (1.0 - detector_precision)))
        self._fixed = class_ids is not None
        self._ids: list[int] = [int(c) for c in (class_ids or ())]
        self._max_classes = int(max_classes)
        self._seen = np.zeros(self.n_points, dtype=np.int32)
        if fusion == "log_odds":
            # views of each class per point: with symmetric evidence the log-odds of class c is
            # logit(p) * (2 views_c - views), so counts are all the state (and a class met late
            # still gets the negative evidence of the views before it)
            self._pos = np.zeros((self.n_points, len(self._ids)), dtype=np.int32)
        else:
            self._candidate = np.full(self.n_points, self.background_id, dtype=np.int64)
            self._votes = np.zeros(self.n_points, dtype=np.int32)
            self._support = np.zeros(self.n_points, dtype=np.int32)

    def update(self, projection: Projection, labels: ArrayLike, frame_index: int) -> None:
        """Add one frame. labels: (K,) integer class or instance ids of the labelled points."""
        lab = np.asarray(labels).reshape(-1)
        _check(projection, self.n_points, lab, "class")
        if lab.size and lab.dtype.kind not in "ui":
            msg = f"mask values must be integer ids, got {lab.dtype}; pass the label image"
            raise InputError(msg)
        lab = lab.astype(np.int64)
        idx = projection.point_index
        self._seen[idx] += 1
        del frame_index  # evidence is order-free
        if self.fusion == "log_odds":
            self._update_log_odds(idx, lab)
        else:
            self._update_vote(idx, lab)

    def _update_log_odds(self, idx: IntArray, lab: IntArray) -> None:
        new = [int(c) for c in np.unique(lab) if c != self.background_id and c not in self._ids]
        if new and not self._fixed:
            if len(self._ids) + len(new) > self._max_classes:
                msg = (
                    f"masks hold more than {self._max_classes} class ids; for instance masks use "
                    "fusion mode 'vote', or list the classes in class_ids"
                )
                raise InputError(msg)
            self._ids.extend(new)
            grown = np.zeros((self.n_points, len(self._ids)), dtype=np.int32)
            grown[:, : self._pos.shape[1]] = self._pos
            self._pos = grown
        if not self._ids:
            return
        ids = np.asarray(self._ids, dtype=np.int64)
        order = np.argsort(ids)
        where = np.searchsorted(ids[order], lab)
        where = np.minimum(where, ids.size - 1)
        column = order[where]
        # ids outside class_ids (fixed) and background are "not this class" for every column
        tracked = ids[column] == lab
        self._pos[idx[tracked], column[tracked]] += 1

    def _update_vote(self, idx: IntArray, lab: IntArray) -> None:
        cand, votes = self._candidate[idx], self._votes[idx]
        same = cand == lab
        empty = votes == 0
        votes = np.where(same | empty, votes + 1, votes - 1)
        cand = np.where(empty, lab, cand)
        self._candidate[idx], self._votes[idx] = cand, votes
        # views agreeing with the (possibly new) candidate, for its share of the views
        support = self._support[idx]
        self._support[idx] = np.where(empty & ~same, 1, np.where(cand == lab, support + 1, support))

    def result(self) -> ClassField:
        seen = self._seen.copy()
        if self.fusion == "log_odds":
            ids = np.asarray(self._ids, dtype=np.int64)
            L = (self._step * (2 * self._pos - seen[:, None])).astype(np.float32)
            label = np.full(self.n_points, self.background_id, dtype=np.int64)
            prob = np.full(self.n_points, 0.5, dtype=np.float32)
            if ids.size:
                best = np.argmax(L, axis=1)
                L_best = L[np.arange(self.n_points), best].astype(np.float64)
                p_best = 1.0 / (1.0 + np.exp(-L_best))
                is_class = L_best > 0
                label[is_class] = ids[best[is_class]]
                prob = np.where(is_class, p_best, 1.0 - p_best).astype(np.float32)
            else:
                # nothing but background seen: its probability from the views alone
                prob = (1.0 / (1.0 + np.exp(-float(self._step) * seen))).astype(np.float32)
            prob[seen == 0] = np.nan
            return ClassField(label, prob, seen, self.background_id, ids, L)
        label = np.where(self._votes > 0, self._candidate, self.background_id)
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(seen > 0, self._support / np.maximum(seen, 1), np.nan)
        return ClassField(
            label.astype(np.int64),
            share.astype(np.float32),
            seen,
            self.background_id,
            np.zeros(0, dtype=np.int64),
            None,
        )


@dataclass(frozen=True, slots=True)
class ColorField:
    """Fused colour per map point.

    rgb: (N, 3) uint8 (0 where unseen); score: (N,) float32 ``range_m / cos(obliquity)`` of the
    chosen view (m per unit solid angle of pixel; inf where unseen); frame: (N,) int32 frame
    index of the chosen view (-1 unseen); seen: (N,) int32 number of views.
    """

    rgb: NDArray[np.uint8]
    score: NDArray[np.float32]
    frame: NDArray[np.int32]
    seen: NDArray[np.int32]


class ColorAccumulator:
    """Colour of each point from its finest view (nearest and least oblique).

    normals_map: (N, 3) float64 unit surface normals in the map frame (any sign), or None to
    judge obliquity by the angle to the camera's optical axis instead.
    """

    def __init__(self, n_points: int, *, normals_map: ArrayLike | None = None) -> None:
        self.n_points = int(n_points)
        self._normals: FloatArray | None = None
        if normals_map is not None:
            nrm = np.asarray(normals_map, dtype=np.float64)
            if nrm.shape != (self.n_points, 3):
                msg = f"normals_map must be ({self.n_points}, 3), got {nrm.shape}"
                raise InputError(msg)
            self._normals = nrm
        self._rgb = np.zeros((self.n_points, 3), dtype=np.uint8)
        self._score = np.full(self.n_points, np.inf, dtype=np.float32)
        self._frame = np.full(self.n_points, -1, dtype=np.int32)
        self._seen = np.zeros(self.n_points, dtype=np.int32)

    def update(
        self,
        projection: Projection,
        rgb: ArrayLike,
        frame_index: int,
        *,
        points_map: ArrayLike | None = None,
    ) -> None:
        """Add one frame. rgb: (K, 3) uint8; points_map: (N, 3), needed with normals."""
        c = np.asarray(rgb)
        _check(projection, self.n_points, c, "colour")
        if c.ndim != 2 or c.shape[1] != 3:
            msg = f"colours must be (K, 3) RGB, got {c.shape}"
            raise InputError(msg)
        idx = projection.point_index
        if self._normals is not None:
            if points_map is None:
                msg = "with normals the colour accumulator needs the map points (points_map=)"
                raise InputError(msg)
            p = np.asarray(points_map, dtype=np.float64)[idx]
            view = p - projection.camera_center_map
            n = self._normals[idx]
            cos = np.abs(np.einsum("ij,ij->i", view, n)) / np.maximum(projection.range_m, 1e-12)
        else:
            cos = projection.view_cos
        score = (projection.range_m / np.maximum(cos, _MIN_COS)).astype(np.float32)
        better = score < self._score[idx]
        b = idx[better]
        self._rgb[b] = c[better]
        self._score[b] = score[better]
        self._frame[b] = frame_index
        self._seen[idx] += 1

    def result(self) -> ColorField:
        return ColorField(
            self._rgb.copy(), self._score.copy(), self._frame.copy(), self._seen.copy()
        )
