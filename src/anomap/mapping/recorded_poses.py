"""Poses the recording already holds (``--poses recording``): an Odometry/Pose topic or ``/tf``.

A SLAM system or the robot's own localisation may have written ``map -> odom -> base_link`` to
``/tf`` or a ``nav_msgs/Odometry`` topic; this turns them into a trajectory of the base frame.
They are taken as given (no refinement): they are what the robot believed.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from anomap.core.records import TransformRecord, TransformsRecord
from anomap.core.tf import TfTree, normalize_frame
from anomap.core.trajectory import Trajectory, trajectory_from_transforms
from anomap.errors import MappingError

#: Parent frames tried, in order, when none is given (REP 105).
PREFERRED_PARENTS = ("map", "odom")


def recorded_trajectory(
    records: Iterable[object],
    *,
    base_frame: str,
    parent_frame: str | None = None,
    from_tf: bool = False,
) -> Trajectory:
    """The base frame's poses ``T_parent_base`` from Odometry/Pose records or from ``/tf``.

    from_tf: records are TFMessages; the poses are looked up through the tree (so
    ``map -> odom -> base_link`` composes) at the stamps of the base frame's own edge.
    Raises MappingError when no pose of ``base_frame`` is found.
    """
    base = normalize_frame(base_frame)
    if not from_tf:
        odometry = [r for r in records if isinstance(r, TransformRecord)]
        if not odometry:
            msg = "the odometry topic has no messages; check recording_poses.topic or the rig"
            raise MappingError(msg)
        return trajectory_from_transforms(odometry)
    tree = TfTree(extrapolation_ns=0)
    base_stamps: list[int] = []
    for record in records:
        if not isinstance(record, TransformsRecord | TransformRecord):
            continue
        tree.add(record)
        items = record.transforms if isinstance(record, TransformsRecord) else (record,)
        base_stamps.extend(
            t.stamp_ns for t in items if not t.static and normalize_frame(t.child_frame) == base
        )
    if not base_stamps:
        msg = (
            f"/tf holds no moving transform of {base!r}; the recording has no poses of the "
            "base frame: use --poses lidar or rgbd"
        )
        raise MappingError(msg)
    frames = tree.frames()
    parent = parent_frame or next((f for f in PREFERRED_PARENTS if f in frames), None)
    if parent is None or not tree.can_transform(parent, base):
        msg = (
            f"no frame {parent_frame or ' or '.join(PREFERRED_PARENTS)!r} above {base!r} in "
            f"/tf (frames: {', '.join(sorted(frames)[:12])}); set recording_poses.parent_frame"
        )
        raise MappingError(msg)
    stamps = np.unique(np.asarray(base_stamps, dtype=np.int64))
    T, ok = tree.lookup_many(parent, base, stamps)
    if not bool(ok.any()):
        msg = f"/tf cannot chain {parent!r} to {base!r} at any stamp; check the tf tree"
        raise MappingError(msg)
    return Trajectory(stamps[ok], T[ok], frame_id=normalize_frame(parent), child_frame=base)
