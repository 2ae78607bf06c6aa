"""Acoustic sources by triangulation across views, and reflections told from real sources.

TA-Mapping's open limitation (Sec. 5.3, 6): flat walls and floors mirror a sound source, the
acoustic camera hears the mirror image from the direction of the reflection point, and the
projection onto the map paints a second blob there ("reflections from walls were also detected
... and are present on the point cloud"). The seed suggests line-of-sight tests and tracking
how cluster centres relocate between views. Here:

1. **Peaks → rays.** Each SPL image's local maxima at or above the level that matters (the
   acoustic alarm) become rays from the camera centre, with a sub-pixel position and a lobe
   width from a quadratic fit in dB (a Gaussian lobe is a parabola in dB).
2. **Rays → sources.** Pairs of rays of different frames that meet (closest approach below
   ``max_ray_gap_deg`` of the range, parallax at least ``min_parallax_deg``) vote with their
   meeting point; DBSCAN on the votes gives hypotheses; each, strongest first, takes the
   nearest unassigned ray of every frame within the gate and is refined by least squares (the
   point closest to all its rays, weighted to minimise angles), dropping its worst ray while
   the RMS angular residual is above ``max_residual_deg``. A real source's rays meet at the
   source; a reflection's at the source's mirror image (the image-source method: a planar
   reflector makes every reflected ray pass through the image), wherever the camera is, so
   both triangulate — to different places.
3. **Behind a surface → reflection.** For every frame of a source the segment from the
   camera to the triangulated position is tested against the map: a map point within
   ``surface_radius_m`` of it, away from both ends, is a surface in the way. A source blocked
   in at least ``min_blocked_fraction`` of its frames lies behind a surface: a reflection. A
   plane fitted to the map where the segments cross gives the mirror, and the mirror image of
   the reflection across it is where its real source should be.
4. **Alarms are put where the sound came from.** An acoustic alarm point, seen from the
   camera of its frame of maximum, is explained by the source (or untriangulated peak of that
   frame) nearest in angle. When that is a reflection, the point's alarm came from a
   reflection; when it is a direct source farther than ``source_radius_m`` away, the lobe fell
   on the background behind (or in front of) the source. Both alarms are dropped before the
   findings are clustered, and clusters explained by one source are one finding.

The pairwise votes cost O(R²) in the number of rays R (peaks above the alarm: a few per frame);
they are computed in blocks, so memory stays O(R · block).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel
from anomap.core.clustering import as_points, cluster_points

# the record lives in anomap.core.findings; exported here too (import it from there)
from anomap.core.findings import AcousticSourceEstimate as AcousticSourceEstimate
from anomap.errors import InputError
from anomap.fusion.config import ReflectionConfig

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

_DB_PER_NEPER2 = 10.0 / math.log(10.0)  # dB of a power ratio e^1: L = L0 - 4.343 a²/(2σ²)
#: floor of the per-ray angular error behind a source's position_sigma_m: a few rays can
#: agree better than their peaks are known (0.1°: a tenth of a 64 px / 90° image's pixel)
_MIN_ANGLE_SIGMA_RAD = math.radians(0.1)


def _xyz(a: ArrayLike) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in np.asarray(a, dtype=np.float64).reshape(3))
    return x, y, z


def _opt_xyz(a: Any) -> tuple[float, float, float] | None:
    return None if a is None else _xyz(a)


def _unit(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: FloatArray = v / n
    return out


# --------------------------------------------------------------------------------------------
# inputs


@dataclass(frozen=True, eq=False)
class AcousticView:
    """One acoustic frame: where the camera was and what it heard.

    frame_id: the frame index, the same index the labeling writes into the per-point
        ``frame_of_max`` of the acoustic field.
    T_map_cam: (4, 4) float64, optical frame (x right, y down, z forward) → map.
    camera: the acoustic camera's model (``CameraModel``).
    spl_db: (H, W) SPL image in dB; or, instead, ``peaks_uv`` (K, 2) px and ``peaks_db`` (K,)
        from a detector of your own (then the lobe width is ``lobe_sigma_deg`` or the fallback).
    """

    frame_id: int
    T_map_cam: FloatArray
    camera: CameraModel
    spl_db: NDArray[np.floating[Any]] | None = None
    peaks_uv: FloatArray | None = None
    peaks_db: FloatArray | None = None

    def __post_init__(self) -> None:
        T = np.asarray(self.T_map_cam, dtype=np.float64)
        if T.shape != (4, 4):
            msg = f"acoustic frame {self.frame_id}: T_map_cam must be 4x4, got {T.shape}"
            raise InputError(msg)
        object.__setattr__(self, "T_map_cam", T)
        if self.spl_db is None and self.peaks_uv is None:
            msg = f"acoustic frame {self.frame_id}: give its SPL image (spl_db) or its peaks_uv"
            raise InputError(msg)
        if self.peaks_uv is not None:
            uv = np.asarray(self.peaks_uv, dtype=np.float64).reshape(-1, 2)
            db = np.asarray(
                self.peaks_db if self.peaks_db is not None else np.full(len(uv), np.nan),
                dtype=np.float64,
            ).reshape(-1)
            if db.shape[0] != uv.shape[0]:
                msg = f"acoustic frame {self.frame_id}: {len(uv)} peaks_uv but {len(db)} peaks_db"
                raise InputError(msg)
            object.__setattr__(self, "peaks_uv", uv)
            object.__setattr__(self, "peaks_db", db)

    @property
    def center_m(self) -> FloatArray:
        """(3,) the camera centre in the map frame."""
        return np.asarray(self.T_map_cam[:3, 3])


@dataclass(frozen=True, eq=False)
class ImagePeaks:
    """Peaks of one SPL image: uv (K, 2) float64 px (sub-pixel), level_db (K,), sigma_px (K,)
    lobe width (NaN where the fit failed), at_border (K,) bool (the maximum is on the image's
    edge: the lobe may be cut, its true direction outside)."""

    uv: FloatArray
    level_db: FloatArray
    sigma_px: FloatArray
    at_border: BoolArray


@dataclass(frozen=True, eq=False)
class PeakRays:
    """Peak directions of all frames, in the map frame.

    origins_m, directions: (R, 3) camera centre and unit direction; frame_ids: (R,) int64;
    levels_db: (R,) peak level; sigma_rad: (R,) lobe width; uv: (R, 2) px; at_border: (R,).
    """

    origins_m: FloatArray
    directions: FloatArray
    frame_ids: IntArray
    levels_db: FloatArray
    sigma_rad: FloatArray
    uv: FloatArray
    at_border: BoolArray

    def __len__(self) -> int:
        return int(self.origins_m.shape[0])

    @staticmethod
    def empty() -> PeakRays:
        z3 = np.zeros((0, 3))
        return PeakRays(
            z3,
            z3.copy(),
            np.zeros(0, np.int64),
            np.zeros(0),
            np.zeros(0),
            np.zeros((0, 2)),
            np.zeros(0, bool),
        )


# --------------------------------------------------------------------------------------------
# records


@dataclass(frozen=True)
class Reflection:
    """An acoustic reflection: reported, never a finding.

    position_m: where its rays meet (the mirror image of a real source), map frame.
    surface_point_m: where the camera → image segments cross the map's surface (median).
    plane_normal: unit normal of the plane fitted to the map there, towards the cameras.
    mirrored_position_m: ``position_m`` mirrored across that plane: its real source's place.
    source_id: the triangulated direct source within ``association_m`` of the mirrored
        position (None if none); finding_id: the finding holding that source (None if none).
    points_removed: acoustic alarm points whose alarm it explained (removed before clustering).
    frames, peak_db, residual_rms_deg, blocked_fraction: as in
    :class:`AcousticSourceEstimate`.
    """

    id: int
    position_m: tuple[float, float, float]
    surface_point_m: tuple[float, float, float] | None
    plane_normal: tuple[float, float, float] | None
    mirrored_position_m: tuple[float, float, float] | None
    frames: tuple[int, ...]
    peak_db: float
    residual_rms_deg: float
    blocked_fraction: float
    source_id: int | None = None
    finding_id: int | None = None
    points_removed: int = 0

    @property
    def views(self) -> int:
        return len(self.frames)

    def to_json(self) -> dict[str, Any]:
        def opt(v: tuple[float, float, float] | None) -> list[float] | None:
            return None if v is None else list(v)

        return {
            "id": self.id,
            "modalities": ["acoustic"],
            "position": list(self.position_m),
            "surface_point": opt(self.surface_point_m),
            "plane_normal": opt(self.plane_normal),
            "mirrored_position": opt(self.mirrored_position_m),
            "source_id": self.source_id,
            "finding_id": self.finding_id,
            "frames": list(self.frames),
            "views": self.views,
            "peak_db": self.peak_db,
            "residual_rms_deg": self.residual_rms_deg,
            "blocked_fraction": self.blocked_fraction,
            "points_removed": self.points_removed,
        }

    @staticmethod
    def from_json(d: dict[str, Any]) -> Reflection:
        def opt_int(v: Any) -> int | None:
            return None if v is None else int(v)

        return Reflection(
            id=int(d["id"]),
            position_m=_xyz(d["position"]),
            surface_point_m=_opt_xyz(d.get("surface_point")),
            plane_normal=_opt_xyz(d.get("plane_normal")),
            mirrored_position_m=_opt_xyz(d.get("mirrored_position")),
            frames=tuple(int(f) for f in d["frames"]),
            peak_db=float(d["peak_db"]),
            residual_rms_deg=float(d["residual_rms_deg"]),
            blocked_fraction=float(d["blocked_fraction"]),
            source_id=opt_int(d.get("source_id")),
            finding_id=opt_int(d.get("finding_id")),
            points_removed=int(d.get("points_removed", 0)),
        )


# --------------------------------------------------------------------------------------------
# 1. peaks -> rays


def image_peaks(
    spl_db: ArrayLike,
    *,
    min_db: float,
    separation_px: int = 3,
    fit_window_px: int = 2,
) -> ImagePeaks:
    """Local maxima of an SPL image at or above ``min_db``, strongest first.

    A pixel is a peak when it is the maximum of the (2·separation_px + 1)² square around it.
    Each peak gets a least-squares quadratic L(u, v) in dB over its (2·fit_window_px + 1)²
    window: the stationary point is the sub-pixel position (kept within ±1 px of the pixel) and
    the Hessian's eigenvalues λ give the lobe width, σ_px = sqrt(4.343 / −λ) (geometric mean
    of both axes; NaN when the fit is not a maximum).
    spl_db: (H, W) dB; NaN pixels are ignored.
    """
    from scipy.ndimage import maximum_filter

    img = np.asarray(spl_db, dtype=np.float64)
    if img.ndim != 2:
        msg = f"an SPL image must be 2-D (H, W) dB, got shape {img.shape}"
        raise InputError(msg)
    h, w = img.shape
    filled = np.where(np.isfinite(img), img, -np.inf)
    size = 2 * int(separation_px) + 1
    local_max = maximum_filter(filled, size=size, mode="constant", cval=-np.inf)
    rows, cols = np.nonzero((filled == local_max) & (filled >= min_db))
    order = np.argsort(-filled[rows, cols], kind="stable")
    rows, cols = rows[order], cols[order]
    # plateaus: keep the first of equal neighbours within the separation
    keep: list[int] = []
    for i in range(rows.size):
        if all(
            max(abs(int(rows[i]) - int(rows[j])), abs(int(cols[i]) - int(cols[j]))) > separation_px
            for j in keep
        ):
            keep.append(i)
    rows, cols = rows[keep], cols[keep]
    uv = np.zeros((rows.size, 2))
    level = np.zeros(rows.size)
    sigma = np.full(rows.size, np.nan)
    border = (rows == 0) | (rows == h - 1) | (cols == 0) | (cols == w - 1)
    r = int(fit_window_px)
    for k, (row, col) in enumerate(zip(rows.tolist(), cols.tolist(), strict=True)):
        uv[k] = (col, row)
        level[k] = filled[row, col]
        r0, r1, c0, c1 = max(0, row - r), min(h, row + r + 1), max(0, col - r), min(w, col + r + 1)
        win = filled[r0:r1, c0:c1]
        vv, uu = np.mgrid[r0:r1, c0:c1]
        ok = np.isfinite(win)
        if int(ok.sum()) < 6 or (r1 - r0) < 3 or (c1 - c0) < 3:
            continue
        x = (uu[ok] - col).astype(np.float64)
        y = (vv[ok] - row).astype(np.float64)
        A = np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=1)
        coef, *_ = np.linalg.lstsq(A, win[ok], rcond=None)
        H = np.array([[2 * coef[3], coef[5]], [coef[5], 2 * coef[4]]])
        eig = np.linalg.eigvalsh(H)
        if not np.all(eig < 0):
            continue
        off = np.clip(-np.linalg.solve(H, coef[1:3]), -1.0, 1.0)
        uv[k] = (col + off[0], row + off[1])
        level[k] = float(coef[0] + coef[1:3] @ off + 0.5 * off @ H @ off)
        sigma[k] = float(math.sqrt(_DB_PER_NEPER2 / math.sqrt(float(eig[0] * eig[1]))))
    return ImagePeaks(uv, level, sigma, np.asarray(border, dtype=bool))


def _rad_per_px(camera: CameraModel, uv: FloatArray) -> FloatArray:
    """(K,) mean angle between the ray of each pixel and its right and lower neighbours."""
    if uv.shape[0] == 0:
        return np.zeros(0)
    base, _ = camera.unproject(uv)
    du, _ = camera.unproject(uv + np.array([1.0, 0.0]))
    dv, _ = camera.unproject(uv + np.array([0.0, 1.0]))
    a = np.arccos(np.clip(np.einsum("ij,ij->i", base, du), -1.0, 1.0))
    b = np.arccos(np.clip(np.einsum("ij,ij->i", base, dv), -1.0, 1.0))
    out: FloatArray = 0.5 * (a + b)
    return out


def peak_rays(
    views: Sequence[AcousticView],
    *,
    min_db: float,
    separation_px: int = 3,
    fit_window_px: int = 2,
    lobe_sigma_deg: float | None = None,
    fallback_lobe_sigma_deg: float = 3.07,
) -> PeakRays:
    """The peaks of every view as map-frame rays (module docstring, step 1).

    Views with ``spl_db`` are searched with :func:`image_peaks`; views with ``peaks_uv`` use
    those (peaks below ``min_db`` are dropped when their level is known). The lobe width is
    ``lobe_sigma_deg`` when given, else the fitted one, else ``fallback_lobe_sigma_deg``.
    """
    parts: list[tuple[FloatArray, ...]] = []
    fixed = None if lobe_sigma_deg is None else math.radians(lobe_sigma_deg)
    fallback = math.radians(fallback_lobe_sigma_deg)
    for view in views:
        if view.spl_db is not None and view.peaks_uv is None:
            pk = image_peaks(
                view.spl_db, min_db=min_db, separation_px=separation_px, fit_window_px=fit_window_px
            )
            uv, level, sigma_px, border = pk.uv, pk.level_db, pk.sigma_px, pk.at_border
        else:
            assert view.peaks_uv is not None and view.peaks_db is not None
            uv, level = view.peaks_uv, view.peaks_db
            keep = ~(np.isfinite(level) & (level < min_db))
            uv, level = uv[keep], level[keep]
            sigma_px = np.full(len(uv), np.nan)
            border = np.zeros(len(uv), dtype=bool)
        if uv.shape[0] == 0:
            continue
        rays_cam, ok = view.camera.unproject(uv)
        if fixed is not None:
            sigma = np.full(len(uv), fixed)
        else:
            sigma = sigma_px * _rad_per_px(view.camera, uv)
            sigma = np.where(np.isfinite(sigma) & (sigma > 0), sigma, fallback)
        R = view.T_map_cam[:3, :3]
        dirs = np.einsum("ij,kj->ki", R, rays_cam[ok])
        n = int(ok.sum())
        parts.append(
            (
                np.repeat(view.center_m[None, :], n, axis=0),
                _unit(dirs),
                np.full(n, int(view.frame_id), dtype=np.float64),
                level[ok],
                sigma[ok],
                uv[ok],
                border[ok].astype(np.float64),
            )
        )
    if not parts:
        return PeakRays.empty()
    cat = [np.concatenate([p[i] for p in parts]) for i in range(7)]
    return PeakRays(
        cat[0], cat[1], cat[2].astype(np.int64), cat[3], cat[4], cat[5], cat[6].astype(bool)
    )


# --------------------------------------------------------------------------------------------
# 2. rays -> sources


def closest_point_of_rays(
    origins: ArrayLike, directions: ArrayLike, *, weights: ArrayLike | None = None
) -> tuple[FloatArray, float]:
    """Least-squares point closest to lines ``o_i + t d_i``: minimises Σ w_i |P_i (x − o_i)|²
    with P_i = I − d_i d_iᵀ, i.e. solves (Σ w_i P_i) x = Σ w_i P_i o_i.

    origins, directions: (R, 3) (directions need not be unit); weights: (R,) (1/range² makes
    the residuals angles). Returns the point (3,) and the smallest eigenvalue of Σ w_i P_i over
    its largest (near 0: the rays are parallel, depth is undetermined; NaN point then).
    """
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = _unit(np.asarray(directions, dtype=np.float64).reshape(-1, 3))
    w = np.ones(len(o)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    P = np.eye(3)[None, :, :] - np.einsum("ki,kj->kij", d, d)
    A = np.einsum("k,kij->ij", w, P)
    b = np.einsum("k,kij,kj->i", w, P, o)
    eig = np.linalg.eigvalsh(A)
    cond = float(eig[0] / eig[-1]) if eig[-1] > 0 else 0.0
    if cond < 1e-9:
        return np.full(3, np.nan), cond
    return np.linalg.solve(A, b), cond


def ray_residuals(
    point: ArrayLike, origins: ArrayLike, directions: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per ray: distance of ``point`` to the ray's line (m), the angle between the ray and the
    direction to the point (rad, π when the point is behind), and the depth along the ray (m).
    point: (3,); origins, directions: (R, 3) (unit directions)."""
    x = np.asarray(point, dtype=np.float64).reshape(3)
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    v = x[None, :] - o
    depth = np.einsum("ij,ij->i", v, d)
    perp = v - depth[:, None] * d
    dist = np.linalg.norm(perp, axis=1)
    rng = np.linalg.norm(v, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.clip(depth / rng, -1.0, 1.0)
    angle = np.where(depth > 0, np.arccos(cos), math.pi)
    return dist, angle, depth


def _pair_votes(
    rays: PeakRays, usable: BoolArray, *, max_gap_rad: float, min_parallax_rad: float
) -> FloatArray:
    """(M, 3) meeting points of ray pairs of different frames (module docstring, step 2)."""
    idx = np.flatnonzero(usable)
    o, d, f = rays.origins_m[idx], rays.directions[idx], rays.frame_ids[idx]
    out: list[FloatArray] = []
    cos_max = math.cos(min_parallax_rad)
    tan_gap = math.tan(max_gap_rad)
    block = 256
    for a in range(0, len(idx), block):
        i = np.arange(a, min(a + block, len(idx)))
        oi, di = o[i][:, None, :], d[i][:, None, :]
        b = np.einsum("ikj,lj->il", di, d)  # cos between ray i and ray l
        w0 = oi - o[None, :, :]
        dd = np.einsum("ikj,ilj->il", di, w0)
        e = np.einsum("lj,ilj->il", d, w0)
        denom = 1.0 - b * b
        later = np.arange(len(idx))[None, :] > i[:, None]
        ok = later & (f[None, :] != f[i][:, None]) & (np.abs(b) < cos_max)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (b * e - dd) / denom
            t = (e - b * dd) / denom
        ok &= (s > 0) & (t > 0)
        ii, ll = np.nonzero(ok)
        if ii.size == 0:
            continue
        P = o[i][ii] + s[ii, ll][:, None] * d[i][ii]
        Q = o[ll] + t[ii, ll][:, None] * d[ll]
        gap = np.linalg.norm(P - Q, axis=1)
        near = np.minimum(s[ii, ll], t[ii, ll])
        good = gap <= tan_gap * near
        out.append(0.5 * (P[good] + Q[good]))
    return np.concatenate(out) if out else np.zeros((0, 3))


def _one_ray_per_frame(candidates: IntArray, angle: FloatArray, frames: IntArray) -> IntArray:
    """Of ``candidates`` (ray indices), the smallest-angle one per frame."""
    if candidates.size == 0:
        return candidates
    order = candidates[np.lexsort((angle[candidates], frames[candidates]))]
    _, first = np.unique(frames[order], return_index=True)
    return np.sort(order[first])


def _max_pairwise_angle(d: FloatArray) -> float:
    cos = np.clip(np.einsum("ij,kj->ik", d, d), -1.0, 1.0)
    return float(np.arccos(cos.min()))


@dataclass(frozen=True, eq=False)
class RayTrack:
    """Rays that meet: position (3,) least-squares point, rays (K,) indices into the
    PeakRays, RMS and max angular residual and widest pairwise angle (rad), sigma_m: 1σ of the
    position along its worst-determined direction (m)."""

    position: FloatArray
    rays: IntArray
    rms_rad: float
    max_rad: float
    parallax_rad: float
    sigma_m: float


def position_sigma_m(
    point: ArrayLike, origins: ArrayLike, directions: ArrayLike, *, angle_sigma_rad: float
) -> float:
    """1σ uncertainty (m) of a triangulated point along its worst-determined direction.

    With angular errors of ``angle_sigma_rad`` per ray, the least-squares point's covariance is
    σ² (Σ P_i / r_i²)⁻¹ (P_i the projector across ray i, r_i its range); this is the square root
    of its largest eigenvalue. Low parallax (rays from one side) makes it large along the line
    of sight. point: (3,); origins, directions: (R, 3).
    """
    x = np.asarray(point, dtype=np.float64).reshape(3)
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = _unit(np.asarray(directions, dtype=np.float64).reshape(-1, 3))
    r2 = np.maximum(np.einsum("ij,ij->i", x[None, :] - o, x[None, :] - o), 1e-4)
    P = np.eye(3)[None, :, :] - np.einsum("ki,kj->kij", d, d)
    A = np.einsum("k,kij->ij", 1.0 / r2, P)
    eig = np.linalg.eigvalsh(A)
    if eig[0] <= 0:
        return math.inf
    return float(angle_sigma_rad / math.sqrt(eig[0]))


def _fit_track(
    rays: PeakRays,
    members: IntArray,
    *,
    min_views: int,
    max_residual_rad: float,
) -> tuple[FloatArray, IntArray, FloatArray] | None:
    """Least squares with angular weights; drop the worst ray while the RMS is too high."""
    members = members.copy()
    while members.size >= min_views:
        o, d = rays.origins_m[members], rays.directions[members]
        x, _ = closest_point_of_rays(o, d)
        if not np.all(np.isfinite(x)):
            return None
        for _ in range(2):  # reweight by 1/range² so the residuals are angles
            rng = np.linalg.norm(x[None, :] - o, axis=1)
            x2, _ = closest_point_of_rays(o, d, weights=1.0 / np.maximum(rng, 0.05) ** 2)
            if not np.all(np.isfinite(x2)):
                return None
            x = x2
        _, ang, depth = ray_residuals(x, o, d)
        if np.any(depth <= 0):
            ang = np.where(depth <= 0, math.pi, ang)
        rms = float(np.sqrt(np.mean(ang**2)))
        if rms <= max_residual_rad:
            return x, members, ang
        members = np.delete(members, int(np.argmax(ang)))
    return None


def triangulate_sources(
    rays: PeakRays,
    *,
    max_ray_gap_deg: float = 1.5,
    min_parallax_deg: float = 3.0,
    min_views: int = 3,
    max_residual_deg: float = 1.0,
    source_cluster_m: float = 0.2,
    min_pair_votes: int = 3,
) -> tuple[RayTrack, ...]:
    """Sources from rays (module docstring, step 2). Rays at the image border (cut lobes) do not
    vote and are not assigned. Returns tracks, strongest hypothesis first; each ray belongs to
    at most one track, each track has at most one ray per frame."""
    if len(rays) == 0:
        return ()
    usable = ~rays.at_border & np.all(np.isfinite(rays.directions), axis=1)
    gap = math.radians(max_ray_gap_deg)
    parallax = math.radians(min_parallax_deg)
    votes = _pair_votes(rays, usable, max_gap_rad=gap, min_parallax_rad=parallax)
    if votes.shape[0] < min_pair_votes:
        return ()
    labels = cluster_points(votes, distance_m=source_cluster_m, min_points=min_pair_votes)
    hypotheses = []
    for k in range(int(labels.max()) + 1):
        sel = votes[labels == k]
        hypotheses.append((sel.shape[0], np.median(sel, axis=0)))
    hypotheses.sort(key=lambda h: -h[0])
    gate = max(2.0 * gap, 2.0 * math.radians(max_residual_deg))
    assigned = ~usable
    tracks: list[RayTrack] = []
    for _, x0 in hypotheses:
        if any(np.linalg.norm(t.position - x0) < source_cluster_m for t in tracks):
            continue
        x = x0
        members = np.zeros(0, dtype=np.int64)
        fit = None
        for _ in range(2):  # gather, fit, gather again around the fitted point
            _, ang, _ = ray_residuals(x, rays.origins_m, rays.directions)
            cand = np.flatnonzero(~assigned & (ang <= gate))
            members = _one_ray_per_frame(cand, ang, rays.frame_ids)
            if members.size < min_views:
                fit = None
                break
            fit = _fit_track(
                rays, members, min_views=min_views, max_residual_rad=math.radians(max_residual_deg)
            )
            if fit is None:
                break
            x = fit[0]
        if fit is None:
            continue
        x, members, ang = fit
        par = _max_pairwise_angle(rays.directions[members])
        if par < parallax:
            continue
        if any(np.linalg.norm(t.position - x) < source_cluster_m for t in tracks):
            continue
        assigned[members] = True
        rms = float(np.sqrt(np.mean(ang**2)))
        sigma = position_sigma_m(
            x,
            rays.origins_m[members],
            rays.directions[members],
            angle_sigma_rad=max(rms, _MIN_ANGLE_SIGMA_RAD),
        )
        tracks.append(RayTrack(x, members, rms, float(ang.max()), par, sigma))
    return tuple(tracks)


# --------------------------------------------------------------------------------------------
# 3. behind a surface -> reflection


def segment_crossings(
    tree: Any,
    origins: ArrayLike,
    target: ArrayLike,
    *,
    radius_m: float,
    near_margin_m: float,
    target_margin_m: float,
) -> FloatArray:
    """(R, 3) first map point within ``radius_m`` of each segment ``origin_i → target``, NaN
    rows where the segment is free; the segment's first ``near_margin_m`` and its last
    ``target_margin_m`` are not tested. tree: a ``scipy.spatial.cKDTree`` of the map points.
    Samples every radius_m / 2 along the segment, so a surface it crosses is found when the
    map's point spacing there is below radius_m."""
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    x = np.asarray(target, dtype=np.float64).reshape(3)
    out = np.full((len(o), 3), np.nan)
    step = 0.5 * radius_m
    for i, oi in enumerate(o):
        v = x - oi
        length = float(np.linalg.norm(v))
        a, b = near_margin_m, length - target_margin_m
        if b <= a:
            continue
        t = np.arange(a, b, step)
        samples = oi[None, :] + (t / length)[:, None] * v[None, :]
        dist, index = tree.query(samples, distance_upper_bound=radius_m)
        hit = np.flatnonzero(np.isfinite(dist))
        if hit.size:
            out[i] = tree.data[int(index[hit[0]])]
    return out


def fit_plane(points: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Centroid (3,) and unit normal (3,) of the least-squares plane through (K, 3) points
    (the eigenvector of the smallest eigenvalue of their covariance)."""
    p = as_points(points)
    if p.shape[0] < 3:
        msg = f"a plane needs at least 3 points, got {p.shape[0]}"
        raise InputError(msg)
    c = p.mean(axis=0)
    q = p - c
    cov = np.einsum("ki,kj->ij", q, q) / p.shape[0]
    _, vec = np.linalg.eigh(cov)
    return c, vec[:, 0]


def mirror_point(point: ArrayLike, plane_point: ArrayLike, normal: ArrayLike) -> FloatArray:
    """``point`` (3,) mirrored across the plane through ``plane_point`` with unit ``normal``."""
    x = np.asarray(point, dtype=np.float64).reshape(3)
    c = np.asarray(plane_point, dtype=np.float64).reshape(3)
    n = _unit(np.asarray(normal, dtype=np.float64).reshape(3))
    out: FloatArray = x - 2.0 * float((x - c) @ n) * n
    return out


@dataclass(frozen=True, eq=False)
class AcousticAnalysis:
    """What the acoustic geometry found: the rays, the direct sources and the reflections."""

    rays: PeakRays
    sources: tuple[AcousticSourceEstimate, ...]
    reflections: tuple[Reflection, ...]
    reflection_sources: tuple[AcousticSourceEstimate, ...]


def locate_sources(
    points: ArrayLike,
    rays: PeakRays,
    *,
    max_ray_gap_deg: float = 1.5,
    min_parallax_deg: float = 3.0,
    min_views: int = 3,
    max_residual_deg: float = 1.0,
    source_cluster_m: float = 0.2,
    min_pair_votes: int = 3,
    surface_radius_m: float = 0.05,
    near_margin_m: float = 0.3,
    source_margin_m: float = 0.15,
    min_blocked_fraction: float = 0.5,
    plane_radius_m: float = 0.5,
    association_m: float = 0.3,
) -> AcousticAnalysis:
    """Triangulate ``rays`` into sources and sort them into direct sources and reflections
    (module docstring, steps 2–3). points: (N, 3) the map, map frame."""
    from scipy.spatial import cKDTree

    p = as_points(points)
    tracks = triangulate_sources(
        rays,
        max_ray_gap_deg=max_ray_gap_deg,
        min_parallax_deg=min_parallax_deg,
        min_views=min_views,
        max_residual_deg=max_residual_deg,
        source_cluster_m=source_cluster_m,
        min_pair_votes=min_pair_votes,
    )
    if not tracks:
        return AcousticAnalysis(rays, (), (), ())
    tree = cKDTree(p) if p.shape[0] else None
    direct: list[AcousticSourceEstimate] = []
    mirrored: list[tuple[AcousticSourceEstimate, FloatArray]] = []
    for track in tracks:
        frames = rays.frame_ids[track.rays]
        crossings = (
            segment_crossings(
                tree,
                rays.origins_m[track.rays],
                track.position,
                radius_m=surface_radius_m,
                near_margin_m=near_margin_m,
                target_margin_m=source_margin_m,
            )
            if tree is not None
            else np.full((track.rays.size, 3), np.nan)
        )
        blocked = np.all(np.isfinite(crossings), axis=1)
        fraction = float(blocked.mean())
        kind: Literal["direct", "reflection"] = (
            "reflection" if fraction >= min_blocked_fraction else "direct"
        )
        est = AcousticSourceEstimate(
            id=0,
            position_m=_xyz(track.position),
            kind=kind,
            frames=tuple(int(f) for f in np.sort(frames)),
            peak_db=float(np.max(rays.levels_db[track.rays])),
            residual_rms_deg=math.degrees(track.rms_rad),
            residual_max_deg=math.degrees(track.max_rad),
            parallax_deg=math.degrees(track.parallax_rad),
            blocked_fraction=fraction,
            position_sigma_m=track.sigma_m,
            ray_indices=tuple(int(i) for i in track.rays),
        )
        if kind == "direct":
            direct.append(est)
        else:
            mirrored.append((est, crossings[blocked]))
    direct = [replace(s, id=k + 1) for k, s in enumerate(direct)]
    reflection_sources: list[AcousticSourceEstimate] = []
    reflections: list[Reflection] = []
    for k, (est, cross) in enumerate(mirrored):
        est = replace(est, id=len(direct) + k + 1)
        reflection_sources.append(est)
        surface = np.median(cross, axis=0)
        normal = mirror = None
        source_id = None
        assert tree is not None
        near = tree.query_ball_point(surface, plane_radius_m)
        if len(near) >= 3:
            c, n = fit_plane(p[np.asarray(near, dtype=np.int64)])
            cams = rays.origins_m[list(est.ray_indices)].mean(axis=0)
            if float((cams - c) @ n) < 0:
                n = -n
            normal = n
            mirror = mirror_point(est.position_m, c, n)
            if direct:
                dist = [float(np.linalg.norm(np.asarray(s.position_m) - mirror)) for s in direct]
                j = int(np.argmin(dist))
                if dist[j] <= association_m:
                    source_id = direct[j].id
        reflections.append(
            Reflection(
                id=k + 1,
                position_m=est.position_m,
                surface_point_m=_xyz(surface),
                plane_normal=_opt_xyz(normal),
                mirrored_position_m=_opt_xyz(mirror),
                frames=est.frames,
                peak_db=est.peak_db,
                residual_rms_deg=est.residual_rms_deg,
                blocked_fraction=est.blocked_fraction,
                source_id=source_id,
            )
        )
    return AcousticAnalysis(rays, tuple(direct), tuple(reflections), tuple(reflection_sources))


# --------------------------------------------------------------------------------------------
# 4. alarms explained by a reflection


EXPLAINED_NONE, EXPLAINED_DIRECT, EXPLAINED_REFLECTION = 0, 1, 2


@dataclass(frozen=True, eq=False)
class Explanation:
    """What explains each acoustic alarm point, seen from its frame's camera.

    kind: (N,) int8, ``EXPLAINED_NONE`` (no alarm, no frame, or only an untriangulated peak
    nearest), ``EXPLAINED_DIRECT`` or ``EXPLAINED_REFLECTION``; index: (N,) int64 into
    ``analysis.sources`` or ``analysis.reflections`` (-1 for none); angle_deg: (N,) the angle
    between the point and that source, seen from the camera (NaN for none).
    """

    kind: NDArray[np.int8]
    index: IntArray
    angle_deg: FloatArray


def explain_acoustic_alarms(
    points: ArrayLike,
    alarm: ArrayLike,
    analysis: AcousticAnalysis,
    views: Sequence[AcousticView],
    *,
    frame_of_max: ArrayLike | None,
    explain_max_deg: float = 15.0,
    gate_deg: float = 3.0,
    border_sigmas: float = 3.0,
) -> Explanation:
    """Which source each acoustic alarm point's alarm came from (module docstring, step 4).

    Seen from the camera of the point's frame of maximum, the candidates are the directions to
    every triangulated source and reflection image, and the untriangulated peaks of that frame;
    the nearest in angle, within ``explain_max_deg``, explains the point. An untriangulated
    peak within ``gate_deg`` of a known source's direction is that source's (for a peak on the
    image border, whose lobe is cut, within ``border_sigmas`` of its lobe width: its maximum
    lies up to ~3σ from the true direction and still reaches the alarm), not a competitor.
    points: (N, 3) map; alarm: (N,) bool acoustic alarm; frame_of_max: (N,) int, the views'
    ``frame_id`` of each point's maximum (-1 or a frame not in ``views``: unexplained). Without
    it, every view that has the point in its image is asked and the smallest angle wins.
    """
    p = as_points(points)
    n = p.shape[0]
    alarm_mask = np.asarray(alarm, dtype=bool).reshape(-1)
    kind = np.zeros(n, dtype=np.int8)
    index = np.full(n, -1, dtype=np.int64)
    angle_out = np.full(n, np.nan)
    all_sources = (*analysis.sources, *analysis.reflection_sources)
    if not all_sources or not alarm_mask.any():
        return Explanation(kind, index, angle_out)
    rays = analysis.rays
    assigned = np.zeros(len(rays), dtype=bool)
    for src in all_sources:
        assigned[list(src.ray_indices)] = True
    n_direct = len(analysis.sources)
    targets = np.array([src.position_m for src in all_sources], dtype=np.float64)
    cand_kind = np.r_[
        np.full(n_direct, EXPLAINED_DIRECT), np.full(len(targets) - n_direct, EXPLAINED_REFLECTION)
    ].astype(np.int8)
    cand_index = np.r_[np.arange(n_direct), np.arange(len(targets) - n_direct)].astype(np.int64)
    max_rad = math.radians(explain_max_deg)
    by_frame = {int(v.frame_id): v for v in views}

    def nearest(view: AcousticView, idx: IntArray) -> tuple[NDArray[np.int8], IntArray, FloatArray]:
        o = view.center_m
        u = _unit(p[idx] - o[None, :])
        cand = _unit(targets - o[None, :])
        ck, ci = cand_kind, cand_index
        own = np.flatnonzero(~assigned & (rays.frame_ids == view.frame_id))
        if own.size:  # a peak pointing at a known source (a cut lobe at the border) is its
            tol = np.where(rays.at_border[own], border_sigmas * rays.sigma_rad[own], 0.0)
            tol = np.maximum(tol, math.radians(gate_deg))
            to_known = np.arccos(np.clip(np.einsum("ij,kj->ik", rays.directions[own], cand), -1, 1))
            own = own[~np.any(to_known <= tol[:, None], axis=1)]
        if own.size:
            cand = np.concatenate([cand, rays.directions[own]])
            ck = np.r_[ck, np.full(own.size, EXPLAINED_NONE, dtype=np.int8)]
            ci = np.r_[ci, np.full(own.size, -1, dtype=np.int64)]
        cos = np.clip(np.einsum("ij,kj->ik", u, cand), -1.0, 1.0)
        best = np.argmax(cos, axis=1)
        ang = np.arccos(cos[np.arange(idx.size), best])
        ok = ang <= max_rad
        return (
            np.where(ok, ck[best], EXPLAINED_NONE).astype(np.int8),
            np.where(ok & (ck[best] != EXPLAINED_NONE), ci[best], -1),
            np.where(ok & (ck[best] != EXPLAINED_NONE), ang, np.nan),
        )

    alarmed = np.flatnonzero(alarm_mask)
    if frame_of_max is not None:
        fmax = np.asarray(frame_of_max, dtype=np.int64).reshape(-1)
        if fmax.shape[0] != n:
            msg = f"frame_of_max has {fmax.shape[0]} values for {n} map points"
            raise InputError(msg)
        for f in np.unique(fmax[alarmed]).tolist():
            view = by_frame.get(int(f))
            if view is None:
                continue
            idx = alarmed[fmax[alarmed] == f]
            kind[idx], index[idx], angle_out[idx] = nearest(view, idx)
        return Explanation(kind, index, np.degrees(angle_out))
    # no frame of maximum: every view that has the point in its image; the smallest angle wins
    for view in views:
        T = view.T_map_cam
        p_cam = np.einsum("ji,kj->ki", T[:3, :3], p[alarmed] - T[:3, 3][None, :])
        _, inside = view.camera.project(p_cam)
        idx = alarmed[inside]
        if idx.size == 0:
            continue
        k, i, a = nearest(view, idx)
        better = np.isfinite(a) & ~(a >= angle_out[idx])
        kind[idx[better]], index[idx[better]], angle_out[idx[better]] = (
            k[better],
            i[better],
            a[better],
        )
    return Explanation(kind, index, np.degrees(angle_out))


def analyse_acoustics(
    points: ArrayLike,
    views: Sequence[AcousticView],
    *,
    config: ReflectionConfig,
    acoustic_alarm_db: float,
) -> AcousticAnalysis:
    """Peaks of ``views`` → rays → sources and reflections (module docstring, steps 1–3).

    points: (N, 3) the map; views: the acoustic frames (distinct ``frame_id``); peaks count
    from ``config.peak_min_db``, or the acoustic alarm when that is None.
    """
    frames = [int(v.frame_id) for v in views]
    if len(set(frames)) != len(frames):
        msg = "acoustic views must have distinct frame_id values (the labeling's frame index)"
        raise InputError(msg)
    c = config
    rays = peak_rays(
        views,
        min_db=acoustic_alarm_db if c.peak_min_db is None else c.peak_min_db,
        separation_px=c.peak_separation_px,
        fit_window_px=c.fit_window_px,
        lobe_sigma_deg=c.lobe_sigma_deg,
        fallback_lobe_sigma_deg=c.fallback_lobe_sigma_deg,
    )
    return locate_sources(
        points,
        rays,
        max_ray_gap_deg=c.max_ray_gap_deg,
        min_parallax_deg=c.min_parallax_deg,
        min_views=c.min_views,
        max_residual_deg=c.max_residual_deg,
        source_cluster_m=c.source_cluster_m,
        min_pair_votes=c.min_pair_votes,
        surface_radius_m=c.surface_radius_m,
        near_margin_m=c.near_margin_m,
        source_margin_m=c.source_margin_m,
        min_blocked_fraction=c.min_blocked_fraction,
        plane_radius_m=c.plane_radius_m,
        association_m=c.association_m,
    )
