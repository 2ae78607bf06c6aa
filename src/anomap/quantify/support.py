"""Where a crack can be (issue #17): a crack is a fracture of a surface, so a crack cluster is kept
only where the map around it is a large plane (a slab, a wall, a column face: "planes of
concrete, not cables, grilles, textures of machines") and where its measures are those of a
crack in metric units (the map gives the scale, whatever the camera's resolution).

The support of a cluster is the map within ``band_m`` (3-D) of its points, members included:

1. its robust plane (MSAC, :func:`anomap.quantify.plane.fit_plane`, inliers within
   ``threshold_m``);
2. ``planar_fraction``: the share of the support's points on that plane (a cable, a pipe, a
   machine's curved or cluttered front put most of their neighbourhood off any plane);
3. ``on_plane_fraction``: the share of the cluster's own points on it (a cluster across an
   edge or on a thin part in front of a wall is not a crack of the wall);
4. ``fill_fraction``: the band around the crack in the plane (the cells within ``band_m`` of a
   member's cell) and the share of its cells that hold a plane inlier: a plane that extends
   ``band_m`` on both sides fills it; a cable's strip, a small part, a grille's bars and an
   edge leave it empty in part;
5. ``texture_fraction``: the share of the map within ``texture_radius_m`` of the crack (its own
   points left out) that holds crack labels of no crack (specks, blobs, label noise: not in a
   cluster of a crack's size): a crack is a line on an otherwise intact surface; where the
   detector speckles the surface around, it answers the surface's texture (the machine room's
   concrete floor), not a crack. Another crack-sized piece nearby (the same crack beyond a
   gap, a second crack) is not texture.

:func:`crack_rejection` tests the size first: length along the skeleton at least
``min_length_m``, mean width (concave area / length, the band's footprint) at most
``max_width_m`` plus the footprint the map adds (``width_spacings`` point spacings: a map
cannot resolve a 1 mm crack), and length / width at least ``min_elongation``; then the
support.

Every function here is a pure function of arrays; :func:`anomap.quantify.measure.screen_cracks`
applies them to measured defects.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.clustering import as_points
from anomap.errors import InputError
from anomap.quantify.plane import fit_plane

FloatArray = NDArray[np.float64]

Reason = Literal[
    "short",
    "wide",
    "not_elongated",
    "no_support",
    "not_planar",
    "off_plane",
    "small_support",
    "textured",
]
"""Why a crack cluster was rejected, in the order :func:`crack_rejection` tests them."""

REASONS: tuple[Reason, ...] = get_args(Reason)

MAX_BAND_CELLS = 4_000_000
"""The band's raster is coarsened above this many cells (a very long crack on a fine cell)."""


@dataclass(frozen=True)
class CrackSupport:
    """The map around one crack cluster (module docstring): ``n_points`` support points
    (members included), the fractions in [0, 1], ``rms_m`` of the plane's inliers, ``normal``
    the plane's unit normal (3,)."""

    n_points: int
    planar_fraction: float
    on_plane_fraction: float
    fill_fraction: float
    rms_m: float
    normal: tuple[float, float, float]
    texture_fraction: float = 0.0

    @classmethod
    def empty(cls, n_points: int = 0) -> CrackSupport:
        """No support: too few points to fit a plane."""
        return cls(n_points, 0.0, 0.0, 0.0, float("nan"), (0.0, 0.0, 0.0))

    @classmethod
    def ideal(cls) -> CrackSupport:
        """A support every check passes (to test a crack's size alone)."""
        return cls(2**62, 1.0, 1.0, 1.0, 0.0, (0.0, 0.0, 1.0))


def band_fill(
    members_uv: ArrayLike,
    support_uv: ArrayLike,
    *,
    band_m: float,
    cell_m: float,
) -> float:
    """Share of the band's cells that hold a support point: the band is the cells whose centre
    lies within ``band_m`` of a cell holding a member, on a raster of ``cell_m`` (m) in the
    plane; members_uv (K, 2), support_uv (M, 2) the plane's inliers (members may be among
    them). ``cell_m`` should be about twice the point spacing so that a sampled plane fills
    every cell. 0 when there are no members."""
    from scipy import ndimage

    m = np.asarray(members_uv, dtype=np.float64).reshape(-1, 2)
    s = np.asarray(support_uv, dtype=np.float64).reshape(-1, 2)
    if band_m <= 0 or cell_m <= 0:
        msg = f"band and cell must be > 0 m, got {band_m}, {cell_m}"
        raise InputError(msg)
    if m.shape[0] == 0:
        return 0.0
    lo = m.min(axis=0) - band_m - 2 * cell_m
    span = m.max(axis=0) + band_m + 2 * cell_m - lo
    while float(np.prod(np.ceil(span / cell_m) + 1)) > MAX_BAND_CELLS:
        cell_m *= 1.5
    shape = tuple(int(x) for x in np.ceil(span / cell_m).astype(np.int64) + 1)
    mij = np.floor((m - lo) / cell_m).astype(np.int64)
    seed = np.zeros(shape, dtype=bool)
    seed[mij[:, 0], mij[:, 1]] = True
    band = ndimage.distance_transform_edt(~seed) * cell_m <= band_m
    sij = np.floor((s - lo) / cell_m).astype(np.int64)
    ok = np.all((sij >= 0) & (sij < np.asarray(shape)), axis=1)
    held = np.zeros(shape, dtype=bool)
    held[sij[ok, 0], sij[ok, 1]] = True
    total = int(band.sum())
    return float((band & held).sum() / total) if total else 0.0


def crack_support(
    members: ArrayLike,
    others: ArrayLike,
    *,
    band_m: float,
    threshold_m: float,
    cell_m: float,
    iterations: int = 200,
    context_labelled: ArrayLike | None = None,
) -> CrackSupport:
    """The support of a crack cluster (module docstring). members: (K, 3) the cluster's points;
    others: (M, 3) the other map points within ``band_m`` of them (m); threshold_m: the plane's
    inlier distance; cell_m: the band raster's cell (about twice the point spacing);
    context_labelled: (M',) bool, whether each map point within the texture radius of the
    crack (its own points left out) is labelled crack (None: texture fraction 0)."""
    mem = as_points(members)
    oth = as_points(others)
    pts = np.concatenate([mem, oth])
    n = int(pts.shape[0])
    texture = 0.0
    if context_labelled is not None:
        lab = np.asarray(context_labelled, dtype=bool).reshape(-1)
        texture = float(lab.mean()) if lab.size else 0.0
    if mem.shape[0] == 0 or n < 3:
        return dataclasses.replace(CrackSupport.empty(n), texture_fraction=texture)
    plane = fit_plane(pts, threshold_m=threshold_m, iterations=iterations)
    inl = plane.inliers
    k = mem.shape[0]
    fill = band_fill(plane.project(mem), plane.project(pts[inl]), band_m=band_m, cell_m=cell_m)
    nx, ny, nz = (float(v) for v in plane.normal)
    return CrackSupport(
        n_points=n,
        planar_fraction=float(inl.mean()),
        on_plane_fraction=float(inl[:k].mean()),
        fill_fraction=fill,
        rms_m=float(plane.rms_m),
        normal=(nx, ny, nz),
        texture_fraction=texture,
    )


def crack_rejection(
    support: CrackSupport,
    *,
    length_m: float,
    width_m: float,
    spacing_m: float,
    min_length_m: float,
    max_width_m: float,
    width_spacings: float,
    min_elongation: float,
    min_support_points: int,
    min_planar_fraction: float,
    min_on_plane_fraction: float,
    min_fill_fraction: float,
    max_texture_fraction: float = 1.0,
) -> Reason | None:
    """Why a crack of this length, mean width (m) and support is not a crack, or None (kept).
    The size first (cheap to read), then the support; ``spacing_m``: the map's point spacing,
    ``width_spacings`` of it are added to ``max_width_m`` (the footprint of a band of points)."""
    if not length_m >= min_length_m:
        return "short"
    if not width_m <= max_width_m + width_spacings * spacing_m:
        return "wide"
    if not length_m >= min_elongation * width_m:
        return "not_elongated"
    if support.n_points < min_support_points:
        return "no_support"
    if not support.planar_fraction >= min_planar_fraction:
        return "not_planar"
    if not support.on_plane_fraction >= min_on_plane_fraction:
        return "off_plane"
    if not support.fill_fraction >= min_fill_fraction:
        return "small_support"
    if not support.texture_fraction <= max_texture_fraction:
        return "textured"
    return None


__all__ = [
    "REASONS",
    "CrackSupport",
    "Reason",
    "band_fill",
    "crack_rejection",
    "crack_support",
]
