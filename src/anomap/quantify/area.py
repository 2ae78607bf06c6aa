"""Area of a defect from its points on their plane: convex hull (Charron et al. Sec. 3.3.2), concave
region (an occupancy raster closed at the point spacing), and the rim correction both need.

Points sample a surface: the outermost labelled points lie on average half a point spacing
inside the defect's true rim (in one dimension, an interval of length L sampled at spacing s
with a random offset has its first and last samples s/2 in from either end, so their span is
L − s). Any hull through the points therefore underestimates the area by about P · s/2 (P the
perimeter). Both areas here are corrected by growing the region by ``rim_m`` = s/2: for the
convex hull by Steiner's formula A + P·g + π g², for the concave region by a distance
transform of its raster. The spacing s itself comes from the sampling density ρ (points per
m² of surface, s = ρ^-½) measured by counting points in disks (:func:`density_per_m2`), not
from nearest-neighbour distances, which depend on how regular the sampling is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAX_CELLS = 6_000_000
"""Largest raster (cells) a region is drawn on; a coarser cell is used above it."""


@dataclass(frozen=True, eq=False)
class Raster:
    """A boolean raster of the plane: ``mask`` (H, W) over cells of ``cell_m`` whose centres
    are ``origin_m + (i + ½, j + ½) · cell_m`` (u along axis 0, v along axis 1)."""

    mask: BoolArray
    origin_m: FloatArray
    cell_m: float

    @property
    def area_m2(self) -> float:
        return float(self.mask.sum()) * self.cell_m**2

    def centers(self) -> FloatArray:
        """(M, 2) centres of the set cells (m)."""
        ij = np.argwhere(self.mask)
        out: FloatArray = self.origin_m + (ij + 0.5) * self.cell_m
        return out

    def cell_of(self, uv: ArrayLike) -> NDArray[np.int64]:
        """(N, 2) cell indices of (N, 2) plane coordinates (may fall outside the raster)."""
        a = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        return np.floor((a - self.origin_m) / self.cell_m).astype(np.int64)


def as_uv(uv: ArrayLike, name: str = "uv") -> FloatArray:
    a = np.asarray(uv, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        msg = f"{name} must be an (N, 2) array of in-plane coordinates in metres, got {a.shape}"
        raise InputError(msg)
    return a


def nn_spacing_m(uv: ArrayLike) -> float:
    """Median distance of (N, 2) points to their nearest neighbour (m); a first guess of the
    spacing (below the density spacing on irregular sampling). NaN under 2 points."""
    from scipy.spatial import cKDTree

    a = as_uv(uv)
    if a.shape[0] < 2:
        return float("nan")
    d, _ = cKDTree(a).query(a, k=2)
    pos = d[:, 1][d[:, 1] > 0]
    return float(np.median(pos)) if pos.size else float("nan")


def density_per_m2(uv: ArrayLike, probes_uv: ArrayLike, *, radius_m: float) -> float:
    """Points per m² of (N, 2) ``uv`` around (M, 2) probe locations: the mean count within
    ``radius_m`` of a probe over π r². Unbiased for any stationary sampling when probes are
    placed independently of the points (cell centres, not the points themselves, whose own
    count would add one each). NaN without probes."""
    from scipy.spatial import cKDTree

    a = as_uv(uv)
    q = as_uv(probes_uv, "probes_uv")
    if q.shape[0] == 0 or a.shape[0] == 0:
        return float("nan")
    counts = cKDTree(a).query_ball_point(q, r=radius_m, return_length=True)
    return float(np.mean(counts)) / (math.pi * radius_m**2)


def convex_hull(uv: ArrayLike) -> tuple[float, float, FloatArray]:
    """Area (m²), perimeter (m) and vertices (H, 2, counter-clockwise) of the convex hull of
    (N, 2) points; degenerate sets (under 3 points, collinear) give area 0, twice their span as
    perimeter and their extreme points."""
    from scipy.spatial import ConvexHull, QhullError

    a = as_uv(uv)
    if a.shape[0] >= 3:
        try:
            h = ConvexHull(a)
        except QhullError:
            pass
        else:
            return float(h.volume), float(h.area), a[h.vertices]
    if a.shape[0] == 0:
        return 0.0, 0.0, a
    c = a - a.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    t = c @ vt[0]
    ends = a[[int(np.argmin(t)), int(np.argmax(t))]]
    return 0.0, 2.0 * float(np.ptp(t)), ends


def convex_area_m2(uv: ArrayLike, *, rim_m: float = 0.0) -> float:
    """Convex hull area of (N, 2) points grown by ``rim_m`` (Steiner: A + P·g + π g²; Charron et al.
    Sec. 3.3.2's hull area for ``rim_m = 0``)."""
    area, perimeter, _ = convex_hull(uv)
    return area + perimeter * rim_m + math.pi * rim_m**2


def region_raster(
    uv: ArrayLike,
    *,
    cell_m: float,
    close_m: float,
    erode_m: float | None = None,
    pad_m: float = 0.0,
) -> Raster:
    """The concave region of (N, 2) points: their cells, closed by a disk of ``close_m``
    (dilate, then erode: gaps narrower than about 2·close_m between points are bridged, so
    the boundary runs through the outermost points), holes filled. The raster has ``pad_m`` of
    free margin for a later growth. ``erode_m`` (default ``close_m``) erodes less than the
    dilation: a closing removes a chain of points one spacing apart again (the union of disks
    is narrower than their radius between two points), so a crack's band is dilated only
    (``erode_m = 0``) to keep it one piece. Like an alpha shape of radius ``close_m`` (the
    boundary's sag between two rim points s apart is s²/(8·close_m)), without its
    triangulation.
    """
    from scipy import ndimage

    a = as_uv(uv)
    if a.shape[0] == 0:
        return Raster(np.zeros((1, 1), bool), np.zeros(2), cell_m)
    if cell_m <= 0 or close_m < 0:
        msg = f"raster cell must be > 0 m and closing ≥ 0 m, got {cell_m}, {close_m}"
        raise InputError(msg)
    margin = close_m + pad_m + 3.0 * cell_m
    lo = a.min(axis=0) - margin
    span = a.max(axis=0) + margin - lo
    while float(np.prod(np.ceil(span / cell_m))) > MAX_CELLS:
        cell_m *= 1.5
    shape = tuple(int(x) for x in np.ceil(span / cell_m).astype(np.int64) + 1)
    ij = np.floor((a - lo) / cell_m).astype(np.int64)
    occ = np.zeros(shape, dtype=bool)
    occ[ij[:, 0], ij[:, 1]] = True
    if close_m > 0:
        # distances between cell centres; a cell's continuous edge lies half a cell beyond its
        # centre, hence the half cell in the erosion
        near = ndimage.distance_transform_edt(~occ) * cell_m <= close_m
        e = close_m if erode_m is None else erode_m
        if e > 0:
            inner = ndimage.distance_transform_edt(near) * cell_m
            closed = (inner > e + 0.5 * cell_m) | occ
        else:
            closed = near
    else:
        closed = occ
    filled = ndimage.binary_fill_holes(closed)
    return Raster(np.asarray(filled, dtype=bool), lo, cell_m)


def grow(region: Raster, rim_m: float) -> Raster:
    """``region`` grown by ``rim_m``: the cells within rim_m of it (a distance transform, so
    the growth is round, not the square of a structuring element)."""
    from scipy import ndimage

    if rim_m <= 0:
        return region
    d = ndimage.distance_transform_edt(~region.mask) * region.cell_m
    return Raster(d <= rim_m + 0.5 * region.cell_m, region.origin_m, region.cell_m)


def concave_area_m2(
    uv: ArrayLike,
    *,
    spacing_m: float,
    close_spacings: float = 2.0,
    cell_spacings: float = 0.25,
    rim_m: float | None = None,
) -> float:
    """Area of the concave region of (N, 2) points sampled at ``spacing_m`` (m²): raster of
    ``cell_spacings`` · s cells, closed at ``close_spacings`` · s, grown by ``rim_m``
    (default s/2, the rim correction of the module docstring; 0 for none)."""
    g = 0.5 * spacing_m if rim_m is None else rim_m
    region = region_raster(
        uv,
        cell_m=cell_spacings * spacing_m,
        close_m=close_spacings * spacing_m,
        pad_m=g,
    )
    return grow(region, g).area_m2


__all__ = [
    "MAX_CELLS",
    "Raster",
    "as_uv",
    "concave_area_m2",
    "convex_area_m2",
    "convex_hull",
    "density_per_m2",
    "grow",
    "nn_spacing_m",
    "region_raster",
]
