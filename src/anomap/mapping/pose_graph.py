"""Pose-graph optimisation of the keyframes, and the high-rate trajectory it refines.

Nodes are keyframe poses ``T_map_kf``; odometry edges join consecutive keyframes, loop edges the
verified revisits (``uncertain``, so Open3D's line process may prune a wrong one). Both carry the
information matrix of their point correspondences (Open3D's multiway-registration recipe), and
``global_optimization`` with Levenberg-Marquardt solves it.

Charron et al. (Sec. 3.1) then combine "the high-rate poses from online SLAM ... with the refined
low-rate poses" into "a high-rate and globally consistent trajectory": here each keyframe's
correction ``C_k = T_map_kf(refined) @ inv(T_map_kf(odometry))`` is interpolated (linear
translation, SLERP rotation) to every odometry stamp and applied to that pose.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from anomap.core.time import bracket
from anomap.core.transforms import interpolate_T, invert_T
from anomap.errors import MappingError
from anomap.mapping.config import PoseGraphConfig
from anomap.mapping.loop_closure import LoopClosure

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GraphEdge:
    """``p_target = T_target_source @ p_source``; information: (6, 6)."""

    source: int
    target: int
    T_target_source: FloatArray
    information: FloatArray
    uncertain: bool


def odometry_edges(T_world_kf: FloatArray, information: Sequence[FloatArray]) -> list[GraphEdge]:
    """Edges ``k -> k+1`` from the estimated poses ``(K, 4, 4)``, one information per edge."""
    return [
        GraphEdge(k, k + 1, invert_T(T_world_kf[k + 1]) @ T_world_kf[k], information[k], False)
        for k in range(T_world_kf.shape[0] - 1)
    ]


def loop_edges(closures: Sequence[LoopClosure]) -> list[GraphEdge]:
    """One uncertain edge ``query -> match`` per closure."""
    return [GraphEdge(c.query, c.match, c.T_match_query, c.information, True) for c in closures]


def optimize_pose_graph(
    T_world_kf: FloatArray,
    edges: Sequence[GraphEdge],
    *,
    max_correspondence_m: float,
    config: PoseGraphConfig,
) -> FloatArray:
    """Optimised node poses (K, 4, 4); node 0 stays where it is.

    max_correspondence_m: the loop verification's correspondence distance (Open3D uses it to
    scale the line process that weighs and prunes uncertain edges).
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    graph = reg.PoseGraph()
    for T in T_world_kf:
        graph.nodes.append(reg.PoseGraphNode(np.asarray(T, dtype=np.float64)))
    for e in edges:
        graph.edges.append(
            reg.PoseGraphEdge(
                e.source,
                e.target,
                np.asarray(e.T_target_source, dtype=np.float64),
                np.asarray(e.information, dtype=np.float64),
                uncertain=e.uncertain,
            )
        )
    option = reg.GlobalOptimizationOption(
        max_correspondence_distance=max_correspondence_m,
        edge_prune_threshold=config.edge_prune_threshold,
        preference_loop_closure=config.preference_loop_closure,
        reference_node=0,
    )
    criteria = reg.GlobalOptimizationConvergenceCriteria()
    criteria.max_iteration = config.max_iterations
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(), criteria, option)
    out = np.stack([np.asarray(node.pose, dtype=np.float64) for node in graph.nodes])
    if not np.isfinite(out).all():
        msg = "pose-graph optimisation diverged (non-finite poses); rerun with refine: false"
        raise MappingError(msg)
    return out


def apply_keyframe_corrections(
    stamps_ns: NDArray[np.int64],
    T_world_sensor: FloatArray,
    keyframe_stamps_ns: NDArray[np.int64],
    T_world_kf_before: FloatArray,
    T_world_kf_after: FloatArray,
) -> FloatArray:
    """High-rate poses (S, 4, 4) corrected by the keyframes' refinement.

    stamps_ns: (S,) with poses ``T_world_sensor: (S, 4, 4)``; keyframe_stamps_ns: (K,) strictly
    increasing with poses before and after optimisation (K, 4, 4). Outside the keyframes' span the
    first/last correction holds.
    """
    C = T_world_kf_after @ invert_T(T_world_kf_before)
    i0, i1, alpha, _ = bracket(
        stamps_ns, keyframe_stamps_ns, extrapolate_ns=int(np.iinfo(np.int64).max // 4)
    )
    C_t = interpolate_T(C[i0], C[i1], alpha)
    out: FloatArray = C_t @ T_world_sensor
    return out
