"""Settings of the mapping stage (``anomap map``): one model per step, in :class:`MapJobConfig`.

Defaults come from the references or from the site's scale; each field's docstring says which.
``None`` means "derive it from the data": :func:`anomap.jobs.map.run_mapping` fills it in
after the first scan and writes the result to ``config.resolved.yaml``, so a rerun with that
file is the same run.

References: Charron et al. (SLAM-centric inspection, Sec. 3.1: online odometry, offline refinement
with loop closures by Euclidean distance and Scan Context, high-rate refined trajectory, map
generated from it), TA-Mapping (Sec. 4.2: floor/ceiling filtering by z, scans aligned from the
IMU quaternion, then ICP), KISS-ICP (Vizzo et al. 2023), Scan Context (Kim & Kim 2018).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from anomap.config.base import StageModel
from anomap.mapping.quality import QualityConfig

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]

PoseSource = Literal["auto", "lidar", "rgbd", "recording"]
ImuRotationMode = Literal["auto", "orientation", "gyro", "none"]


class LidarOdometryConfig(StageModel):
    """LiDAR odometry with KISS-ICP's engine (its deskewing, voxel map, adaptive threshold and
    robust point-to-point ICP), set up for the site's scale and fed an IMU rotation prior."""

    voxel_size_m: PositiveFloat | None = None
    """KISS-ICP local-map voxel. None: the site's scale, the 95th percentile range of the first
    scan / ``voxel_range_divisor``, clipped to [0.1, 1.0] m. KISS-ICP's own rule (max_range /
    100) gives 1 m for a 100 m sensor, which lets scans slide along the walls of a small room."""
    voxel_range_divisor: PositiveFloat = 35.0
    """Range / voxel when ``voxel_size_m`` is None: 0.19 m in the 10 x 7 m sample room (6.7 m
    p95 range), 0.24 m in the simulated machine room, KISS-ICP's 1 m from 35 m on. Measured
    (docs/mapping.md): 0.15-0.2 m voxels drift least indoors; above 0.3 m scans slide."""
    max_range_m: PositiveFloat | None = None
    """Farther returns are dropped and the local map keeps this radius. None: 1.5 x the 99th
    percentile range of the first scan. KISS-ICP's adaptive threshold grows with it (a rotation
    error is weighed at this lever arm), so a nominal 100 m would inflate it indoors."""
    min_range_m: NonNegativeFloat = 0.3
    """Nearer returns (the robot's own body, the sensor's blind zone) are dropped."""
    max_points_per_voxel: Annotated[int, Field(ge=1)] | None = None
    """Points per local-map voxel. KISS-ICP's 20 fill each voxel with the same ring lines seen
    from a few cm apart; ICP then matches rings to rings and under-estimates motion (sample room,
    20 s: 14 cm drift with 20, 1.3 cm with 5). None: from the first sweep's beams,
    ``clip(round(80 / rings), 2, 5)``: 5 for 16 beams, 2 for 32 or more, whose rings lie
    closer (machine room, OS1-32 at 1 m/s: 6.3 cm ATE with 5, 2.5 cm with 2; VLP-16 1.5 cm
    with 5; docs/mapping.md); 5 when the sweep has no ``ring`` field."""
    initial_threshold_m: PositiveFloat | None = None
    """Correspondence threshold until the robot has moved. None: 2 voxels (KISS-ICP: 2.0 m with
    its 1 m voxels)."""
    min_motion_m: PositiveFloat = 0.1
    """Motion below which the adaptive threshold is not updated (KISS-ICP's default)."""
    accumulate_s: NonNegativeFloat | None = None
    """Register consecutive sweeps together, as one deskewed frame covering (at least 90 % of)
    this many seconds; each sweep keeps its own pose, moved back along the frame's motion. For
    non-repetitive (prism, rosette) scanners such as the Livox Mid-40/70, whose 0.1 s frame
    draws one sparse curve over the field of view: in the simulated machine room a 0.1 s
    Mid-70 frame (one beam, 70 deg cone) registered to the first one lost track at scan 1.
    None: 0.4 s (the middle of the 0.3-0.5 s that LiDAR-inertial pipelines for Livox
    scanners integrate) when the first sweep has a single ``ring`` value (one beam drawing a
    3-D sweep is a scanner of that kind), else 0 (a spinning LiDAR covers its field of view in
    every sweep)."""
    point_to_plane: bool = True
    """After KISS-ICP's point-to-point ICP, refine each sweep's pose by point-to-plane ICP (Open3D,
    Tukey kernel of KISS-ICP's adaptive threshold) against the local map. Point-to-point
    residuals on a large plane pull along it towards the stored samples of the same ring lines
    (no motion): a level LiDAR under a flat ceiling, driven straight and level, under-estimated
    the motion along the route by ~7 % (simulated soffit, docs/mapping.md). Along a direction
    that almost no matched surface faces (< 2 % of the point-to-plane Hessian's translation
    weight: the height when registering on walls only), the point-to-point translation is
    kept: point-to-plane sees nothing there."""
    deskew: bool = True
    """Correct the motion during a sweep from per-point time (KISS-ICP's constant-velocity
    deskew, with the IMU's rotation over the sweep when there is one)."""
    imu_rotation: ImuRotationMode = "auto"
    """Rotation prior for deskewing and ICP's initial guess. ``orientation``: from the IMU
    quaternion (TA-Mapping, Sec. 4.2); ``gyro``: integrated angular rate; ``auto``: the quaternion
    when the IMU sends one, else the gyro; ``none``: KISS-ICP's constant velocity."""
    gyro_bias_gain: float = Field(0.0, ge=0, le=1)
    """Online gyro-bias estimation (``gyro`` prior): after each registered sweep the bias
    estimate moves this fraction of the way to the rate that turns the IMU's rotation between
    sweeps into the registration's (an exponential mean over ~1 / gain sweeps; 0.1 is a
    sensible value). Off by default: consumer IMUs start with 0.5-5 deg/s of bias
    (ICM-20948 / BMI085 zero-rate offset), but ICP corrects the prior and the deskewing error
    (<= 0.5 deg over a sweep) did not matter: machine room, VLP-16 at 1 m/s, ~4 deg/s yaw bias:
    1.49 cm ATE without, 1.58 cm with gain 0.1 (docs/mapping.md)."""
    z_limits_m: tuple[float, float] | None = None
    """Floor/ceiling filter for registration (TA-Mapping, Sec. 4.2): keep points whose height above
    the sensor, in the gravity-levelled frame, lies in [low, high] m. Off by default: in a room
    the floor and ceiling hold z, roll and pitch."""
    max_speed_m_s: PositiveFloat = 5.0
    """A registration implying a faster motion is a lost track (Spot walks at 1.6 m/s; inspection
    drones fly slower than this)."""
    max_turn_rate_deg_s: PositiveFloat = 360.0
    """Likewise for rotation: a turn per second (a handheld rig swung round a corner reaches
    ~300 deg/s; a quadruped ~100)."""
    max_imu_disagreement_deg: PositiveFloat = 5.0
    """With an IMU: a registration whose rotation between sweeps differs from the IMU's by more
    than this is a lost track (a gyro integrates 0.1 s to ~0.01 deg)."""
    min_scan_overlap: Fraction = 0.5
    """Least fraction of a registered sweep's points in voxels earlier sweeps hit; below it the
    sweep matched the wrong place and the run stops (sweeps land 95-100% on the map in the
    simulated machine room; entering a new room through a door, still more than half)."""
    min_points: Annotated[int, Field(ge=10)] = 100
    """A scan with fewer returns after range filtering is skipped, with a warning."""
    max_time_jump_s: PositiveFloat = 1.0
    """Largest gap between registered scans that is bridged (by the IMU rotation and the constant
    velocity); a larger one stops the run: the robot may have moved anywhere in that time."""
    imu_wait_scans: Annotated[int, Field(ge=0)] = 3
    """Scans held back waiting for the IMU to cover a sweep before going on without it."""
    threads: Annotated[int, Field(ge=0)] = 0
    """KISS-ICP threads; 0: all cores."""


class RgbdOdometryConfig(StageModel):
    """RGB-D odometry (Open3D ``compute_rgbd_odometry``) for rigs with a depth camera and no
    LiDAR, such as the plenum seed's (000) RealSense L515."""

    method: Literal["hybrid", "intensity", "point_to_plane"] = "hybrid"
    """``hybrid``: Open3D's ``compute_rgbd_odometry`` with the photometric + geometric Jacobian
    (Park et al. 2017); ``intensity``: its colour term alone (Steinbruecker et al. 2011);
    ``point_to_plane``: the depth alone (tensor ``rgbd_odometry_multi_scale``), also used
    without a colour camera. With colour, only the depth frames with a colour image in sync are
    registered; the map interpolates the others."""
    depth_min_m: NonNegativeFloat = 0.25
    """L515 minimum range."""
    depth_max_m: PositiveFloat = 4.0
    """Farther depth is dropped (Open3D default; the L515's error grows past a few m)."""
    depth_diff_max_m: PositiveFloat = 0.03
    """Open3D's default depth-consistency threshold between frames (OdometryOption)."""
    iterations: tuple[int, ...] = (20, 10, 5)
    """Pyramid iterations, coarse to fine (Open3D's OdometryOption default)."""
    min_fitness: Fraction = 0.3
    """Least fraction of the depth pixels with a correspondence (``point_to_plane``, which
    reports it); below it the odometry is lost. The colour methods stop where Open3D fails."""
    voxel_size_m: PositiveFloat = 0.05
    """Keyframe submaps are made at half this voxel; keyframe distance 2.5 voxels."""
    max_sync_s: PositiveFloat = 0.02
    """Colour and depth images further apart in time are not a pair (L515 streams are
    hardware-synchronised to a few ms)."""
    max_speed_m_s: PositiveFloat = 3.0
    """A frame-to-frame result implying a faster motion is a lost track."""
    max_time_jump_s: PositiveFloat = 1.0
    """Largest gap between frames that is bridged."""
    map_stride: Annotated[int, Field(ge=1)] = 1
    """Every n-th depth frame goes into the map."""


class RecordingPosesConfig(StageModel):
    """Poses from the recording itself (``--poses recording``): an Odometry topic or ``/tf``."""

    topic: str | None = None
    """Odometry/Pose topic. None: the rig's odometry sensor, else ``/tf``."""
    parent_frame: str | None = None
    """Frame the poses are in (``map`` or ``odom``). None: the parent of the base frame in
    ``/tf``, preferring ``map`` over ``odom``."""
    max_gap_s: PositiveFloat = 0.5
    """A scan between two poses further apart than this is not mapped (tracking dropout)."""


class KeyframeConfig(StageModel):
    """Keyframes: the nodes of the pose graph, each with a submap of the scans up to the next."""

    distance_m: PositiveFloat | None = None
    """New keyframe after this much motion. None: 2.5 odometry voxels (0.5 m in a room, 2.5 m
    outdoors)."""
    angle_deg: PositiveFloat = 15.0
    """...or this much rotation."""
    submap_voxel_m: PositiveFloat | None = None
    """Voxel of the keyframe submaps used for verification. None: half the odometry voxel."""
    min_overlap: Fraction = 0.3
    """Fraction of a new keyframe's points within 3 submap voxels of the previous keyframes'
    after odometry; below it the odometry is lost (it slid or jumped) and the run stops."""


class LoopClosureConfig(StageModel):
    """Loop-closure candidates by Euclidean distance and Scan Context (Charron et al., Sec. 3.1),
    verified by registration (Open3D point-to-plane ICP) against neighbouring keyframes."""

    enabled: bool = True
    min_travel_m: PositiveFloat | None = None
    """A candidate must be this much travel behind (a revisit, not the keyframe just before).
    None: 10 keyframe distances."""
    search_radius_m: PositiveFloat | None = None
    """Distance candidates lie within this radius (plus ``drift_fraction`` of the travel
    between them). None: 4 keyframe distances."""
    drift_fraction: Fraction = 0.02
    """Odometry drift allowed per metre travelled when searching (KISS-ICP: ~1% on KITTI)."""
    max_candidates: Annotated[int, Field(ge=1)] = 3
    """Candidates verified per keyframe (Charron et al. register each revisit against several
    previous scans), nearest first."""
    scan_context: bool = True
    """Also propose candidates by Scan Context, which finds revisits despite drift."""
    scan_context_rings: Annotated[int, Field(ge=2)] = 20
    """Scan Context rings (Kim & Kim 2018: 20)."""
    scan_context_sectors: Annotated[int, Field(ge=4)] = 60
    """Scan Context sectors (Kim & Kim 2018: 60)."""
    scan_context_max_radius_m: PositiveFloat | None = None
    """Scan Context radius. None: the odometry's max range / 1.5 (Kim & Kim: 80 m outdoors)."""
    scan_context_threshold: Fraction = 0.2
    """Largest Scan Context distance of a candidate (Kim & Kim report 0.1-0.3 works)."""
    neighbours: Annotated[int, Field(ge=0)] = 2
    """Keyframes on each side of a candidate aggregated into its target submap (Charron et al.:
    "aggregate many neighbouring scans to get a dense map for comparisons")."""
    max_correspondence_m: PositiveFloat | None = None
    """ICP's final correspondence distance. None: 3 submap voxels."""
    min_fitness: Fraction = 0.6
    """Least fraction of the source with a correspondence after ICP to accept a loop."""
    max_rmse_ratio: Fraction = 0.5
    """Largest inlier RMSE, as a fraction of the correspondence distance, to accept a loop."""
    max_correction_m: PositiveFloat = 2.0
    """Largest change from the odometry's relative pose a distance candidate may bring."""
    rounds: Annotated[int, Field(ge=1, le=5)] = 2
    """Search + optimise rounds, at most: the second finds revisits the first round's drift hid,
    and runs only when the first moved a keyframe by a quarter of ``search_radius_m``."""


class PoseGraphConfig(StageModel):
    """Pose-graph optimisation with Open3D (``global_optimization``, Levenberg-Marquardt)."""

    edge_prune_threshold: Fraction = 0.25
    """Open3D's default: loop edges whose line-process weight falls below are pruned."""
    preference_loop_closure: NonNegativeFloat = 1.0
    """Weight of loop edges against odometry edges (Open3D's default for odometry from
    registration)."""
    max_iterations: Annotated[int, Field(ge=1)] = 100
    """Levenberg-Marquardt iterations."""


class MapConfig(StageModel):
    """The dense inspection map: every scan at the refined poses (Charron et al. build their map
    decoupled from SLAM, from the refined trajectory)."""

    voxel_size_m: PositiveFloat = 0.02
    """Map voxel: one point per voxel, the mean of the returns in it. Charron et al. need maps dense
    enough to measure cm-sized defects; 2 cm keeps 2500 points per m² of surface."""
    min_range_m: NonNegativeFloat = 0.5
    """Nearer returns are dropped (the robot's body)."""
    max_range_m: PositiveFloat | None = None
    """Farther returns are dropped (range noise and beam footprint grow with range). None: no
    limit beyond the odometry's."""
    crop_min_m: tuple[float, float, float] | None = None
    """Optional crop box, map frame: lower corner."""
    crop_max_m: tuple[float, float, float] | None = None
    """Optional crop box, map frame: upper corner."""
    min_scans_per_voxel: Annotated[int, Field(ge=1)] = 2
    """Voxels seen by fewer scans are dropped: a return only one sweep saw is noise at grazing
    incidence or something that moved."""
    normal_radius_factor: PositiveFloat = 3.0
    """Normal-estimation radius in map voxels."""
    normal_max_nn: Annotated[int, Field(ge=3)] = 30
    """Most neighbours per normal (Open3D's tutorial value)."""
    deskew_bin_s: PositiveFloat = 0.001
    """Points of a sweep are moved with the pose at their own time, in bins of this width
    (a VLP-16 at 0.25 m/s moves 0.25 mm per bin)."""

    @model_validator(mode="after")
    def _crop_pair(self) -> MapConfig:
        if (self.crop_min_m is None) != (self.crop_max_m is None):
            msg = "give both crop_min_m and crop_max_m, or neither"
            raise ValueError(msg)
        return self


class MapJobConfig(StageModel):
    """Everything ``anomap map`` runs with; written resolved to ``config.resolved.yaml``."""

    poses: PoseSource = "auto"
    """Where the trajectory comes from: LiDAR odometry, RGB-D odometry, or the recording's own
    poses. ``auto``: the LiDAR if the rig has one, else a depth camera, else the recording."""
    refine: bool = True
    """Offline refinement (Charron et al.): loop closures and pose-graph optimisation."""
    lidar_odometry: LidarOdometryConfig = Field(default_factory=LidarOdometryConfig)
    rgbd_odometry: RgbdOdometryConfig = Field(default_factory=RgbdOdometryConfig)
    recording_poses: RecordingPosesConfig = Field(default_factory=RecordingPosesConfig)
    keyframes: KeyframeConfig = Field(default_factory=KeyframeConfig)
    loop_closure: LoopClosureConfig = Field(default_factory=LoopClosureConfig)
    pose_graph: PoseGraphConfig = Field(default_factory=PoseGraphConfig)
    map: MapConfig = Field(default_factory=MapConfig)
    quality: QualityConfig = Field(default_factory=lambda: QualityConfig(max_points=200_000))
    """Map quality without ground truth (Charron et al., Sec. 5.5.1; mapping/quality.py), on a
    random subset of 200 000 map points: RANSAC's cost grows with the points, the distances' spread
    does not (a 10 x 7 m room holds ~700 000 points at 2 cm)."""
    rpe_delta_m: PositiveFloat = 1.0
    """With ``--truth``: the RPE's path distance (evo ``--delta 1 --delta_unit m``)."""
    max_dropped_fraction: Fraction = 0.5
    """Depth and colour frames of another size or encoding than the camera's, or with inf
    pixels, are dropped and counted (quality.json ``run.dropped_frames``); when more than this
    share of a topic's frames are, the run stops: more than half bad is a broken driver or a
    wrong rig, not a hiccup (ours)."""
