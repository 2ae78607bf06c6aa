"""Settings of the fusion stage: alarms, warnings, colour coding, findings, acoustic reflections
and repeatability, one model per step, nested in :class:`FusionConfig`.

Defaults come from TA-Mapping: alarm levels "set above 50 °C"
(adjustable 0–250 °C) and "above 50 dB" (adjustable 0–120 dB) in Sec. 4.3, the 0.01 m voxels of
the multi-sensor map in Sec. 4.4, the 35 °C mapping threshold of Sec. 5.3 and the five-mission
repeatability test of Sec. 5.4. Values the seed does not give are said to be ours, with why.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from anomap.config.base import StageModel

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]

ColourMode = Literal["channels", "exclusive"]
AreaMode = Literal["hull", "voxel"]


class AlarmConfig(StageModel):
    """Fixed alarm levels per modality (TA-Mapping Sec. 4.3). A point is in alarm when its fused
    value (the maximum over the frames that saw it) is strictly above the level."""

    thermal_alarm_c: float = Field(50.0, ge=0.0, le=250.0)
    """TA-Mapping Sec. 4.3: "an alarm level set above 50 °C ... adjusted to the tested object in
    the range from 0 °C to 250 °C"."""
    acoustic_alarm_db: float = Field(50.0, ge=0.0, le=120.0)
    """TA-Mapping Sec. 4.3: "alarm level set above 50 dB ... in the range from 0 dB to 120 dB"."""


class WarningConfig(StageModel):
    """Thermal warnings below the alarm: parts clearly warmer than their surroundings.

    TA-Mapping Sec. 6 notes that fixed thresholds miss anomalies an adaptive rule would catch; a
    warning is our answer: a cluster of points at least ``min_temperature_c`` warm whose peak
    exceeds the median temperature of the map points in a ring around it by ``min_contrast_c``.
    It is reported (level ``warning``) but it is never an alarm.
    """

    enabled: bool = True
    min_temperature_c: float = Field(35.0, ge=-50.0, le=250.0)
    """TA-Mapping Sec. 5.3: its thermal map marks "points with temperature above 35 °C"."""
    min_contrast_c: PositiveFloat = 10.0
    """Peak minus ring median. Ours: the seed's correctly operating module runs ~7 °C above its
    board (Fig. 9 (2)) and must stay silent; a 40 °C display in a 22 °C room (Fig. 9) is 18 °C
    above its surroundings."""
    ring_inner_m: NonNegativeFloat = 0.15
    ring_outer_m: PositiveFloat = 0.6
    """The surroundings: map points whose distance to the cluster's nearest point lies in
    (inner, outer]. The inner gap skips the blurred rim of a hot part (thermal PSF, a few cm at
    inspection range)."""
    min_ring_points: Annotated[int, Field(ge=1)] = 10
    """Fewer points with a temperature in the ring: no surroundings to compare with, no warning."""

    @model_validator(mode="after")
    def _ring(self) -> WarningConfig:
        if self.ring_outer_m <= self.ring_inner_m:
            msg = (
                f"warnings.ring_outer_m ({self.ring_outer_m}) must be larger than "
                f"warnings.ring_inner_m ({self.ring_inner_m})"
            )
            raise ValueError(msg)
        return self


class CodingConfig(StageModel):
    """The multi-sensor colour code of map.ply (TA-Mapping Sec. 4.3–4.4)."""

    voxel_size_m: PositiveFloat = 0.01
    """TA-Mapping Sec. 4.4: thermal and acoustic alarms "meet" when they share a 0.01 m voxel."""
    mode: ColourMode = "channels"
    """``channels`` (TA-Mapping Sec. 4.3): red = temperature linearly from 0 °C to the thermal
    alarm, blue = SPL linearly from 0 dB to the acoustic alarm, green = 255 where both alarms
    meet. ``exclusive`` (TA-Mapping Figs. 12–13): alarms only, red thermal-only, blue
    acoustic-only, green both, black elsewhere."""


class FindingsConfig(StageModel):
    """Clustering of alarmed points of all modalities into findings (TA-Mapping Sec. 6 proposes
    DBSCAN to cluster anomalies in 3D)."""

    cluster_distance_m: PositiveFloat = 0.10
    """DBSCAN eps: alarmed points closer than this (through a chain of alarmed points) are one
    place on the asset. Ours: larger than a LiDAR map's point spacing at a few metres (~5 cm),
    smaller than the gap between two machines."""
    min_cluster_points: Annotated[int, Field(ge=1)] = 1
    """DBSCAN min_samples. 1 is single-linkage Euclidean clustering: a tiny hot relay seen on
    two map points still makes a (low-confidence) finding rather than vanishing as noise."""
    min_points: Annotated[int, Field(ge=1)] = 5
    """A finding with fewer alarmed points is ``low_confidence``."""
    min_views: Annotated[int, Field(ge=1)] = 3
    """A finding seen by fewer frames (its best-seen point's count, per modality) is
    ``low_confidence``."""
    area_mode: AreaMode = "hull"
    """``hull``: area of the convex hull of the finding's points projected onto its PCA plane
    (robust to the map's density); ``voxel``: occupied ``coding.voxel_size_m`` squares on that
    plane times their area (no over-estimate on L-shaped findings, but sparse maps under-count).
    """


class ReflectionConfig(StageModel):
    """Acoustic sources triangulated across views, and reflections told from real sources.

    TA-Mapping Sec. 5.3 and 6: walls mirror a leak into a second blob on the map; "line-of-sight
    ... could help distinguish true anomaly sources" and "relocation of cluster centers could
    enable differentiation between reflections and true indications". A reflection's rays meet
    at the mirror image of its source (the image-source method), which lies behind the
    reflecting surface; the segment from each camera towards it crosses that surface.
    """

    enabled: bool = True
    peak_min_db: float | None = Field(None, ge=0.0, le=120.0)
    """Peaks of an SPL image at or above this are rays. None: the acoustic alarm level (only
    peaks that can raise an alarm matter)."""
    peak_separation_px: Annotated[int, Field(ge=1)] = 3
    """Two peaks of one image are at least this many pixels apart (non-maximum suppression)."""
    fit_window_px: Annotated[int, Field(ge=1)] = 2
    """Half-size of the window of the quadratic fit (in dB) that gives a peak's sub-pixel
    position and its lobe width: (2 w + 1)² pixels."""
    lobe_sigma_deg: PositiveFloat | None = None
    """1σ angular width of the array's main lobe. None: fitted per peak from the image, falling
    back to ``fallback_lobe_sigma_deg``."""
    fallback_lobe_sigma_deg: PositiveFloat = 3.07
    """The seed's Sorama L642 (Sec. 3.1, 5–10 kHz): FWHM 1.02 λ/D = 7.2° at 7.07 kHz for a
    0.4 m aperture (our assumption), σ = FWHM / 2.355."""
    max_ray_gap_deg: PositiveFloat = 1.5
    """Two rays (of different frames) meet when their closest approach, over the range, is
    below this angle. Ours: sub-pixel peaks of a 64 px / 90° image (~0.3°) plus pose and
    extrinsic errors."""
    min_parallax_deg: PositiveFloat = 3.0
    """Rays closer than this in direction do not triangulate (depth undetermined)."""
    min_views: Annotated[int, Field(ge=2)] = 3
    """A source needs rays from this many frames."""
    max_residual_deg: PositiveFloat = 1.0
    """RMS angular residual of a source's rays at its least-squares point; worse rays are
    dropped one by one, and a source that stays worse is rejected."""
    source_cluster_m: PositiveFloat = 0.2
    """DBSCAN eps on the pairwise ray meeting points that seed the source hypotheses."""
    min_pair_votes: Annotated[int, Field(ge=1)] = 3
    """DBSCAN min_samples there: a hypothesis needs this many meeting pairs."""
    surface_radius_m: PositiveFloat = 0.05
    """A map point this close to the camera → source segment is a surface in the way. Use about
    the map's point spacing (a sparser map needs more)."""
    near_margin_m: NonNegativeFloat = 0.3
    """The segment's first metres (the robot itself) are not tested."""
    source_margin_m: NonNegativeFloat = 0.15
    """Nor its last ones: a real source sits on its own surface."""
    min_blocked_fraction: Fraction = 0.5
    """A source whose segments are blocked in at least this fraction of its frames is a
    reflection."""
    plane_radius_m: PositiveFloat = 0.5
    """The reflecting plane is fitted to the map points this close to where the segments cross
    the surface; the reflection's real source is the mirror image across it."""
    association_m: PositiveFloat = 0.3
    """A direct source belongs to a finding, and a reflection to a real source or finding,
    within this distance."""
    source_radius_m: PositiveFloat = 0.5
    """An acoustic alarm point explained by a direct source farther than this from it is where
    the lobe fell on the background (the wall behind a manipulator's suction cup): its alarm is
    dropped. Ours: the alarm footprint of a 58 dB peak (±5.7° at 50 dB) is ±0.3 m at 3 m."""
    explain_max_deg: PositiveFloat = 15.0
    """An acoustic alarm point is explained by the source (or untriangulated peak) nearest in
    angle, seen from the camera of its frame of maximum, up to this angle (≈ 5σ of the lobe,
    35 dB down): its alarm is dropped when that is a reflection, or a direct source farther
    than ``source_radius_m``."""


class FusionConfig(StageModel):
    """The fusion stage: per-point alarms → colour code → reflections out → findings."""

    alarms: AlarmConfig = AlarmConfig()
    warnings: WarningConfig = WarningConfig()
    coding: CodingConfig = CodingConfig()
    findings: FindingsConfig = FindingsConfig()
    reflections: ReflectionConfig = ReflectionConfig()


class RepeatConfig(StageModel):
    """Repeatability across repeated runs of one route (TA-Mapping Sec. 5.4: five missions)."""

    association_radius_m: PositiveFloat = 0.5
    """Findings of different runs whose centers are closer than this are the same place. Ours:
    above the seed's spread of thermal maxima on the board (Fig. 14a), below the distance
    between two assets."""
