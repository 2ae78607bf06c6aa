"""Trajectory error metrics with evo's definitions (Grupp, github.com/MichaelGrupp/evo).

- Association (evo ``sync.associate_trajectories``): every reference stamp takes the nearest
  estimate stamp within ``max_diff_ns`` (evo's default 0.01 s); unmatched stamps are dropped.
- Alignment (evo ``--align`` / ``--correct_scale``): Umeyama (1991) least squares on the matched
  positions, ``p_ref ~ s R p_est + t``; the estimate is scaled (positions only), then moved:
  ``T'_est = T_ref_est @ S(s) T_est``.
- ATE (evo ``APE``, translation part): ``e_i = |t_est_i' - t_ref_i|``; the rotation part
  ``angle(R_est_i'^T R_ref_i)`` is reported beside it.
- RPE (evo ``RPE``, TUM RGB-D notation): for index pairs (i, j) taken from the estimate,
  ``E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` (Q reference, P estimate); translation ``|t(E)|``,
  rotation ``angle(R(E))`` in degrees. Pairs: ``frames`` - (0, d), (d, 2d), ... ; ``m`` - evo's
  ``filter_pairs_by_path``: consecutive indices where the travelled path since the previous
  one first reaches ``delta`` metres (the first index is where the path first reaches it).
  ``all_pairs`` uses every start index (frames) or every start whose path reaches delta within
  10% (metres), as evo does.
- Statistics (evo ``get_all_statistics``): rmse, mean, median, std (population), min, max, sse.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.time import associate_nearest
from anomap.core.trajectory import Trajectory
from anomap.core.transforms import rotation_angle_deg
from anomap.errors import InputError

FloatArray = NDArray[np.float64]

TrajectoryAlignment = Literal["se3", "sim3", "none"]
DeltaUnit = Literal["frames", "m"]

DEFAULT_MAX_DIFF_NS = 10_000_000
"""Largest stamp difference of an associated pair: evo's default ``max_diff`` of 0.01 s."""

RPE_PATH_REL_TOL = 0.1
"""evo's ``rel_delta_tol``: with ``all_pairs`` a path delta is accepted within 10%."""


@dataclass(frozen=True, slots=True)
class ErrorStats:
    """evo's statistics of an error series (``std`` is the population standard deviation)."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    sse: float
    count: int

    def to_json(self) -> dict[str, Any]:
        return {
            "rmse": self.rmse,
            "mean": self.mean,
            "median": self.median,
            "std": self.std,
            "min": self.min,
            "max": self.max,
            "sse": self.sse,
            "count": self.count,
        }


def error_stats(errors: FloatArray) -> ErrorStats:
    """rmse, mean, median, std, min, max and sse of ``errors: (N,)``, N >= 1."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        msg = "no errors to summarise: no pose pairs were compared"
        raise InputError(msg)
    sse = float(np.sum(e**2))
    return ErrorStats(
        rmse=float(np.sqrt(sse / e.size)),
        mean=float(e.mean()),
        median=float(np.median(e)),
        std=float(e.std()),
        min=float(e.min()),
        max=float(e.max()),
        sse=sse,
        count=int(e.size),
    )


@dataclass(frozen=True, slots=True)
class AteResult:
    """Absolute trajectory error after alignment.

    translation: stats of ``errors_m`` in metres (the ATE is ``translation.rmse``);
    rotation: stats of the absolute rotation errors in degrees.
    stamps_ns: (K,) int64, the matched reference stamps; errors_m: (K,) float64.
    T_ref_est: (4, 4) alignment applied to the estimate (identity for ``none``), scale: its
    Sim(3) scale (1 unless ``sim3``). unmatched: reference stamps with no estimate in time.
    """

    translation: ErrorStats
    rotation: ErrorStats
    stamps_ns: NDArray[np.int64]
    errors_m: FloatArray
    T_ref_est: FloatArray
    scale: float
    align: TrajectoryAlignment
    unmatched: int

    def to_json(self) -> dict[str, Any]:
        return {
            "ate_m": self.translation.rmse,
            "translation_m": self.translation.to_json(),
            "rotation_deg": self.rotation.to_json(),
            "align": self.align,
            "T_ref_est": self.T_ref_est.tolist(),
            "scale": self.scale,
            "matched": int(self.stamps_ns.size),
            "unmatched": self.unmatched,
        }


@dataclass(frozen=True, slots=True)
class RpeResult:
    """Relative pose error over ``delta`` (frames or metres).

    translation: stats in metres; rotation: stats in degrees; pairs: (K, 2) int64 indices into
    the matched poses (the ``stamps_ns`` of the matched reference poses); translation_errors_m,
    rotation_errors_deg: (K,) float64, one per pair.
    """

    translation: ErrorStats
    rotation: ErrorStats
    pairs: NDArray[np.int64]
    translation_errors_m: FloatArray
    rotation_errors_deg: FloatArray
    stamps_ns: NDArray[np.int64]
    delta: float
    delta_unit: DeltaUnit
    align: TrajectoryAlignment
    scale: float

    def to_json(self) -> dict[str, Any]:
        return {
            "translation_m": self.translation.to_json(),
            "rotation_deg": self.rotation.to_json(),
            "delta": self.delta,
            "delta_unit": self.delta_unit,
            "pairs": int(self.pairs.shape[0]),
            "align": self.align,
            "scale": self.scale,
        }


# --- kernels -------------------------------------------------------------------------------------


def umeyama(
    source: FloatArray, target: FloatArray, *, with_scale: bool = False
) -> tuple[FloatArray, FloatArray, float]:
    """Least-squares similarity ``target ~ s R source + t`` (Umeyama 1991, Eqs. 40-42).

    source, target: (N, 3) float64 corresponding points, N >= 3 and not all on one line.
    Returns R (3, 3), t (3,), s (1.0 unless ``with_scale``). Written here rather than taken
    from evo, which anomap does not depend on; the same closed form evo uses.
    """
    x = np.asarray(source, dtype=np.float64)
    y = np.asarray(target, dtype=np.float64)
    mu_x, mu_y = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mu_x, y - mu_y
    sigma = yc.T @ xc / x.shape[0]
    U, D, Vt = np.linalg.svd(sigma)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    s = float(np.trace(np.diag(D) @ S) / np.mean(np.sum(xc**2, axis=1))) if with_scale else 1.0
    t = mu_y - s * R @ mu_x
    return R, t, s


def associate(
    est: Trajectory, ref: Trajectory, *, max_diff_ns: int = DEFAULT_MAX_DIFF_NS
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """evo's association: for every reference stamp, the nearest estimate stamp within
    ``max_diff_ns``. Returns ``(i_est, i_ref)``: (K,) int64 indices of the matched pairs."""
    i_est, ok = associate_nearest(ref.stamps_ns, est.stamps_ns, tolerance_ns=max_diff_ns)
    i_ref = np.flatnonzero(ok).astype(np.int64)
    return i_est[ok].astype(np.int64), i_ref


def align_poses(
    T_est: FloatArray, T_ref: FloatArray, *, align: TrajectoryAlignment
) -> tuple[FloatArray, float, FloatArray]:
    """The estimate poses (N, 4, 4) aligned to the reference poses (N, 4, 4) as evo does.

    Returns ``T_ref_est`` (4, 4), the scale ``s`` and the aligned poses
    ``T_ref_est @ S(s) T_est`` where ``S(s)`` scales the translations.
    """
    if align == "none":
        return np.eye(4), 1.0, np.asarray(T_est, dtype=np.float64).copy()
    R, t, s = umeyama(T_est[:, :3, 3], T_ref[:, :3, 3], with_scale=align == "sim3")
    T_ref_est = np.eye(4)
    T_ref_est[:3, :3], T_ref_est[:3, 3] = R, t
    aligned = np.asarray(T_est, dtype=np.float64).copy()
    aligned[:, :3, 3] *= s
    aligned = T_ref_est @ aligned
    return T_ref_est, s, aligned


def _invert(T: FloatArray) -> FloatArray:
    """Inverse of rigid transforms (N, 4, 4)."""
    inv = np.zeros_like(T)
    Rt = np.swapaxes(T[:, :3, :3], 1, 2)
    inv[:, :3, :3] = Rt
    inv[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, T[:, :3, 3])
    inv[:, 3, 3] = 1.0
    return inv


def rpe_pairs(
    T_poses: FloatArray, *, delta: float, delta_unit: DeltaUnit, all_pairs: bool = False
) -> NDArray[np.int64]:
    """evo's index pairs for the RPE from poses (N, 4, 4): (K, 2) int64 (see module docstring)."""
    n = T_poses.shape[0]
    if delta_unit == "frames":
        step = int(delta)
        if step != delta or step < 1:
            msg = f"an RPE delta in frames must be a whole number >= 1, got {delta}"
            raise InputError(msg)
        if all_pairs:
            starts = np.arange(0, max(n - step, 0))
            return np.stack([starts, starts + step], axis=1).astype(np.int64)
        starts = np.arange(0, n, step)
        return np.stack([starts[:-1], starts[1:]], axis=1).astype(np.int64)
    if delta <= 0:
        msg = f"an RPE delta in metres must be > 0, got {delta}"
        raise InputError(msg)
    steps = np.linalg.norm(np.diff(T_poses[:, :3, 3], axis=0), axis=1)
    path = np.concatenate([[0.0], np.cumsum(steps)])
    if all_pairs:
        tol = delta * RPE_PATH_REL_TOL
        pairs: list[tuple[int, int]] = []
        for i in range(n - 1):
            ahead = path[i + 1 :] - path[i]
            j = int(np.argmin(np.abs(ahead - delta)))
            if abs(ahead[j] - delta) <= tol:
                pairs.append((i, i + 1 + j))
        return np.array(pairs, dtype=np.int64).reshape(-1, 2)
    ids: list[int] = []
    since = 0.0
    for i in range(n):
        since += steps[i - 1] if i > 0 else 0.0
        if since >= delta:
            ids.append(i)
            since = 0.0
    return np.array(list(itertools.pairwise(ids)), dtype=np.int64).reshape(-1, 2)


# --- orchestration -------------------------------------------------------------------------------


def _matched(
    est: Trajectory, ref: Trajectory, max_diff_ns: int, need: int
) -> tuple[FloatArray, FloatArray, NDArray[np.int64], int]:
    i_est, i_ref = associate(est, ref, max_diff_ns=max_diff_ns)
    if i_est.size < need:
        msg = (
            f"only {i_est.size} of {len(ref)} reference stamps have an estimate within "
            f"{max_diff_ns / 1e6:g} ms (need {need}); check that both trajectories use the same "
            "clock, or raise max_diff_ns"
        )
        raise InputError(msg)
    return est.T_ref_body[i_est], ref.T_ref_body[i_ref], ref.stamps_ns[i_ref], len(ref) - i_ref.size


def ate(
    est: Trajectory,
    ref: Trajectory,
    *,
    align: TrajectoryAlignment = "se3",
    max_diff_ns: int = DEFAULT_MAX_DIFF_NS,
) -> AteResult:
    """Absolute trajectory error of ``est`` against ``ref`` (evo ``evo_ape``, translation part).

    align: ``se3`` (evo ``--align``), ``sim3`` (``--align --correct_scale``) or ``none``.
    Raises InputError when fewer than 3 stamps match (Umeyama needs 3; 1 without alignment).
    """
    T_est, T_ref, stamps, unmatched = _matched(est, ref, max_diff_ns, 1 if align == "none" else 3)
    # 1. align the estimate to the reference (Umeyama on the positions)
    T_ref_est, scale, aligned = align_poses(T_est, T_ref, align=align)
    # 2. translation and rotation error of every matched pose
    errors = np.linalg.norm(aligned[:, :3, 3] - T_ref[:, :3, 3], axis=1)
    R_err = np.swapaxes(aligned[:, :3, :3], 1, 2) @ T_ref[:, :3, :3]
    rot = np.atleast_1d(np.asarray(rotation_angle_deg(R_err), dtype=np.float64))
    return AteResult(
        translation=error_stats(errors),
        rotation=error_stats(rot),
        stamps_ns=stamps,
        errors_m=errors,
        T_ref_est=T_ref_est,
        scale=scale,
        align=align,
        unmatched=unmatched,
    )


def rpe(
    est: Trajectory,
    ref: Trajectory,
    *,
    delta: float = 1,
    delta_unit: DeltaUnit = "frames",
    all_pairs: bool = False,
    align: TrajectoryAlignment = "none",
    max_diff_ns: int = DEFAULT_MAX_DIFF_NS,
) -> RpeResult:
    """Relative pose error of ``est`` against ``ref`` (evo ``evo_rpe``) over ``delta``.

    delta_unit: ``frames`` (index distance of the matched poses) or ``m`` (travelled path of
    the estimate). align: as in :func:`ate`; a rigid alignment does not change the RPE, a
    Sim(3) one scales the estimate's motion. Raises InputError when no pair fits ``delta``.
    """
    T_est, T_ref, stamps, _ = _matched(est, ref, max_diff_ns, 2 if align == "none" else 3)
    # 1. align (only the Sim(3) scale matters for relative poses)
    _, scale, P = align_poses(T_est, T_ref, align=align)
    # 2. index pairs delta apart, from the estimate (as evo)
    pairs = rpe_pairs(P, delta=delta, delta_unit=delta_unit, all_pairs=all_pairs)
    if pairs.shape[0] == 0:
        msg = (
            f"delta = {delta:g} {delta_unit} gives no pose pairs among {P.shape[0]} matched "
            "poses; use a smaller delta"
        )
        raise InputError(msg)
    # 3. E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)
    i, j = pairs[:, 0], pairs[:, 1]
    Q_rel = _invert(T_ref[i]) @ T_ref[j]
    P_rel = _invert(P[i]) @ P[j]
    E = _invert(Q_rel) @ P_rel
    rot = np.atleast_1d(np.asarray(rotation_angle_deg(E[:, :3, :3]), dtype=np.float64))
    trans = np.linalg.norm(E[:, :3, 3], axis=1)
    return RpeResult(
        translation=error_stats(trans),
        rotation=error_stats(rot),
        pairs=pairs,
        translation_errors_m=trans,
        rotation_errors_deg=rot,
        stamps_ns=stamps,
        delta=float(delta),
        delta_unit=delta_unit,
        align=align,
        scale=scale,
    )
