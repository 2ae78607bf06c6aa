"""Settings of the classical RGB defect detectors (:mod:`anomap.detect.cracks`, ``spalls``).

- :class:`CrackDetectorConfig`: dark thin lines by a multi-scale ridge filter, hysteresis and a
  skeleton. Defaults: tuned on CrackForest images 001-030 (``bench/bench_cracks.py --tune``,
  pixel F1 at 2 px tolerance, the convention of Shi et al. 2016); 031-059 stay held out for the
  figures in docs/rgb-defects.md.
- :class:`SpallSegmenterConfig`: regions darker or of another colour than the surface around
  them. Charron et al. (Sec. 3.3.2) label spalls and cracks with a learned model and give no
  thresholds; the defaults here are ours, with why.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field, model_validator

from anomap.config.base import StageModel
from anomap.detect.cracks import Connectivity, FlattenMode, MaskMode, RidgeFilter
from anomap.detect.spalls import SpallMode

PositiveFloat = Annotated[float, Field(gt=0)]


class CrackDetectorConfig(StageModel):
    """:func:`anomap.detect.cracks.detect_cracks` (grey -> flatten -> ridge -> hysteresis ->
    small parts off -> skeleton and measures)."""

    flatten: FlattenMode = "closing"
    """Background division by a grey closing. Tuned: best F1 per flattening on CrackForest
    001-030 at 2 px, stage 1 of ``--tune``: closing 21 px 0.815, closing 15 px 0.812, 31 px
    median 0.804 (no flattening scored 0.69 in the first screening)."""
    flatten_size_px: Annotated[int, Field(ge=3)] = 21
    """Disk diameter of the closing, px: wider than the cracks (CrackForest: 2-10 px, mean 3.7
    from label area / skeleton length), narrow enough to follow shading. Tuned (15 or 21)."""
    ridge_filter: RidgeFilter = "sato"
    """Sato et al. 1998 line filter for dark ridges. Tuned: beat meijering (0.805) in the
    grid, and frangi (0.72 vs 0.78 for sato) in the first screening."""
    sigmas_px: tuple[PositiveFloat, ...] = (3.0, 4.0, 5.0)
    """Hessian scales, px. Tuned among (2, 3, 4), (2.5, 3.5, 4.5), (3, 4, 5), (3, 4, 5, 6): the
    larger ones won on 001-030, whose labelled cracks are 4.2 px wide on average; 031-059
    (3.2 px) prefer (2, 3, 4) (the 2-fold check in docs/rgb-defects.md)."""
    high_z: float = 3.25
    """Strong ridge pixels: response above this many robust standard deviations (1.4826 MAD) of
    the image's own response. Tuned (2.5-4.5)."""
    low_z: float = 2.4375
    """Weak pixels kept where connected to strong ones (hysteresis, as in Canny): 0.75 high_z.
    Tuned (0.7-0.95 high_z)."""
    min_size_px: Annotated[int, Field(ge=1)] = 250
    """Components with fewer pixels are texture, not cracks. Tuned (100-500)."""
    connectivity: Connectivity = 4
    """Neighbours that join pixels into one component for the size test. Tuned (4 and 8 tie
    within 0.0001 F1)."""
    mask_mode: MaskMode = "core"
    """``core``: the mask trimmed to each crack's half-depth core grown by 1 px; ``ridge``: the
    hysteresis mask as wide as the filter. Tuned: with the other defaults, core 0.823 vs ridge
    0.814 F1 on 001-030 (precision 0.830 vs 0.810, the same recall)."""

    @model_validator(mode="after")
    def _check(self) -> CrackDetectorConfig:
        if self.low_z > self.high_z:
            msg = f"low_z ({self.low_z}) must not exceed high_z ({self.high_z})"
            raise ValueError(msg)
        if not self.sigmas_px:
            msg = "sigmas_px needs at least one scale"
            raise ValueError(msg)
        return self

    def detector_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :func:`anomap.detect.cracks.detect_cracks`."""
        return self.model_dump()


class SpallSegmenterConfig(StageModel):
    """:func:`anomap.detect.spalls.segment_spalls` (L*a*b* -> robust background -> score ->
    hysteresis -> opening / closing -> regions)."""

    window_px: Annotated[int, Field(ge=15)] | None = None
    """Background median window; None: a third of the image's short side. Ours: a region up to
    about half the window is measured at its full size (tests/detect/test_spalls.py)."""
    mode: SpallMode = "any"
    """``any``: darker or lighter counts; ``dark``: only darker lightness (spalls in shadow),
    colour either way. Ours: stains and efflorescence are lighter."""
    chroma_weight: Annotated[float, Field(ge=0)] = 1.0
    """Weight of the a*, b* terms against L*; 0 ignores colour. Ours: equal, as in CIE76."""
    high_score: PositiveFloat = 6.0
    """Seed pixels: score above 6 robust standard deviations. Ours: surface texture reaches ~4."""
    low_score: PositiveFloat = 3.5
    """Region pixels joined to seeds (hysteresis). Ours."""
    min_thickness_px: Annotated[int, Field(ge=1)] = 7
    """Opening disk: thinner regions (cracks, joints) are left to the crack detector. Ours:
    above the widest CrackForest crack core."""
    min_area_px: Annotated[int, Field(ge=1)] = 150
    """Smaller regions are dropped. Ours."""

    @model_validator(mode="after")
    def _check(self) -> SpallSegmenterConfig:
        if self.low_score > self.high_score:
            msg = f"low_score ({self.low_score}) must not exceed high_score ({self.high_score})"
            raise ValueError(msg)
        return self

    def segmenter_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :func:`anomap.detect.spalls.segment_spalls`."""
        return self.model_dump()
