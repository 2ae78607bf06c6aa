"""Alignment between two inspections: ``T_target_source`` from two point clouds of one site.

The global alignment of STF-Inspector's plenum change detection (Sec. 2.3.2): "DBSCAN filters
outliers by clustering dense regions", "global point clouds (test vs. normal data) are registered
using FPFH features with RANSAC for coarse alignment, followed by ICP with Point-to-Plane metric
for refined transformation". The seed names the methods but gives no parameter values; the
defaults below are Open3D's registration-tutorial values expressed in voxel sizes (each field says
which). Ours, so that up to 30% of the scene may change between inspections: ICP runs
coarse-to-fine over three voxel grids with a shrinking (trimmed) correspondence distance and
weights residuals with a robust kernel (Tukey by default), so that moved, removed or added objects
stop pulling on the transform once they are further than a few voxels away; and the result is
trusted only when, where both clouds are, most points lie on the other cloud's surface
(``agreement``), which fitness alone cannot tell from two different sites laid plane on plane.

Kernels are pure functions of arrays; :func:`align_clouds` is the orchestration. Every step uses
Open3D's implementation (``cluster_dbscan``, ``voxel_down_sample``, ``compute_fpfh_feature``,
``registration_ransac_based_on_feature_matching``, ``registration_icp``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from anomap.core.pointcloud import PointCloud
from anomap.core.transforms import rotation_angle_deg
from anomap.errors import AlignmentError, InputError

if TYPE_CHECKING:
    import open3d

FloatArray = NDArray[np.float64]

RobustKernel = Literal["tukey", "huber", "cauchy", "l2"]
CoarseMethod = Literal["fpfh_ransac", "none"]

#: Fewest points a cloud must keep (after outlier removal) for FPFH + RANSAC to mean anything.
MIN_POINTS = 30


class AlignConfig(BaseModel):
    """Settings of :func:`align_clouds`. Lengths are in metres or in multiples of the voxel size.

    STF-Inspector (Sec. 2.3.2) fixes the pipeline (DBSCAN -> FPFH + RANSAC -> point-to-plane ICP)
    but no values; where a default comes from Open3D's global-registration tutorial it says so.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    voxel_size_m: Annotated[float, Field(gt=0)] | None = None
    """Voxel of the coarse step (FPFH + RANSAC). ``None``: the larger bounding-box diagonal of the
    two clouds divided by ``voxel_divisor``, enlarged to keep at most ``coarse_max_points`` and
    at least ``voxel_spacing_factor`` point spacings."""
    voxel_divisor: Annotated[float, Field(gt=1)] = 100.0
    """Bounding-box diagonal / coarse voxel when ``voxel_size_m`` is None (a 6 m room: 6 cm)."""
    voxel_spacing_factor: Annotated[float, Field(gt=0)] = 6.0
    """When ``voxel_size_m`` is None the coarse voxel is also at least this many point spacings
    (median nearest-neighbour distance): with fewer points per voxel the voxel centroids, and
    so normals and FPFH, are too noisy (a room sampled at 300 pt/m^2 failed with 4, not 6)."""
    coarse_max_points: Annotated[int, Field(ge=MIN_POINTS)] = 5000
    """When ``voxel_size_m`` is None the voxel also grows until the coarse grid keeps about this
    many points: FPFH + RANSAC cost grows with them, accuracy comes from the fine ICP grids."""

    outlier_removal: Literal["dbscan", "none"] = "dbscan"
    """STF-Inspector, Sec. 2.3.2: DBSCAN drops the sensor noise before registration."""
    dbscan_eps_factor: Annotated[float, Field(gt=0)] = 3.0
    """DBSCAN radius in point spacings of the finest ICP grid (a surface sampled at spacing s has
    ~28 neighbours within 3 s, a stray return almost none)."""
    dbscan_min_points: Annotated[int, Field(ge=1)] = 10
    """DBSCAN core-point neighbour count."""
    dbscan_min_cluster_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.001
    """Clusters smaller than this fraction of the cloud are dropped with the noise (isolated
    fragments: dust, reflections, people walking through)."""

    normal_radius_factor: Annotated[float, Field(gt=0)] = 2.0
    """Normal-estimation radius in voxels of the grid at hand (Open3D tutorial: 2 voxels)."""
    normal_max_nn: Annotated[int, Field(ge=3)] = 30
    """Most neighbours per normal (Open3D tutorial: 30)."""
    fpfh_radius_factor: Annotated[float, Field(gt=0)] = 5.0
    """FPFH radius in coarse voxels (Open3D tutorial: 5 voxels)."""
    fpfh_max_nn: Annotated[int, Field(ge=3)] = 100
    """Most neighbours per FPFH descriptor (Open3D tutorial: 100)."""

    coarse: CoarseMethod = "fpfh_ransac"
    """``fpfh_ransac`` (STF-Inspector); ``none`` starts ICP at the initial guess (identity if none
    is given): the naive method, for benchmarks and for callers who already have a good guess."""
    ransac_distance_factor: Annotated[float, Field(gt=0)] = 1.5
    """RANSAC inlier distance in coarse voxels (Open3D tutorial: 1.5 voxels)."""
    ransac_n: Annotated[int, Field(ge=3)] = 3
    """Correspondences per RANSAC hypothesis (Open3D tutorial: 3)."""
    ransac_max_iterations: Annotated[int, Field(ge=1)] = 100_000
    """RANSAC iteration cap (Open3D tutorial: 100000)."""
    ransac_confidence: Annotated[float, Field(gt=0, lt=1)] = 0.999
    """RANSAC stops early at this confidence (Open3D tutorial: 0.999)."""
    ransac_edge_length: Annotated[float, Field(gt=0, lt=1)] = 0.9
    """Edge-length similarity pruning of hypotheses (Open3D tutorial: 0.9)."""
    ransac_mutual_filter: bool = True
    """Keep only mutual nearest-neighbour feature matches."""

    icp_voxel_factors: tuple[float, ...] = (1.0, 0.5, 0.25)
    """ICP grids, coarse to fine, in coarse voxels (ours: multi-scale ICP; the last one is where
    fitness and RMSE are measured)."""
    icp_distance_factor: Annotated[float, Field(gt=0)] = 2.0
    """Largest correspondence distance of each ICP level, in that level's voxels: the trimming
    that shrinks with the grid so that changed parts drop out (ours)."""
    icp_max_iterations: tuple[int, ...] = (50, 30, 14)
    """ICP iteration cap per level, coarse to fine (Open3D's multi-scale ICP tutorial:
    50, 30, 14); a level also stops when fitness and RMSE change by less than 1e-6."""
    icp_kernel: RobustKernel = "tukey"
    """Robust loss on point-to-plane residuals (ours; ``l2`` is plain least squares)."""
    icp_kernel_factor: Annotated[float, Field(gt=0)] = 1.0
    """Kernel scale ``k`` in voxels of the level: Tukey gives zero weight beyond ``k``."""

    overlap_radius_factor: Annotated[float, Field(gt=0)] = 2.0
    """Points within this many coarse voxels of the other cloud count as lying in the region
    both inspections cover (ours: the denominator of ``agreement``)."""
    min_agreement: Annotated[float, Field(ge=0, le=1)] = 0.7
    """Of the points in the region both clouds cover, the share that must lie on the other
    cloud's surface (within the final ICP distance), in both directions. Measured (see
    docs/alignment.md): 0.81-0.93 for real and synthetic pairs of one site with up to 33% of
    it changed, 0.26-0.54 for clouds of different sites that ICP laid plane on plane."""
    min_overlap: Annotated[float, Field(ge=0, le=1)] = 0.2
    """The larger of the two fitnesses (the smaller cloud's share on the other) must reach this."""
    min_correspondences: Annotated[int, Field(ge=0)] = 100
    """Fewest inlier correspondences on the finest grid for the result to be trusted."""
    seed: int = 0
    """Random seed of RANSAC (Open3D's global generator)."""

    @model_validator(mode="after")
    def _levels_match(self) -> AlignConfig:
        if not self.icp_voxel_factors or any(f <= 0 for f in self.icp_voxel_factors):
            msg = f"icp_voxel_factors must be positive numbers, got {self.icp_voxel_factors}"
            raise ValueError(msg)
        if len(self.icp_max_iterations) != len(self.icp_voxel_factors) or any(
            n < 1 for n in self.icp_max_iterations
        ):
            msg = (
                f"icp_max_iterations needs one count >= 1 per ICP level "
                f"({len(self.icp_voxel_factors)} levels), got {self.icp_max_iterations}"
            )
            raise ValueError(msg)
        return self


@dataclass(frozen=True, slots=True)
class RegistrationStep:
    """One registration result: ``p_target = T_target_source @ p_source``.

    fitness: inlier correspondences / source points; inlier_rmse_m: RMS distance of the inliers.
    """

    T_target_source: FloatArray
    fitness: float
    inlier_rmse_m: float
    correspondences: int


@dataclass(frozen=True, slots=True)
class Alignment:
    """Where the source inspection lies in the target's frame, and how far to trust it.

    T_target_source: (4, 4) float64, ``p_target = T_target_source @ p_source``.
    fitness: fraction of source points (finest ICP grid, after outlier removal) with a target
        point within ``max_distance_m`` after the fine step; changed parts of the scene lower it.
    target_fitness: the same fraction of the target's points, on the moved source.
    agreement: of the points lying where both clouds are (within ``overlap_radius_m`` of the
        other cloud), the fraction within ``max_distance_m`` of it; the smaller of the two
        directions. Low when the clouds only touch plane on plane, i.e. show different places.
    inlier_rmse_m: RMS distance of the source inlier pairs.
    correspondences: number of source inlier pairs.
    coarse_fitness, coarse_inlier_rmse_m: the same for the coarse step, on the coarse grid and
        its RANSAC distance (1.0 and 0.0 when ``coarse`` is ``none``).
    information: (6, 6) float64 information matrix of the fine result (Open3D's, for pose
        graphs: rotation first, then translation).
    """

    T_target_source: FloatArray
    fitness: float
    inlier_rmse_m: float
    correspondences: int
    target_fitness: float
    agreement: float
    coarse_fitness: float
    coarse_inlier_rmse_m: float
    coarse: CoarseMethod
    voxel_size_m: float
    max_distance_m: float
    overlap_radius_m: float
    source_points: int
    target_points: int
    source_outliers: int
    target_outliers: int
    information: FloatArray

    @property
    def rotation_deg(self) -> float:
        """Rotation angle of ``T_target_source`` in degrees."""
        return float(rotation_angle_deg(self.T_target_source[:3, :3]))

    @property
    def translation_m(self) -> float:
        """Length of the translation of ``T_target_source`` in metres."""
        return float(np.linalg.norm(self.T_target_source[:3, 3]))

    def to_json(self) -> dict[str, Any]:
        return {
            "T_target_source": self.T_target_source.tolist(),
            "rotation_deg": self.rotation_deg,
            "translation_m": self.translation_m,
            "fitness": self.fitness,
            "inlier_rmse_m": self.inlier_rmse_m,
            "correspondences": self.correspondences,
            "target_fitness": self.target_fitness,
            "agreement": self.agreement,
            "coarse": self.coarse,
            "coarse_fitness": self.coarse_fitness,
            "coarse_inlier_rmse_m": self.coarse_inlier_rmse_m,
            "voxel_size_m": self.voxel_size_m,
            "max_distance_m": self.max_distance_m,
            "overlap_radius_m": self.overlap_radius_m,
            "source_points": self.source_points,
            "target_points": self.target_points,
            "source_outliers": self.source_outliers,
            "target_outliers": self.target_outliers,
            "information": self.information.tolist(),
        }


# --- kernels -------------------------------------------------------------------------------------


def _o3d_cloud(points: FloatArray, normals: FloatArray | None = None) -> open3d.geometry.PointCloud:
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points)))
    if normals is not None:
        cloud.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals))
    return cloud


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Open3D logs warnings to the console (e.g. a mutual filter that keeps too few matches);
    library code does not print, so they are silenced while it runs."""
    import open3d as o3d

    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        yield


def point_spacing(points: FloatArray, *, sample: int = 2000, seed: int = 0) -> float:
    """Median distance from a point to its nearest neighbour (on a random sample of the points).

    points: (N, 3) float64, N >= 2. Returns metres.
    """
    from scipy.spatial import cKDTree

    if points.shape[0] < 2:
        return 0.0
    rng = np.random.default_rng(seed)
    idx = rng.choice(points.shape[0], size=min(sample, points.shape[0]), replace=False)
    dist, _ = cKDTree(points).query(points[idx], k=2)
    return float(np.median(dist[:, 1]))


def default_voxel_size(
    *clouds: FloatArray,
    divisor: float = 100.0,
    max_points: int = 5000,
    min_spacing_factor: float = 6.0,
) -> float:
    """The coarse voxel for clouds of this size: the largest bounding-box diagonal / ``divisor``,
    enlarged until each cloud's coarse grid holds at most about ``max_points`` points.

    clouds: (N, 3) float64 each. The surface area is estimated from the voxels occupied at half
    the diagonal-based size (or at twice the point spacing if that is larger); a surface of
    area A on a grid of voxel v keeps about A / v^2 points. Never less than
    ``min_spacing_factor`` times the largest point spacing (median nearest-neighbour distance).
    """
    diagonal = max(float(np.linalg.norm(np.ptp(c, axis=0))) for c in clouds)
    spacing = max(point_spacing(c) for c in clouds)
    voxel = diagonal / divisor
    probe = max(voxel / 2, 2 * spacing)
    for c in clouds:
        occupied = voxel_downsample(c, voxel_m=probe).shape[0]
        voxel = max(voxel, probe * float(np.sqrt(occupied / max_points)))
    return max(voxel, min_spacing_factor * spacing)


def voxel_downsample(points: FloatArray, *, voxel_m: float) -> FloatArray:
    """One point (the centroid) per occupied voxel: (N, 3) -> (M, 3) float64, M <= N."""
    out: FloatArray = np.asarray(_o3d_cloud(points).voxel_down_sample(voxel_m).points)
    return out


def dbscan_inliers(
    points: FloatArray, *, eps_m: float, min_points: int, min_cluster_fraction: float = 0.0
) -> NDArray[np.bool_]:
    """Points in dense clusters (STF-Inspector, Sec. 2.3.2: DBSCAN "filters outliers by clustering
    dense regions"): (N, 3) -> (N,) bool, False for noise and for clusters smaller than
    ``min_cluster_fraction * N`` points."""
    if points.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    labels = np.asarray(
        _o3d_cloud(points).cluster_dbscan(eps=eps_m, min_points=min_points, print_progress=False)
    )
    keep = labels >= 0
    if keep.any() and min_cluster_fraction > 0:
        sizes = np.bincount(labels[keep])
        big = sizes >= min_cluster_fraction * points.shape[0]
        keep &= big[np.maximum(labels, 0)]
    return np.asarray(keep)


def estimate_normals(points: FloatArray, *, radius_m: float, max_nn: int) -> FloatArray:
    """Unit normals from the covariance of the neighbours within ``radius_m`` (at most
    ``max_nn``): (N, 3) -> (N, 3) float64, oriented towards the centroid of the cloud, which
    moves with the cloud and so orients two inspections of one room alike."""
    import open3d as o3d

    cloud = _o3d_cloud(points)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn))
    normals = np.asarray(cloud.normals)
    towards = points.mean(axis=0) - points
    flip = np.einsum("ij,ij->i", normals, towards) < 0
    normals[flip] *= -1.0
    out: FloatArray = normals
    return out


def fpfh_features(
    points: FloatArray, normals: FloatArray, *, radius_m: float, max_nn: int
) -> NDArray[np.float64]:
    """Fast Point Feature Histograms (Rusu et al. 2009): (N, 3) + normals -> (N, 33) float64."""
    import open3d as o3d

    # the stubs of open3d 0.20 make ``indices`` required; it defaults to all points
    compute: Any = o3d.pipelines.registration.compute_fpfh_feature
    feature = compute(
        _o3d_cloud(points, normals),
        o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn),
    )
    out: NDArray[np.float64] = np.asarray(feature.data).T.copy()
    return out


def ransac_feature_registration(
    source_points: FloatArray,
    source_features: NDArray[np.float64],
    target_points: FloatArray,
    target_features: NDArray[np.float64],
    *,
    distance_m: float,
    ransac_n: int = 3,
    max_iterations: int = 100_000,
    confidence: float = 0.999,
    edge_length: float = 0.9,
    mutual_filter: bool = True,
    seed: int = 0,
) -> RegistrationStep:
    """Coarse, global registration: RANSAC over FPFH feature matches (STF-Inspector, Sec. 2.3.2).

    source_points (N, 3) with features (N, 33); target_points (M, 3) with (M, 33).
    distance_m: inlier distance of a hypothesis; hypotheses whose matched edges differ in length
    by more than ``1 - edge_length`` are pruned before they are scored.
    """
    import open3d as o3d

    reg = o3d.pipelines.registration

    def feature(data: NDArray[np.float64]) -> Any:
        f = reg.Feature()
        f.data = np.ascontiguousarray(data.T)
        return f

    o3d.utility.random.seed(seed)
    with _quiet():
        result = reg.registration_ransac_based_on_feature_matching(
            _o3d_cloud(source_points),
            _o3d_cloud(target_points),
            feature(source_features),
            feature(target_features),
            mutual_filter,
            distance_m,
            reg.TransformationEstimationPointToPoint(False),
            ransac_n,
            [
                reg.CorrespondenceCheckerBasedOnEdgeLength(edge_length),
                reg.CorrespondenceCheckerBasedOnDistance(distance_m),
            ],
            reg.RANSACConvergenceCriteria(max_iterations, confidence),
        )
    return RegistrationStep(
        np.array(result.transformation, dtype=np.float64),
        float(result.fitness),
        float(result.inlier_rmse),
        len(result.correspondence_set),
    )


def _robust_kernel(kernel: RobustKernel, k: float) -> Any:
    import open3d as o3d

    reg = o3d.pipelines.registration
    if kernel == "tukey":
        return reg.TukeyLoss(k=k)
    if kernel == "huber":
        return reg.HuberLoss(k=k)
    if kernel == "cauchy":
        return reg.CauchyLoss(k=k)
    return reg.L2Loss()


def icp_point_to_plane(
    source_points: FloatArray,
    target_points: FloatArray,
    target_normals: FloatArray,
    *,
    T_target_source_init: FloatArray,
    max_distance_m: float,
    max_iterations: int = 30,
    kernel: RobustKernel = "tukey",
    kernel_k_m: float = 0.05,
) -> RegistrationStep:
    """Point-to-plane ICP (Chen & Medioni 1992) with a robust kernel, from an initial guess.

    source_points (N, 3); target_points (M, 3) with unit normals (M, 3). Pairs further apart
    than ``max_distance_m`` are not used (trimming); the kernel down-weights the rest by their
    point-to-plane residual (Tukey: zero weight beyond ``kernel_k_m``).
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    with _quiet():
        result = reg.registration_icp(
            _o3d_cloud(source_points),
            _o3d_cloud(target_points, target_normals),
            max_distance_m,
            np.asarray(T_target_source_init, dtype=np.float64),
            reg.TransformationEstimationPointToPlane(_robust_kernel(kernel, kernel_k_m)),
            reg.ICPConvergenceCriteria(
                relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=max_iterations
            ),
        )
    return RegistrationStep(
        np.array(result.transformation, dtype=np.float64),
        float(result.fitness),
        float(result.inlier_rmse),
        len(result.correspondence_set),
    )


@dataclass(frozen=True, slots=True)
class Overlap:
    """How two clouds lie on each other under a transform (see :func:`overlap_metrics`)."""

    source_fitness: float
    target_fitness: float
    agreement: float
    inlier_rmse_m: float
    correspondences: int


def overlap_metrics(
    source_points: FloatArray,
    target_points: FloatArray,
    T_target_source: FloatArray,
    *,
    max_distance_m: float,
    overlap_radius_m: float,
) -> Overlap:
    """How well source (N, 3) lies on target (M, 3) once moved by ``T_target_source`` (4, 4).

    source_fitness: share of source points with a target point within ``max_distance_m`` (as
    Open3D's fitness); target_fitness: the same the other way round. agreement: the same shares
    counted only over the points within ``overlap_radius_m`` of the other cloud (where both
    clouds are), the smaller of the two directions. inlier_rmse_m, correspondences: of the
    source inliers. Nearest neighbours by scipy's k-d tree.
    """
    from scipy.spatial import cKDTree

    T = np.asarray(T_target_source, dtype=np.float64)
    moved = source_points @ T[:3, :3].T + T[:3, 3]
    d_src, _ = cKDTree(target_points).query(moved, distance_upper_bound=overlap_radius_m)
    d_tgt, _ = cKDTree(moved).query(target_points, distance_upper_bound=overlap_radius_m)
    src_in, tgt_in = d_src <= max_distance_m, d_tgt <= max_distance_m
    shares = [
        float(inlier.sum() / max(int(np.isfinite(d).sum()), 1))
        for inlier, d in ((src_in, d_src), (tgt_in, d_tgt))
    ]
    n_in = int(src_in.sum())
    return Overlap(
        source_fitness=n_in / max(source_points.shape[0], 1),
        target_fitness=float(tgt_in.sum()) / max(target_points.shape[0], 1),
        agreement=min(shares),
        inlier_rmse_m=float(np.sqrt(np.mean(d_src[src_in] ** 2))) if n_in else 0.0,
        correspondences=n_in,
    )


def information_matrix(
    source_points: FloatArray,
    target_points: FloatArray,
    T_target_source: FloatArray,
    *,
    max_distance_m: float,
) -> FloatArray:
    """Open3D's (6, 6) information matrix of an alignment (rotation, then translation)."""
    import open3d as o3d

    info = o3d.pipelines.registration.get_information_matrix_from_point_clouds(
        _o3d_cloud(source_points),
        _o3d_cloud(target_points),
        max_distance_m,
        np.asarray(T_target_source, dtype=np.float64),
    )
    out: FloatArray = np.array(info, dtype=np.float64)
    return out


# --- orchestration -------------------------------------------------------------------------------


def _finite_points(cloud: PointCloud, name: str) -> FloatArray:
    points = cloud.finite().positions
    if points.shape[0] < MIN_POINTS:
        msg = (
            f"the {name} cloud has {points.shape[0]} finite points; alignment needs at least "
            f"{MIN_POINTS}: check the file holds a map, not an empty or all-NaN cloud"
        )
        raise InputError(msg)
    return points


def _clean(
    points: FloatArray, voxel_m: float, config: AlignConfig, name: str
) -> tuple[FloatArray, int]:
    """Thin to the finest ICP grid, then drop DBSCAN noise. Returns the points and how many were
    dropped as noise. DBSCAN runs on the thinned grid rather than the raw points: the same noise
    is isolated either way, at a fraction of the cost on dense maps."""
    thin = voxel_downsample(points, voxel_m=voxel_m)
    if thin.shape[0] < MIN_POINTS:
        # the grid is coarser than the cloud: a larger voxel can only make it worse
        span = float(np.max(np.ptp(points, axis=0)))
        msg = (
            f"voxel {voxel_m:.3g} m thins the {name} cloud (spanning {span:.3g} m) to "
            f"{thin.shape[0]} points, fewer than the {MIN_POINTS} alignment needs; give a "
            "smaller --voxel"
        )
        raise AlignmentError(msg)
    if config.outlier_removal == "none":
        return thin, 0
    eps = config.dbscan_eps_factor * max(voxel_m, point_spacing(thin))
    keep = dbscan_inliers(
        thin,
        eps_m=eps,
        min_points=config.dbscan_min_points,
        min_cluster_fraction=config.dbscan_min_cluster_fraction,
    )
    if int(keep.sum()) < MIN_POINTS:
        msg = (
            f"DBSCAN outlier removal left {int(keep.sum())} of {thin.shape[0]} points of the "
            f"{name} cloud (eps {eps:.3g} m); the cloud is too sparse for voxel "
            f"{voxel_m:.3g} m: give a larger --voxel, or set outlier_removal: none"
        )
        raise AlignmentError(msg)
    return thin[keep], int((~keep).sum())


def _with_normals(points: FloatArray, voxel_m: float, config: AlignConfig) -> FloatArray:
    return estimate_normals(
        points, radius_m=config.normal_radius_factor * voxel_m, max_nn=config.normal_max_nn
    )


def align_clouds(
    source: PointCloud,
    target: PointCloud,
    *,
    config: AlignConfig = AlignConfig(),
    T_target_source_init: FloatArray | None = None,
) -> Alignment:
    """Align inspection ``source`` to inspection ``target`` (STF-Inspector, Sec. 2.3.2).

    source, target: clouds of one site, positions (N, 3) float64 in their own map frames; only
    the finite positions are used and neither cloud is modified.
    T_target_source_init: (4, 4) initial guess; with it the coarse step is skipped.
    Returns an :class:`Alignment` with ``p_target = T_target_source @ p_source``. Raises
    AlignmentError when the result cannot be trusted (overlap below ``config.min_overlap``,
    agreement below ``config.min_agreement`` or fewer than ``config.min_correspondences``
    inliers: the clouds do not show the same place, or overlap too little), InputError when a
    cloud has (almost) no finite points.
    """
    src = _finite_points(source, "source")
    tgt = _finite_points(target, "target")
    # 1. scale: the coarse voxel from the size of the clouds, unless given
    voxel = config.voxel_size_m or default_voxel_size(
        src,
        tgt,
        divisor=config.voxel_divisor,
        max_points=config.coarse_max_points,
        min_spacing_factor=config.voxel_spacing_factor,
    )
    levels = [voxel * f for f in config.icp_voxel_factors]
    finest = min(levels)
    # 2. outlier removal: DBSCAN on the finest grid drops noise and stray fragments
    src_fine, src_out = _clean(src, finest, config, "source")
    tgt_fine, tgt_out = _clean(tgt, finest, config, "target")
    # 3. coarse: FPFH features + RANSAC on the coarse grid
    if T_target_source_init is not None:
        T = np.asarray(T_target_source_init, dtype=np.float64).copy()
        coarse = RegistrationStep(T, 1.0, 0.0, 0)
        coarse_method: CoarseMethod = "none"
    elif config.coarse == "fpfh_ransac":
        coarse = _coarse(src_fine, tgt_fine, voxel, config)
        coarse_method = "fpfh_ransac"
    else:
        coarse = RegistrationStep(np.eye(4), 1.0, 0.0, 0)
        coarse_method = "none"
    # 4. fine: point-to-plane ICP, coarse to fine grids, trimmed distance and robust kernel
    T = coarse.T_target_source
    for level, iterations in zip(levels, config.icp_max_iterations, strict=True):
        src_l = src_fine if level == finest else voxel_downsample(src_fine, voxel_m=level)
        tgt_l = tgt_fine if level == finest else voxel_downsample(tgt_fine, voxel_m=level)
        T = icp_point_to_plane(
            src_l,
            tgt_l,
            _with_normals(tgt_l, level, config),
            T_target_source_init=T,
            max_distance_m=config.icp_distance_factor * level,
            max_iterations=iterations,
            kernel=config.icp_kernel,
            kernel_k_m=config.icp_kernel_factor * level,
        ).T_target_source
    # 5. trust: overlap and agreement on the finest grid at the final correspondence distance
    max_distance = config.icp_distance_factor * finest
    radius = config.overlap_radius_factor * voxel
    final = overlap_metrics(
        src_fine, tgt_fine, T, max_distance_m=max_distance, overlap_radius_m=radius
    )
    _check_trust(final, coarse if coarse_method == "fpfh_ransac" else None, max_distance, config)
    return Alignment(
        T_target_source=T,
        fitness=final.source_fitness,
        inlier_rmse_m=final.inlier_rmse_m,
        correspondences=final.correspondences,
        target_fitness=final.target_fitness,
        agreement=final.agreement,
        coarse_fitness=coarse.fitness,
        coarse_inlier_rmse_m=coarse.inlier_rmse_m,
        coarse=coarse_method,
        voxel_size_m=voxel,
        max_distance_m=max_distance,
        overlap_radius_m=radius,
        source_points=int(src_fine.shape[0]),
        target_points=int(tgt_fine.shape[0]),
        source_outliers=src_out,
        target_outliers=tgt_out,
        information=information_matrix(src_fine, tgt_fine, T, max_distance_m=max_distance),
    )


def _coarse(
    src_fine: FloatArray, tgt_fine: FloatArray, voxel: float, config: AlignConfig
) -> RegistrationStep:
    src_c = voxel_downsample(src_fine, voxel_m=voxel)
    tgt_c = voxel_downsample(tgt_fine, voxel_m=voxel)
    if min(src_c.shape[0], tgt_c.shape[0]) < MIN_POINTS:
        msg = (
            f"the coarse grid (voxel {voxel:.3g} m) keeps {src_c.shape[0]} source and "
            f"{tgt_c.shape[0]} target points, too few for features; give a smaller --voxel"
        )
        raise AlignmentError(msg)
    radius = config.fpfh_radius_factor * voxel
    src_feat = fpfh_features(
        src_c, _with_normals(src_c, voxel, config), radius_m=radius, max_nn=config.fpfh_max_nn
    )
    tgt_feat = fpfh_features(
        tgt_c, _with_normals(tgt_c, voxel, config), radius_m=radius, max_nn=config.fpfh_max_nn
    )
    return ransac_feature_registration(
        src_c,
        src_feat,
        tgt_c,
        tgt_feat,
        distance_m=config.ransac_distance_factor * voxel,
        ransac_n=config.ransac_n,
        max_iterations=config.ransac_max_iterations,
        confidence=config.ransac_confidence,
        edge_length=config.ransac_edge_length,
        mutual_filter=config.ransac_mutual_filter,
        seed=config.seed,
    )


def _check_trust(
    final: Overlap, coarse: RegistrationStep | None, max_distance: float, config: AlignConfig
) -> None:
    overlap = max(final.source_fitness, final.target_fitness)
    problems = []
    if overlap < config.min_overlap:
        problems.append(f"they overlap by only {overlap:.0%} (need {config.min_overlap:.0%})")
    if final.agreement < config.min_agreement:
        problems.append(
            f"where they overlap only {final.agreement:.0%} of the points lie within "
            f"{max_distance:.3g} m of the other cloud (need {config.min_agreement:.0%})"
        )
    if final.correspondences < config.min_correspondences:
        problems.append(
            f"only {final.correspondences} point pairs match (need {config.min_correspondences})"
        )
    if not problems:
        return
    if coarse is not None:
        problems.append(f"the coarse step matched {coarse.fitness:.0%}")
    msg = (
        f"the clouds do not align trustworthily: {'; '.join(problems)}; check that both maps "
        "show the same site with enough overlap, or try another --voxel"
    )
    raise AlignmentError(msg)


def alignment_error(T_estimated: FloatArray, T_true: FloatArray) -> tuple[float, float]:
    """Translation (m) and rotation (deg) of ``T_true^-1 @ T_estimated``: how far an estimated
    transform is from the true one (both (4, 4), same ``T_to_from``)."""
    E = np.linalg.inv(np.asarray(T_true, dtype=np.float64)) @ np.asarray(T_estimated)
    return float(np.linalg.norm(E[:3, 3])), float(rotation_angle_deg(E[:3, :3]))
