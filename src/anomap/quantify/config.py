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


class CrackSupportConfig(StageModel):
    """Where a crack can be (:mod:`anomap.quantify.support`, issue #17): a crack cluster is kept
    only on a large plane of the map and with a crack's metric size; the others are dropped
    with a counted reason (:func:`anomap.quantify.measure.screen_cracks`)."""

    enabled: bool = True
    """False: every crack cluster is kept (the measures alone, as before the screen)."""
    min_length_m: PositiveFloat = 0.15
    """Shorter cracks (along the skeleton) are dropped. Seed 003 (Charron et al.) Table 6: the
    garage's shortest crack is 0.17 m long (0.19 m box); the soffit scene draws 0.19-1.4 m. The
    machine room's false cracks (texture, edges of parts) are mostly 4-15 cm."""
    max_width_m: PositiveFloat = 0.01
    """Largest true mean width (m) ... plus ``width_spacings`` point spacings (below). Seed 003
    Table 3: the inspection camera resolves cracks from 2.1 mm (garage) / 3.5 mm (bridge); OSIM
    calls > 1 mm wide; wider than 1 cm is a joint, a gap or a spall's edge, not a crack."""
    width_spacings: float = Field(3.0, ge=0)
    """The band of points a crack labels is wider than the crack: about the labeling's hit
    radius on each side plus a spacing (a map cannot resolve a 1 mm crack); this many spacings
    are allowed on top of ``max_width_m``."""
    min_elongation: PositiveFloat = 5.0
    """Length / mean width at least this (a crack is a line; a blob of texture is not)."""
    band_m: PositiveFloat = 0.20
    """The support is the map within this of the crack's points (3-D), and its plane must fill
    the band this wide on both sides of the crack: a crack lies on a surface at least about
    0.4 m across (a column face is 0.65 m, seed 003 Table 9); a cable, a pipe, a bar of a
    grille, a small part of a machine does not fill it. 0.15 m kept a dark line along the
    plenum's 0.35 m duct face; 0.2 m drops it."""
    threshold_m: PositiveFloat = 0.03
    """Inlier distance of the support's plane: about 3 σ of the 7-13 mm scatter of the
    simulated maps' planes (machine room floor, soffit: measured on 0.3 m patches); a survey
    map's 1-3 mm would allow 1 cm."""
    cell_spacings: PositiveFloat = 2.0
    """The band's raster cell in point spacings: a sampled plane puts a point in every cell
    of twice its spacing."""
    min_support_points: int = Field(30, ge=3)
    """Fewer map points around the crack: no support (a crack floating in sparse data)."""
    min_planar_fraction: float = Field(0.6, ge=0, le=1)
    """Share of the support's points on its plane at least this (ours: a plane with a crack near
    an edge or a wall corner keeps 0.7 or more; a curved or cluttered surface has less)."""
    min_on_plane_fraction: float = Field(0.8, ge=0, le=1)
    """Share of the crack's own points on the support's plane at least this."""
    min_fill_fraction: float = Field(0.7, ge=0, le=1)
    """Share of the band's cells holding a point of the plane at least this (ours: the floor
    and slab fill 0.8-1.0; the machine room's cables and machine parts 0.2-0.6)."""
    texture_radius_m: PositiveFloat = 0.5
    """The map within this of the crack is where other crack labels mean texture."""
    max_texture_fraction: float = Field(0.005, ge=0, le=1)
    """At most this share of the map within ``texture_radius_m`` of a crack may hold crack
    labels that are no crack (specks and blobs: the clusters of no crack's size, and label
    noise). A crack is a line on an intact surface; the detector answering the machine room's
    concrete floor leaves 0.8-19 % around its longest chains; a true soffit crack had 0.1 %
    (ours: 0.5 %, measured in docs/quantify.md)."""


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
    crack_cluster_tolerance_m: PositiveFloat | None = None
    """Single-linkage distance for the classes of ``crack_classes``; None: ``cluster_tolerance_m``.
    A crack's labels have gaps (views that missed it, a coarse map): on the soffit scene
    sampled at 2 cm, 5 cm split a 1.29 m crack in two (both kept, each with its length). 10 cm
    joins them, but also joins the specks a detector leaves on a textured floor into chains
    that look like cracks (the machine room), so the default stays at 5 cm."""
    crack_link_gap_m: float = Field(0.15, ge=0)
    """Pieces of a crack are joined across gaps up to this where one continues the other
    (:func:`anomap.quantify.clustering.link_collinear`; 0: no joining). A crack's labels have
    gaps (views that missed it, a coarse map): the machine room's 0.81 m painted floor crack
    came out in three pieces 6 cm apart, a soffit crack in two; ours: 15 cm, twice the gaps
    seen. The joined texture chains of the machine room's floor stay below a crack's size."""
    crack_link_angle_deg: float = Field(30.0, gt=0, le=90)
    """... where the two ends face each other within this angle (a crack goes on; specks of
    texture rarely line up end to end)."""
    crack_link_end_m: PositiveFloat = 0.20
    """An end's direction is the principal axis of the piece's points within this of it."""
    crack_link_lateral_m: PositiveFloat = 0.08
    """... and the gap lies along the line within this, in 3-D (the machine room's painted
    floor crack: its pieces' ends 6 cm apart across its 4 cm band and the floor's 1-3 cm
    height scatter)."""
    crack_cell_spacings: PositiveFloat = 0.5
    """Skeleton raster cell, in spacings."""
    crack_join_spacings: PositiveFloat = 1.5
    """The band of crack points is dilated by this many spacings before thinning, so gaps up
    to 3 spacings along it stay one crack."""
    crack_bin_spacings: PositiveFloat = 3.0
    """Points are averaged in bins of this many spacings along the skeleton; the crack's length
    is the polyline through the bin means (bends sharper than a few bins are cut)."""
    crack_plane_ring_m: float = Field(0.05, ge=0)
    """A crack's plane is fitted to its points and the intact points within this of them
    (when ``min_ring_points`` are there; 0: its points alone). Its points lie near a line, so
    their own plane turns about it with the range noise: on a 6 mm band with 9 mm noise it
    tilted enough to make a 0.48 m soffit crack 16 % long (ours: 5 cm, a few spacings)."""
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
    crack_support: CrackSupportConfig = Field(default_factory=CrackSupportConfig)
    """Where a crack can be: cracks off a large plane or of no crack's size are dropped
    (``anomap inspect``'s defects; :func:`anomap.quantify.measure.screen_cracks`)."""


__all__ = ["CrackSupportConfig", "Measure", "QuantifyConfig", "SeverityRule"]
