"""Settings of the change-detection stages (STF-Inspector, Sec. 2.3 and 3).

One pydantic model per stage, nested in :class:`ChangeConfig`. Each field says where its default
comes from: the seed where it gives a value, the sensor's data sheet (Lepton 3.5, L515, DHT11;
STF-Inspector Table 1), or ours (said so) where the paper is silent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from anomap.config.base import StageModel
from anomap.mapping.align import AlignConfig

FeatureSet = Literal["stf", "hausdorff", "absolute", "no_env", "anomap"]

#: The feature names each model variant reads (STF-Inspector Fig. 10 and the comparisons of Sec. 3).
FEATURE_SETS: dict[str, tuple[str, ...]] = {
    # the seed's MLP input (Sec. 2.3.1): η, ΔD, ΔT, ΔT_e, ΔH_e
    "stf": ("eta", "delta_d_raw_m", "delta_t_rel_c", "delta_te_c", "delta_he"),
    # Table 6: Hausdorff distance (Eq. 7) instead of the percentile distance (Eq. 8)
    "hausdorff": ("eta", "delta_h_m", "delta_t_rel_c", "delta_te_c", "delta_he"),
    # Table 7: absolute object temperature difference instead of the relative one (Fig. 9)
    "absolute": ("eta", "delta_d_raw_m", "delta_t_abs_c", "delta_te_c", "delta_he"),
    # Table 8: without the environment temperature and humidity
    "no_env": ("eta", "delta_d_raw_m", "delta_t_rel_c"),
    # ours: the history-aware distance, the per-view change maps and the ambient cues; each
    # head reads its own fault's cues (HEAD_FEATURES)
    "anomap": (
        "eta",
        "delta_d_excess_m",
        "delta_d_plane_excess_m",
        "view_near_area_m2",
        "view_far_area_m2",
        "view_cold_patch_excess_c",
        "view_cold_object_c",
        "delta_he",
    ),
}

#: The same comparisons for our feature set (Tables 6-8): Hausdorff instead of the history-aware
#: percentile distances (point to point and point to plane); the object-level absolute thermal
#: differences instead of the per-view relative ones; without the ambient temperature and
#: humidity.
ANOMAP_VARIANTS: dict[str, tuple[str, ...]] = {
    "anomap_hausdorff": (
        "eta",
        "delta_h_m",
        "view_near_area_m2",
        "view_far_area_m2",
        "view_cold_patch_excess_c",
        "view_cold_object_c",
        "delta_he",
    ),
    "anomap_absolute": (
        "eta",
        "delta_d_excess_m",
        "delta_d_plane_excess_m",
        "view_near_area_m2",
        "view_far_area_m2",
        "delta_t_abs_c",
        "delta_t_spot_abs_c",
        "delta_he",
    ),
    "anomap_no_env": (
        "eta",
        "delta_d_excess_m",
        "delta_d_plane_excess_m",
        "view_near_area_m2",
        "view_far_area_m2",
        "view_cold_patch_excess_c",
        "view_cold_object_c",
    ),
}

_GEOMETRY = {
    "eta",
    "delta_d_excess_m",
    "delta_d_plane_excess_m",
    "delta_h_m",
    "view_near_area_m2",
    "view_far_area_m2",
}


def _heads(names: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    return {
        "deformation": tuple(n for n in names if n in _GEOMETRY),
        "leakage": tuple(n for n in names if n not in _GEOMETRY),
    }


#: Per variant, the features each head reads (ours; chosen by 5-fold cross-validation on the
#: train split only). The seed's variants feed all features to both outputs.
HEAD_FEATURES: dict[str, dict[str, tuple[str, ...]]] = {
    name: _heads(names)
    for name, names in {"anomap": FEATURE_SETS["anomap"], **ANOMAP_VARIANTS}.items()
}


class CaptureConfig(StageModel):
    """How a stop-and-capture recording becomes captures (STF-Inspector Sec. 2.1-2.2)."""

    capture_gap_s: Annotated[float, Field(gt=0)] = 1.0
    """Images further apart than this belong to different stops. The hub captures its sensors
    one after another ("sensors operate sequentially", Sec. 2.1; 0.2 s apart in the simulator)
    and dwells at each angle (60 s in the seed, 2 s in the simulator)."""
    load_rgb: bool = False
    """Decode the 1920 x 1080 colour images. Only a colour segmenter (SAM3 in the seed) needs
    them; the geometric segmenter and imported masks work on the depth frame (ours: decoding
    eight colour frames costs more than all the features)."""
    env_window_s: Annotated[float, Field(ge=0)] = 5.0
    """Ambient readings within this of a capture's images are averaged (the DHT11 reads 1 Hz
    in whole degrees and percent, Table 1; averaging a few readings resolves finer steps)."""
    min_depth_m: Annotated[float, Field(ge=0)] = 0.25
    max_depth_m: Annotated[float, Field(gt=0)] = 6.0
    """Depth kept: the L515's range (0.25 m to 9 m; dense and accurate to 4 m, Sec. 2.1);
    beyond 6 m the few returns are too sparse to compare."""


class SegmenterConfig(StageModel):
    """Where the object masks come from (STF-Inspector Sec. 2.3.1 uses SAM3 on the colour image)."""

    source: Literal["imported", "geometric", "onnx"] = "imported"
    """``imported``: instance masks given with the captures (the simulator's truth masks, or
    a detector's through anomap.detect); ``geometric``: the built-in depth segmenter (large
    planes removed with RANSAC, the rest clustered with DBSCAN); ``onnx``: the user's model
    (``model``) on each capture's colour image, its instances carried onto the depth frame
    (the seed's SAM3 with text prompts exported to ONNX, a YOLOv8-seg, a semantic network;
    nothing is bundled or downloaded)."""
    model: Path | None = None
    """For source ``onnx``: the model's yaml (anomap.detect.onnx.OnnxModelSpec,
    docs/models-and-masks.md)."""
    min_pixels: Annotated[int, Field(ge=1)] = 50
    """Instances with fewer depth pixels in a capture are dropped from it (ours: a 25 mm bar
    left on a tile, the seed's "foreign objects", shows 50-400 pixels in a view at 2-3 m)."""
    presence_pixels: Annotated[int, Field(ge=1)] = 5
    """An imported id with at least this many pixels in any of a baseline's captures was
    there, however little of it was seen (ours: the hysteresis to ``min_pixels``, so an object
    that the test sees a little more of than a baseline is not 'new')."""
    ignore_labels: tuple[str, ...] = ("floor",)
    """Object classes never judged (imported masks with a class table): the room's floor is
    below the ceiling and only seen through the opening."""
    plane_distance_m: Annotated[float, Field(gt=0)] = 0.02
    """RANSAC plane inlier distance of the geometric segmenter (ours: ~3 sigma of L515 depth
    noise at 2-3 m)."""
    plane_min_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.08
    """A plane with fewer inliers than this share of the capture's points is not "large" and
    stays with the clusters (ours)."""
    max_planes: Annotated[int, Field(ge=0)] = 6
    """Planes removed per capture, largest first (ours)."""
    cluster_eps_m: Annotated[float, Field(gt=0)] = 0.05
    """DBSCAN radius of the geometric segmenter (ours: a few point spacings at 3 m)."""
    cluster_min_points: Annotated[int, Field(ge=1)] = 15
    """DBSCAN core-point neighbour count (ours)."""
    stride: Annotated[int, Field(ge=1)] = 2
    """Every stride-th depth pixel is segmented; the rest take their neighbour's label (ours,
    for speed)."""

    @model_validator(mode="after")
    def _model_for_onnx(self) -> SegmenterConfig:
        if self.source == "onnx" and self.model is None:
            msg = "segmenter source 'onnx' needs 'model': the path of the model's yaml"
            raise ValueError(msg)
        return self


class AssociationConfig(StageModel):
    """Global alignment and object identity across inspections (STF-Inspector Sec. 2.3.1-2.3.2)."""

    global_alignment: Literal["fpfh_ransac_icp", "icp_from_poses", "poses"] = "icp_from_poses"
    """``fpfh_ransac_icp``: the seed's FPFH + RANSAC coarse step and point-to-plane ICP
    (Sec. 2.3.2), for captures without a shared map frame; ``icp_from_poses``: the robot's
    localised poses (AMCL on a prebuilt map, Sec. 2.1) as the start of the same ICP (ours:
    the coarse step is only needed without poses); ``poses``: no registration."""
    global_voxel_m: Annotated[float, Field(gt=0)] = 0.05
    """Grid of the global clouds the alignment sees (ours: 5 cm keeps a plenum's surfaces at
    ~15k points)."""
    dbscan_eps_factor: Annotated[float, Field(gt=0)] = 2.5
    """DBSCAN outlier radius in global voxels (seed Sec. 2.3.2 names DBSCAN, no values)."""
    dbscan_min_points: Annotated[int, Field(ge=1)] = 8
    """DBSCAN core-point neighbour count."""
    icp_max_distance_m: Annotated[float, Field(gt=0)] = 0.12
    icp_fine_distance_m: Annotated[float, Field(gt=0)] = 0.05
    """Correspondence distances of the two ICP rounds of ``icp_from_poses`` (ours: the
    platform's navigation error after fine positioning is centimetres, Sec. 2.1)."""
    icp_max_points: Annotated[int, Field(ge=100)] = 12000
    """Source points used by ICP (a fixed random subset; ours, for speed)."""
    min_agreement: Annotated[float, Field(ge=0, le=1)] = 0.5
    """Share of the overlapping points that must lie on the other cloud after ICP, else the
    poses are kept (anomap.mapping.align's agreement; ours)."""
    align: AlignConfig = AlignConfig(voxel_size_m=0.08, min_agreement=0.5)
    """anomap.mapping.align settings for ``fpfh_ransac_icp``. Ours: an 8 cm coarse voxel
    suits a 8 x 7 m plenum; one inspection's captures overlap a baseline's less than two full
    maps do, so 50 % agreement is asked instead of 70 %."""
    identity: Literal["auto", "reprojection", "instance_id"] = "auto"
    """How a test object finds itself in a baseline. ``auto``: ``instance_id`` for imported
    masks, ``reprojection`` for the geometric segmenter. ``reprojection``: its points, moved by
    the global transform, are projected into the baseline's depth frames and vote for the
    baseline instance they land on (the role of AOT tracking in the seed, Sec. 2.3.1);
    ``instance_id``: the ids are the same in every inspection (one labeller, e.g. the
    simulator's truth)."""
    depth_tolerance_m: Annotated[float, Field(gt=0)] = 0.08
    """A reprojected point votes only when the baseline saw a surface within this depth of it;
    farther, the baseline saw through it, so the object was not there (a foreign object)."""
    min_object_points: Annotated[int, Field(ge=1)] = 30
    """Test objects with fewer (thinned) points are no objects of the comparison (M of Eq. 4):
    a tile seen edge-on through a gap gives a handful of returns, matched or not by chance
    (ours)."""
    min_object_pixels: Annotated[int, Field(ge=1)] = 100
    """...or fewer thermal samples (the object's pixels over its views, rims left out): a tile
    seen at a grazing angle returns little depth but is fully seen by the thermal camera."""
    min_vote_fraction: Annotated[float, Field(gt=0, le=1)] = 0.3
    """A test object whose best baseline instance gets less than this share of its visible
    points is missing in that baseline (counts in η, Eq. 4)."""
    max_vote_points: Annotated[int, Field(ge=10)] = 400
    """Points of an object used for voting (a random subset; ours, for speed)."""


class FeatureConfig(StageModel):
    """Per-object features and their aggregation (STF-Inspector Eq. 4-8, Fig. 8-9)."""

    percentile: Annotated[float, Field(gt=0, le=100)] = 90.0
    """Eq. 8: the directed distance is the 90th percentile of the nearest-neighbour distances
    ("sorts the distances from small to large and takes the value at 90%")."""
    pixel_stride: Annotated[int, Field(ge=1)] = 2
    """Every stride-th depth row and column becomes object points (ours: 4x fewer points; the
    L515's 640 x 480 at stride 2 still samples a surface at 3 m every ~13 mm, finer than the
    seed's smallest displacement of 10-20 mm, Sec. 2.2)."""
    object_voxel_m: Annotated[float, Field(gt=0)] = 0.008
    """Grid the object clouds are thinned to (ours: about the L515 depth pixel at 3 m, so
    near objects do not dominate the cost)."""
    normal_radius_m: Annotated[float, Field(gt=0)] = 0.05
    """Neighbourhood of the baseline normals of the point-to-plane distance (at most 8 points
    within it; ours: the 8 nearest on an 8 mm grid lie within ~2 cm, and a member's edge is
    not smoothed over more than this)."""
    max_query_points: Annotated[int, Field(ge=10)] = 1000
    """Points per object and direction whose nearest neighbour is looked up (a fixed random
    subset: the 90th percentile of 1000 samples has a standard error of ~1 % of the spread;
    ours, for speed)."""
    max_distance_m: Annotated[float, Field(gt=0)] = 0.5
    """Nearest-neighbour distances are capped here (ours): an object matched to the wrong
    baseline object (or none) counts as 'far', not as several metres."""
    min_points: Annotated[int, Field(ge=3)] = 300
    """An object with fewer thinned points in the test or the baseline cannot be judged
    geometrically (ours: the seed's sparse, distant members, Sec. 3.1, Fig. 18)."""
    max_spacing_m: Annotated[float, Field(gt=0)] = 0.01
    """Nor one whose median point spacing (test or baseline) is wider than this: two samplings
    of one surface that sparse are ~a spacing apart, as far as the seed's smallest
    displacement (10-20 mm, Sec. 2.2); distant, grazing or dark surfaces (Sec. 3.1). Ours."""
    min_density_ratio: Annotated[float, Field(ge=0, le=1)] = 0.25
    """And neither can one whose test and baseline point counts differ by more than this
    ratio (the smaller over the larger): its "missing" points would read as deformation
    (Sec. 3.1, the false positive of Fig. 18). Ours."""
    ring_statistic: Literal["mean", "median"] = "median"
    """Fig. 9 takes the ring's mean; the median (ours) ignores the few pixels of a hot pipe
    that one view's ring catches and another's does not."""
    ring_width_px: Annotated[int, Field(ge=1)] = 6
    """Width of the peripheral ring around an object mask, in depth pixels (Fig. 9: "the mean
    thermal value of the object and its peripheral area"); 6 depth pixels are about 2 Lepton
    pixels (ours: the seed gives no width)."""
    edge_px: Annotated[int, Field(ge=0)] = 2
    """Depth pixels this close to another instance are left out of the object's thermal
    values: one Lepton pixel covers ~3.4 depth pixels, so the mask's rim mixes with the
    neighbour's temperature (ours)."""
    spot_percentile: Annotated[float, Field(ge=0, le=50)] = 2.0
    """The absolute counterpart of the spot contrast (Table 7's comparison): the change of the
    low percentile of the object's pixel temperatures (ours)."""
    spot_radius_m: Annotated[float, Field(gt=0)] = 0.02
    """Test and baseline points further apart than this are not paired for the spot contrast
    (ours)."""
    spot_inner_px: Annotated[int, Field(ge=1)] = 2
    spot_outer_px: Annotated[int, Field(ge=2)] = 20
    """Windows (half sizes, depth pixels) of the local departure: a 9 px window (~3 Lepton
    pixels, a few centimetres at 2-3 m) against a 41 px one, for the seed's "small droplets
    covered a specific section" (Sec. 2.2; ours)."""
    min_thermal_points: Annotated[int, Field(ge=1)] = 30
    """Fewest thermal samples for an object's thermal features (ours)."""
    netd_c: Annotated[float, Field(gt=0)] = 0.05
    """Thermal sensitivity of the Lepton 3.5 (< 50 mK NETD, data sheet; seed Table 1)."""
    netd_factor: Annotated[float, Field(gt=0)] = 3.0
    """A thermal contrast below this many NETD is indistinguishable from noise (ours)."""
    view_change: bool = True
    """Compute the per-view change maps (anomap.change.reproject; ours): each test capture
    against the nearest-pose capture of each baseline, reprojected through the baseline's
    depth and differenced per pixel, for small foreign objects, a member's end moved along its
    axis and wet patches a few centimetres across (the seed's misses, Sec. 3.1)."""
    view_stride: Annotated[int, Field(ge=1)] = 2
    """Depth pixels per view-map pixel (ours: 320 x 240 maps, ~13 mm at 3 m)."""
    view_depth_tolerance_m: Annotated[float, Field(gt=0)] = 0.03
    view_depth_tolerance_rel: Annotated[float, Field(ge=0)] = 0.01
    """A view pixel is nearer / farther when its depth differs from every baseline's by more
    than tolerance + rel x depth (ours: ~3 sigma of the L515's depth noise plus a pixel's
    reprojection error at occlusion edges)."""
    view_patch_m: Annotated[float, Field(gt=0)] = 0.03
    """Side of the thermal patches of the per-view maps, on the surface (ours: the seed's
    partial wetting, "small droplets covered a specific section", Sec. 2.2; 10-20 cm across
    in the simulator, of which a beam flange seen at a grazing angle shows a strip a few
    centimetres wide)."""
    view_patch_min_pixels: Annotated[int, Field(ge=1)] = 3
    """Fewest view pixels of a patch (ours: a 3 cm patch at 3 m holds ~5 on a facing
    surface, but only 2-3 of one view row on a ceiling tile seen 80 degrees off its normal,
    where a wet patch 18 cm across shows as a single cold row; 4 lost those)."""
    view_pixel_clip_c: Annotated[float, Field(gt=0)] = 3.0
    """Each pixel's relative change is clipped to this before the patch mean (ours: a pixel
    whose thermal sample lies on a neighbouring hot or chilled member, by parallax, moves its
    patch by at most this over ``view_patch_min_pixels``; a wet patch is smooth)."""
    view_shift_px: Annotated[int, Field(ge=0)] = 2
    """A test pixel is compared with the coldest baseline value within this many view pixels
    (ours: the thermal-to-depth registration moves by a pixel or two between poses where the
    depth is borrowed or at occlusion edges; 0 compares pixel with pixel)."""
    view_edge_contrast_c: Annotated[float, Field(gt=0)] = 0.3
    """A test pixel within ``view_shift_px`` of another member this much colder than its own
    object is not compared (ours: parallax puts a few pixels of the colder member's
    temperature on it; 6 NETD of the Lepton)."""
    view_passive_range_c: Annotated[float, Field(gt=0)] = 4.0
    """View pixels whose baseline temperature is further than this from the view's median are
    hot (or chilled) equipment and not the reference of the relative thermal change (ours)."""
    min_leak_cooling_fraction: Annotated[float, Field(gt=0, le=1)] = 0.1
    """The least share of the wet-bulb depression a wet surface is expected to cool by (ours;
    evaporative cooling, Stull 2011): when that is below ``netd_factor`` NETD the air is too
    humid for a leak to show thermally and a 'normal' leakage verdict becomes 'undecidable'
    (the seed's isothermal-leak failure, Sec. 3.1, Fig. 19-20)."""


class ClassifierConfig(StageModel):
    """The MLP (STF-Inspector Sec. 2.3.1, Fig. 10, Sec. 3): two hidden layers of 32 ReLU units,
    two sigmoid outputs (deformation, leakage), BCE loss, Adam lr 0.001, full batch, 400
    epochs, no early stopping. Ours: one scikit-learn MLPClassifier per output (a logistic
    output is the seed's sigmoid + BCE) behind a quantile transform and a StandardScaler (the
    seed does not say how it scaled metres against degrees; see anomap.change.model)."""

    hidden_layer_sizes: tuple[int, ...] = (32, 32)
    """Sec. 2.3.1: "two fully connected layers, each with 32 neurons and ReLU"."""
    learning_rate: Annotated[float, Field(gt=0)] = 1e-3
    """Sec. 3: "Adam optimizer with a fixed learning rate of 0.001"."""
    epochs: Annotated[int, Field(ge=1)] = 400
    """Sec. 3: "full-batch gradient descent for 400 epochs. No early stopping"."""
    alpha: Annotated[float, Field(ge=0)] = 1e-4
    """L2 penalty (scikit-learn's default; the seed names none)."""
    score_clip: Annotated[float, Field(gt=0)] | None = 3.0
    """The quantile transform's normal scores are clipped to +- this (ours; None: not
    clipped). With 58 training samples the extreme ranks map to +-5.2 sigma and the next to
    +-2.1; unclipped, a test value beyond the training range took the class of the most
    extreme training sample (normal samples with the smallest distances of all read as
    deformed). Cross-validated on the train split: deformation F1 0.950 -> 0.961."""
    threshold: Annotated[float, Field(gt=0, lt=1)] = 0.5
    """Probability above which a fault is declared."""
    feature_set: FeatureSet = "anomap"
    """Which features the model reads (see FEATURE_SETS); ``stf`` is the seed's exact input."""
    seed: int = 0
    """Random state of the weight initialisation."""


class ChangeConfig(StageModel):
    """Every setting of ``anomap change``."""

    capture: CaptureConfig = CaptureConfig()
    segmenter: SegmenterConfig = SegmenterConfig()
    association: AssociationConfig = AssociationConfig()
    features: FeatureConfig = FeatureConfig()
    classifier: ClassifierConfig = ClassifierConfig()

    @property
    def capture_settings(self) -> CaptureConfig:
        """The capture settings loading needs: an ONNX segmenter reads the colour images."""
        if self.segmenter.source == "onnx" and not self.capture.load_rgb:
            return self.capture.model_copy(update={"load_rgb": True})
        return self.capture

    @property
    def shared_ids(self) -> bool:
        """Instance ids name the same object in every inspection (one labeller, e.g. the
        simulator's truth masks): identity by id, and an id no baseline holds is new."""
        ac = self.association
        return ac.identity == "instance_id" or (
            ac.identity == "auto" and self.segmenter.source == "imported"
        )
