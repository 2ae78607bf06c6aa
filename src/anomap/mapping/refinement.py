"""Offline refinement (Charron et al., Sec. 3.1): loop closures and pose-graph optimisation,
in rounds.

Each round searches revisits at the current keyframe poses (a round's corrections bring the next
round's distance candidates closer), verifies them, and optimises the graph of odometry edges
(measured once, from the odometry) and every loop edge found so far. A next round runs only when
the last one moved a keyframe by a quarter of the search radius or more.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.core.transforms import invert_T
from anomap.mapping.config import LoopClosureConfig, PoseGraphConfig
from anomap.mapping.keyframes import Keyframe
from anomap.mapping.loop_closure import (
    LoopClosure,
    detect_loops,
    information_matrix,
    to_open3d,
)
from anomap.mapping.pose_graph import loop_edges, odometry_edges, optimize_pose_graph

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class RefinementResult:
    """Refined keyframe poses ``T_world_kf: (K, 4, 4)`` and the closures that made them."""

    T_world_kf: FloatArray
    closures: tuple[LoopClosure, ...]
    candidates: int
    rounds: int
    seconds: float

    def to_json(self) -> dict[str, Any]:
        return {
            "keyframes": int(self.T_world_kf.shape[0]),
            "loop_candidates": self.candidates,
            "loop_closures": len(self.closures),
            "rounds": self.rounds,
            "seconds": round(self.seconds, 3),
        }


def refine_keyframes(
    keyframes: Sequence[Keyframe],
    T_world_kf: FloatArray,
    R_level_world: FloatArray,
    *,
    loop_config: LoopClosureConfig,
    graph_config: PoseGraphConfig,
    submap_voxel_m: float,
    use_scan_context: bool = True,
    progress: Callable[[int, int | None], None] | None = None,
) -> RefinementResult:
    """Loop closures + pose graph over ``keyframes`` at their odometry poses ``(K, 4, 4)``."""
    started = time.perf_counter()
    K = len(keyframes)
    if K < 3 or not loop_config.enabled:
        return RefinementResult(T_world_kf.copy(), (), 0, 0, time.perf_counter() - started)
    d = float(loop_config.max_correspondence_m or 3.0 * submap_voxel_m)

    # 1. odometry edges: consecutive keyframes at their odometry poses
    clouds = [to_open3d(kf.points) for kf in keyframes]
    infos = [
        information_matrix(
            clouds[k],
            clouds[k + 1],
            invert_T(T_world_kf[k + 1]) @ T_world_kf[k],
            max_correspondence_m=d,
        )
        for k in range(K - 1)
    ]
    odometry = odometry_edges(T_world_kf, infos)
    closures: list[LoopClosure] = []
    tried: set[tuple[int, int]] = set()
    current = T_world_kf.copy()
    candidates = 0
    rounds = 0
    for _ in range(loop_config.rounds):
        # 2. revisits at the current poses, verified by registration
        found, pairs = detect_loops(
            keyframes,
            current,
            R_level_world,
            config=loop_config,
            submap_voxel_m=submap_voxel_m,
            exclude=tried,
            use_scan_context=use_scan_context,
            progress=progress,
        )
        candidates += len(pairs)
        rounds += 1
        tried |= pairs
        if not found:
            break
        closures.extend(found)
        # 3. the graph of odometry + all closures so far
        before = current
        current = optimize_pose_graph(
            current,
            [*odometry, *loop_edges(closures)],
            max_correspondence_m=d,
            config=graph_config,
        )
        # another round only if this one moved keyframes enough to bring new revisits in reach
        moved = float(np.max(np.linalg.norm(current[:, :3, 3] - before[:, :3, 3], axis=1)))
        if moved < float(loop_config.search_radius_m or 1.0) / 4.0:
            break
    return RefinementResult(
        current, tuple(closures), candidates, rounds, time.perf_counter() - started
    )
