"""Settings of defect quantification (:func:`anomap.quantify.measure.quantify_defects`).

The method is Charron et al.'s (Sec. 3.3.2): keep the points of one class, split them into defects
by Euclidean clustering ("clustering thresholds are manually set given the expected spacing of the
defects"), project each onto its best-fitting plane and measure hull area, 2-D bounding box and, for
cracks, length (Tables 5 and 6). Where the paper is silent, values are ours and say why; the
severity rules are the Ontario Structure Inspection Manual's (OSIM, Ministry of Transportation
Ontario, Oct. 2000, rev. Apr. 2008, Part 1 Sec. 2.4 "Concrete" material defects) — Charron et al.'s
bridge and garage are in Kitchener, Ontario.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from anomap.config.base import StageModel

PositiveFloat = Annotated[float, Field(gt=0)]
Measure = Literal["max_dimension_m", "length_m", "area_m2", "depth_m", "mean_width_m", "volume_m3"]


class SeverityRule(StageModel):
    """One measure of one class against increasing bounds: a value below ``bounds[0]`` is
    ``severities[0]``, in [bounds[i-1], bounds[i]) ``severities[i]``, at or above the last bound
    the last severity. Several rules of a class: the worst (highest index) wins (OSIM's "or")."""

    defect_class: str
    """Class name as in ``class_names`` (e.g. ``spall``)."""
    measure: Measure = "max_dimension_m"
    """What is compared: ``max_dimension_m`` is the larger of the box length and the crack
    length."""
    bounds: tuple[float, ...]
    """Increasing bounds in the measure's unit (m, m², m³)."""
    severities: tuple[str, ...]
    """One more name than bounds, mildest first."""

    @model_validator(mode="after")
    def _check(self) -> SeverityRule:
        if len(self.severities) != len(self.bounds) + 1:
            msg = (
                f"severity rule for {self.defect_class!r}: {len(self.bounds)} bounds need "
                f"{len(self.bounds) + 1} severities, got {len(self.severities)}"
            )
            raise ValueError(msg)
        if list(self.bounds) != sorted(set(self.bounds)):
            msg = (
                f"severity rule for {self.defect_class!r}: bounds must increase, got {self.bounds}"
            )
            raise ValueError(msg)
        return self


_OSIM = ("light", "medium", "severe", "very_severe")


def _osim_rules() -> tuple[SeverityRule, ...]:
    return (
        # OSIM spalling: light < 150 mm in any direction or < 25 mm deep; medium 150-300 mm or
        # 25-50 mm; severe 300-600 mm or 50-100 mm; very severe > 600 mm or > 100 mm
        SeverityRule(defect_class="spall", bounds=(0.15, 0.30, 0.60), severities=_OSIM),
        SeverityRule(
            defect_class="spall", measure="depth_m", bounds=(0.025, 0.05, 0.10), severities=_OSIM
        ),
        # OSIM delamination: the same 150/300/600 mm in any direction
        SeverityRule(defect_class="delamination", bounds=(0.15, 0.30, 0.60), severities=_OSIM),
    )


class QuantifyConfig(StageModel):
    """Defect quantification: clustering, plane, areas, crack skeleton, spall depth, severity."""

    cluster_tolerance_m: PositiveFloat = 0.05
    """Single-linkage distance that joins labelled points into one defect. Charron et al.: "set
    given the expected spacing of the defects ... not very sensitive to this threshold" on dense
    maps; ours: 5 cm, five spacings of a 1 cm map, well below the spacing of distinct defects."""
    min_points: int = Field(5, ge=3)
    """Clusters with fewer labelled points are dropped as label noise (ours: a 5 cm crack on a
    1 cm map has five points, the shortest worth measuring)."""
    plane_threshold_m: PositiveFloat = 0.01
    """MSAC inlier distance of the robust plane fit, then least squares on the inliers (ours:
    a few times the 1–3 mm range noise of survey LiDAR, below a spall's 15 mm minimum depth)."""
    plane_iterations: int = Field(200, ge=1)
    """MSAC samples (3 points each): with half the points outliers, 200 samples miss a clean
    one with probability (1 − 0.5³)²⁰⁰ ≈ 3e-12."""
    spacing_m: PositiveFloat | None = None
    """The map's point spacing; None: measured per defect from the sampling density
    (``density_radius_spacings``). Drives every raster and the rim correction."""
    density_radius_spacings: PositiveFloat = 3.0
    """Radius of the disks the density is counted in, in nearest-neighbour spacings (ours: ~28
    points per disk, a 4 % count noise per probe, averaged over many probes)."""
    area_hull: Literal["concave", "convex"] = "concave"
    """What ``area_m2`` reports: the concave region (Charron et al. Table 5's "concave hull area")
    or the convex hull (Sec. 3.3.2). Both are always measured."""
    concave_method: Literal["count", "raster"] = "count"
    """Concave area as the points of the filled concave region × the area each point samples
    (1/density; ``count``) or as the region's raster grown by half a spacing (``raster``).
    ``count`` is unbiased for any sampling; the raster depends on how the rim falls on the
    sampling pattern (docs/quantify.md has both measured)."""
    alpha_spacings: PositiveFloat = 2.0
    """Closing radius of the concave region (the alpha of an alpha shape), in spacings: gaps
    up to about twice it between labelled points are closed; holes inside are filled."""
    rim_spacings: float = Field(0.5, ge=0)
    """The concave region's raster (``concave_method: raster``) is grown by this many spacings:
    the outermost points of a sampled region sit on average half a spacing inside its rim (1-D:
    the first and last of samples s apart lie s/2 in from the ends); 0: uncorrected."""
    convex_rim_spacings: float = Field(0.25, ge=0)
    """The convex hull is grown by this many spacings (Steiner: A + P·g + π g²). Less than the
    raster's half spacing because a hull spans the staircase of a sampling lattice at an angle
    to the edge (measured: s/2 overestimates by 3 %, none underestimates by 5 %; s/4 is within
    1 %, docs/quantify.md); 0: Charron et al.'s uncorrected hull."""
    box_rim_spacings: float = Field(0.0, ge=0)
    """The box's sides are grown by twice this many spacings. 0: along a straight edge the
    outermost of its many points lies close to the edge (measured bias of the uncorrected
    box's width and length under 0.3 %, docs/quantify.md)."""
    crack_classes: tuple[str, ...] = ("crack",)
    """Classes measured as cracks (length along the skeleton, mean width)."""
    crack_cell_spacings: PositiveFloat = 0.5
    """Skeleton raster cell, in spacings."""
    crack_join_spacings: PositiveFloat = 1.5
    """The band of crack points is dilated by this many spacings before thinning, so gaps up
    to 3 spacings along it stay one crack."""
    crack_bin_spacings: PositiveFloat = 3.0
    """Points are averaged in bins of this many spacings along the skeleton; the crack's length
    is the polyline through the bin means (bends sharper than a few bins are cut)."""
    spall_classes: tuple[str, ...] = ("spall",)
    """Classes measured as spalls (depth and volume below the intact surface)."""
    ring_inner_m: float = Field(0.02, ge=0)
    """The intact surface's plane is fitted to unlabelled points farther than this from the
    spall (a spall's labelled edge is uncertain by a few spacings; ours: 2 cm)."""
    ring_width_m: PositiveFloat = 0.10
    """... and at most ``ring_inner_m`` + this (ours: 10 cm, enough points for the fit, close
    enough for the surface to be flat)."""
    min_ring_points: int = Field(30, ge=3)
    """Fewer intact points around a spall: no depth (the plane of the spall itself is used for
    area and box)."""
    depth_smooth_spacings: PositiveFloat = 3.0
    """Depths are averaged over this radius (in spacings) before the maximum, so range noise
    does not add to the depth."""
    depth_quantile: float = Field(0.95, gt=0, le=1)
    """Depth is this quantile of the smoothed depths (1: the maximum; ours 0.95: a flat
    bottom's depth without the maximum's noise bias)."""
    severity_rules: tuple[SeverityRule, ...] = Field(default_factory=_osim_rules)
    """Per-class rules (OSIM spalling and delamination by largest dimension, spalls also by
    depth). Cracks have none by default: OSIM rates cracks by width (hairline < 0.1 mm, narrow
    0.1–0.3, medium 0.3–1.0, wide > 1.0 mm), far below what a map's point spacing resolves."""
    min_confident_points: int = Field(30, ge=1)
    """Findings of defects with fewer points are flagged low confidence."""


__all__ = ["Measure", "QuantifyConfig", "SeverityRule"]
