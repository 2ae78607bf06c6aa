"""Settings of the labeling stage: images onto the map, and how the views of a point are fused.

One model, :class:`LabelingConfig`, with a sub-model per step; defaults cite the references.
References: Charron et al. (SLAM-centric inspection, Sec. 3.2.1 image extraction, Sec. 3.3.1 map
labeling by ray tracing; its software libbeam, ``beam_colorize``), TA-Mapping (thermal / acoustic
projection, Eq. 1-6; maximum values over repeated acquisitions, Sec. 5.4).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from anomap.config.base import StageModel
from anomap.labeling.project import ProjectionMode

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]

MaskFusion = Literal["log_odds", "vote"]


class ProjectionConfig(StageModel):
    """How one image is transferred onto the map (anomap.labeling.project)."""

    mode: ProjectionMode = "zbuffer"
    """``zbuffer``: the fast method (Charron et al. Sec. 3.3.1: map cropped to the image, hit map,
    splatted z-buffer, exact test where undecided); ``exact``: the reference ray casting, for
    tests (slow); ``projection``: TA-Mapping Eq. 1-6, no occlusion test."""
    hit_radius_m: PositiveFloat = 0.01
    """How close a pixel ray must pass to a map point to hit it: 1 cm, the hit threshold of the
    seed's ray tracer (libbeam ``beam_colorize::RayTrace``). Keep it at least the map's median
    point spacing (label_stream warns), or rays slip between the points of a near surface and
    label what is behind it (1.4 cm spacing: 14 % wrong labels at 1 cm, 0.5 % at 2 cm)."""
    depth_tolerance_m: NonNegativeFloat = 0.2
    """How far behind a pixel's first hit a point still counts as the same surface: 0.2 m, the
    depth threshold of the seed's occlusion-safe projection (libbeam
    ``ProjectionOcclusionSafe``), picked by its parameter search on the parking-garage map that
    tests/labeling uses (real maps are several cm thick: Charron et al. Table 7, 3.6-6.2 cm
    point-to-plane). With it 30 007 of that map's 54 240 points are labelled, libbeam expects
    30 041. Lower it for thin, clean maps where occluders stand close in front of surfaces."""
    min_range_m: PositiveFloat = 0.1
    """Nearer points are skipped: a point at range r covers a cone of half-angle asin(R / r) of
    the image (6 degrees at 0.1 m), and so close to a lens it is the robot, not the site."""
    max_range_m: PositiveFloat | None = None
    """Farther points get no value (a thermal camera's spot size grows with range); None: all."""


class KeyframeConfig(StageModel):
    """Which frames of a stream are used (Charron et al. Sec. 3.2.1: images are extracted "given a
    user-specified minimum rotation or translation in between each consecutively selected
    image", and "the trajectory can be used to filter out images that may have high distortion
    by calculating the rotation rates")."""

    enabled: bool = False
    """Off: every frame inside the trajectory is used (the rotation-rate limit still applies)."""
    min_translation_m: PositiveFloat = 0.25
    """A frame is used once the camera has moved this far since the last used frame ..."""
    min_rotation_deg: PositiveFloat = 10.0
    """... or turned this far (the seed leaves both to the user; at 0.25 m and 10 degrees
    consecutive views of surfaces 1-3 m away still overlap over most of the image)."""
    max_rotation_rate_deg_s: PositiveFloat | None = None
    """Frames taken while the camera turns faster than this are skipped (motion blur); None:
    no limit. Measured on the trajectory over ``rate_window_s`` around the stamp."""
    rate_window_s: PositiveFloat = 0.05


class FusionConfig(StageModel):
    """How the views of one point are combined (anomap.labeling.fusion)."""

    mask_fusion: MaskFusion = "log_odds"
    """``log_odds``: per class, a binary Bayes filter with the detector's precision: a view of
    the class adds logit(p), a view of anything else (background included) subtracts it, so
    that negative evidence lowers the class's probability; O(points x classes). ``vote``: the
    majority label over the views (Boyer-Moore, O(points) for any number of class or instance
    ids; background views vote too)."""
    detector_precision: Annotated[float, Field(gt=0.5, lt=1.0)] = 0.7
    """Probability that a pixel the detector labels as a class is that class. Charron et al. give
    none for their detectors (DIS-YOLO, SAM, Sec. 3.2.2); 0.7 weighs one view as moderate evidence,
    so that three agreeing views outvote one disagreeing view and a single view decides nothing
    firmly. Set it from the detector's validation precision."""
    background_id: int = 0
    """The mask value of "no class" (sim truth masks and most detectors: 0)."""
    class_ids: tuple[int, ...] | None = None
    """Class ids tracked by ``log_odds``; None: every id met, in the order met (up to
    ``max_classes``)."""
    max_classes: Annotated[int, Field(ge=1)] = 64
    """With ``class_ids`` None: more ids than this are an error (an instance mask wants
    ``vote``)."""

    @model_validator(mode="after")
    def _ids(self) -> FusionConfig:
        if self.class_ids is not None and self.background_id in self.class_ids:
            msg = f"class_ids must not contain the background id {self.background_id}"
            raise ValueError(msg)
        return self


class LabelingConfig(StageModel):
    """The labeling stage: which frames, how each is projected, how views are fused."""

    projection: ProjectionConfig = ProjectionConfig()
    keyframes: KeyframeConfig = KeyframeConfig()
    fusion: FusionConfig = FusionConfig()
    max_pose_gap_s: PositiveFloat | None = 0.5
    """An image between two trajectory poses further apart than this is skipped (a tracking
    dropout: interpolating across it would invent motion); None: no limit."""
    check_map_spacing: bool = True
    """Warn when the map's median point spacing exceeds twice the hit radius (occlusion leaks)."""
    max_dropped_fraction: Annotated[float, Field(ge=0, le=1)] = 0.5
    """Images of another size or encoding than the camera's, or with NaN/inf pixels, are
    dropped and counted (inspection.json ``dropped_frames``); when more than this share of a
    topic's images are, the run stops: more than half bad is a broken driver or a wrong rig,
    not a hiccup (ours). 0: stop at the first bad image; 1: never stop."""
