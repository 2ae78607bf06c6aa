"""Settings of thermal defect segmentation in 2D (:mod:`anomap.detect.thermal`).

Two detectors, one model each:

- :class:`ThermalSegmentationConfig`: IR-SfM (Puliti et al. 2021) Sec. 3.2 and 4.3,
  Fig. 6 steps 5-9: Otsu background removal, a sliding temperature window over
  [mu - 1 sigma, mu + 2 sigma] of the foreground, Canny edges, closed contours of the defects.
- :class:`ThermalSpotConfig`: hot and cold spots by their contrast to a surrounding ring
  (STF-Inspector, Fig. 9: "compares the mean thermal value of the object and its peripheral area";
  the same ring rule as the map-level warnings of TA-Mapping in ``anomap.fusion.alarms``), absolute
  or relative to the ambient temperature.

Values the papers do not give are marked "ours", with why.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from anomap.config.base import StageModel

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(gt=0, le=1)]
Percentile = Annotated[float, Field(ge=0, le=100)]

ForegroundMode = Literal["warm", "cold", "all"]
KindFilter = Literal["hot", "cold", "both"]
ContrastMode = Literal["absolute", "relative"]
NestedMode = Literal["keep", "outer"]


class ThermalSegmentationConfig(StageModel):
    """IR-SfM Sec. 3.2: thermogram -> Otsu foreground -> sliding temperature windows ->
    Canny edges -> closed contours of the defects (Fig. 6, steps 5-8)."""

    foreground: ForegroundMode = "warm"
    """IR-SfM Sec. 3.2, Fig. 6 step 5: one Otsu threshold splits the histogram into foreground
    and background and "pixels in the background class are all set to zero" (the heated
    building is the warm class, sky and ground the cold one). ``cold`` keeps the cold class
    (a cooled object in a warm scene); ``all`` skips the step."""
    otsu_bins: Annotated[int, Field(ge=16, le=65536)] = 1024
    """Histogram bins for Otsu over the frame's range. Ours: finer than the seed's 256 grey
    levels, since the input here is temperature, not an 8-bit grey image."""
    low_sigma: float = -1.0
    """IR-SfM Sec. 3.2 and 4.3: the absolute minimum of the windows, in foreground standard
    deviations from its mean: "selected in the [-1 s; +2 s] range" (82% of a Gaussian)."""
    high_sigma: float = 2.0
    """IR-SfM Sec. 3.2 and 4.3: the absolute maximum of the windows (+2 s)."""
    window_c: PositiveFloat = 2.5
    """IR-SfM Sec. 3.2: "the size of the sliding temperature window was set to 2.5 °C"."""
    step_c: PositiveFloat | None = None
    """IR-SfM Sec. 4.3, Fig. 13: the best trade-off "with a temperature window step-size of
    2.5 °C". None: equal to ``window_c`` (adjacent windows, as in the seed)."""
    max_windows: Annotated[int, Field(ge=1)] = 64
    """Upper bound on the windows of one frame (a tiny step on a wide range); more is an error.
    Ours."""
    blur_sigma_px: NonNegativeFloat = 1.0
    """Gaussian smoothing before Canny (Canny 1986, the seed's ref. [63], smooths first), px.
    Ours: one pixel keeps a NETD-level noise (50-100 mK, Sec. 3.1) below the edge thresholds
    without moving straight edges."""
    canny_low_c_per_px: PositiveFloat = 0.08
    canny_high_c_per_px: PositiveFloat = 0.2
    """Canny hysteresis thresholds on the temperature gradient, °C per pixel (converted to the
    8-bit window image that OpenCV's Canny takes). Ours: a 1 °C step (the seed's "as low as
    1.0 °C", Sec. 2.1) blurred over ~1.5 px has a 0.27 °C/px peak gradient; the weak threshold
    continues an edge along a softer stretch."""
    close_px: Annotated[int, Field(ge=0, le=5)] = 2
    """Canny edge pixels this close are one chain (hysteresis breaks an edge where the contrast
    dips). Ours."""
    min_chain_px: Annotated[int, Field(ge=3)] = 12
    """Shorter edge chains are noise. Ours: the outline of the smallest defect
    (``min_area_px``) is ~16 px."""
    grow_px: Annotated[int, Field(ge=0)] = 6
    """A chain closes the iso-temperature region at its own temperature that stays within the
    chain's bounding box grown by this many pixels; a region running out of it is not enclosed
    by this chain. Ours: a Canny line lies a pixel off a blurred step."""
    support_px: Annotated[int, Field(ge=0)] = 2
    min_edge_support: Annotated[float, Field(ge=0, le=1)] = 0.5
    """At least this fraction of a region's boundary pixels must lie within ``support_px`` of a
    Canny edge of its window: the iso-line closes the gaps of an edge, it does not replace it.
    Ours."""
    min_area_px: Annotated[int, Field(ge=1)] = 20
    """Smaller closed regions are noise. Ours: the seed's smallest defect (9 cm^2, Table 1) is
    ~25 px at its 0.6 cm/px."""
    max_area_fraction: Fraction = 0.25
    """A region larger than this fraction of the foreground is the object itself, not a defect.
    Ours."""
    min_contrast_c: PositiveFloat = 1.0
    """A region must differ from its ring (median) by at least this, °C. IR-SfM Sec. 2.1:
    damaged and undamaged areas can differ by "lower than 1.0 °C"; we keep 1.0 to stay above
    gradients that "could be confused for a defect" (Sec. 4.3)."""
    ring_gap_px: Annotated[int, Field(ge=0)] = 2
    ring_width_px: Annotated[int, Field(ge=1)] = 6
    """The surroundings of a region: pixels farther than ``ring_gap_px`` and at most
    ``ring_gap_px + ring_width_px`` from it (the gap skips the blurred rim). Ours."""
    min_ring_px: Annotated[int, Field(ge=1)] = 10
    """Fewer foreground pixels in the ring: nothing to compare with, no defect. Ours."""
    kinds: KindFilter = "hot"
    """IR-SfM Sec. 3.2: "damages ... have higher temperature compared to their surroundings,
    it is more appropriate to investigate high-temperature ranges": hot regions by default."""
    merge_iou: Fraction = 0.5
    """The same defect found in several windows (IoU at least this) is kept once, from the
    window in which its edge temperature lies deepest. Ours."""
    nested: NestedMode = "keep"
    """A hotter core found in a higher window inside a larger region: ``keep`` reports both
    (IR-SfM Sec. 4.3: the contours of every interval are "superimposed to the original
    visible image"); ``outer`` keeps only the outer region (one record per place, as
    findContours' RETR_EXTERNAL). Measured on the lab frames (docs/thermal-defects.md):
    ``outer`` has fewer other detections but can swallow a failure in a warm halo."""
    nested_fraction: Fraction = 0.8
    """With ``nested="outer"``: a region with at least this share of its pixels inside a larger
    kept one is part of it. Ours."""
    ambient_percentile: Percentile = 5.0
    """Ambient temperature, when the sensor gives none: this percentile of the frame's valid
    pixels (used for :attr:`ThermalDefect.relative_contrast`). Ours: a low percentile is the
    sky or the unheated surroundings of an outdoor or lab thermogram."""
    relative_floor_c: PositiveFloat = 1.0
    """The denominator |surroundings - ambient| of the relative contrast is at least this, °C,
    so a surface at ambient does not divide by ~0. Ours."""

    @model_validator(mode="after")
    def _check(self) -> ThermalSegmentationConfig:
        if self.high_sigma <= self.low_sigma:
            msg = (
                f"high_sigma ({self.high_sigma}) must be larger than low_sigma "
                f"({self.low_sigma}); the seed uses -1 and +2"
            )
            raise ValueError(msg)
        if self.canny_high_c_per_px < self.canny_low_c_per_px:
            msg = (
                f"canny_high_c_per_px ({self.canny_high_c_per_px}) must be at least "
                f"canny_low_c_per_px ({self.canny_low_c_per_px})"
            )
            raise ValueError(msg)
        return self

    @property
    def resolved_step_c(self) -> float:
        """The window step, °C (``window_c`` when ``step_c`` is None)."""
        return self.window_c if self.step_c is None else self.step_c


class ThermalSpotConfig(StageModel):
    """Hot and cold spots: regions warmer or colder than the ring around them (STF-Inspector Fig. 9,
    the object's mean against "its peripheral area"; TA-Mapping's warnings in
    ``anomap.fusion.alarms`` use the same ring median)."""

    ring_inner_px: Annotated[int, Field(ge=1)] = 15
    ring_outer_px: Annotated[int, Field(ge=2)] = 25
    """The ring of the first pass: a pixel's background is the mean over an annulus
    (inner, outer] px around it, so a spot up to ~``ring_inner_px`` across stands out whole.
    Then each spot's surroundings are the median of the pixels in (``ring_gap_px``,
    ``ring_gap_px + ring_outer_px - ring_inner_px``] px of the spot. Ours: a 640 px wide
    thermogram of a facade at 10-20 m."""
    ring_gap_px: Annotated[int, Field(ge=0)] = 2
    """Gap between a spot and its ring (the blurred rim). Ours."""
    mode: ContrastMode = "absolute"
    """``absolute``: |spot - ring| >= ``min_contrast_c``; ``relative``: |spot - ring| /
    max(|ring - ambient|, ``relative_floor_c``) >= ``min_relative_contrast`` (STF-Inspector:
    relative thermal contrast tells leaks better than absolute differences, Sec. 5, Table 7)."""
    min_contrast_c: PositiveFloat = 1.0
    """IR-SfM Sec. 2.1: defects can be "lower than 1.0 °C" warmer; 1 °C is above a
    thermogram's NETD (0.05-0.1 °C) many times over."""
    min_relative_contrast: PositiveFloat = 0.2
    """Relative mode: the spot differs from its ring by a fifth of the ring's own excess over
    ambient. Ours."""
    ambient_percentile: Percentile = 5.0
    """Ambient, when the sensor gives none: this percentile of the frame. Ours."""
    relative_floor_c: PositiveFloat = 1.0
    """Least denominator of the relative contrast, °C. Ours."""
    blur_sigma_px: NonNegativeFloat = 1.0
    """Gaussian smoothing before thresholding, px. Ours (as for the segmentation)."""
    edge_fraction: Fraction = 0.5
    """A spot's extent: the pixels whose contrast to the ring is at least this fraction of the
    spot's peak contrast (0.5: half maximum, which puts the edge of a blurred step where the
    step is). Ours."""
    min_area_px: Annotated[int, Field(ge=1)] = 9
    """Smaller spots are noise. Ours."""
    min_ring_px: Annotated[int, Field(ge=1)] = 10
    """Fewer valid pixels in the ring: no surroundings, no spot. Ours."""
    kinds: KindFilter = "both"
    """Which spots to report."""

    @model_validator(mode="after")
    def _ring(self) -> ThermalSpotConfig:
        if self.ring_outer_px <= self.ring_inner_px:
            msg = (
                f"ring_outer_px ({self.ring_outer_px}) must be larger than "
                f"ring_inner_px ({self.ring_inner_px})"
            )
            raise ValueError(msg)
        return self
