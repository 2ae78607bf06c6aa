"""Defect masks painted from the simulator's truth, for the inspect tests: where each colour
pixel's ray meets the floor (z = 0) and what truth instance it sees. Sim truth is read here only
to make test inputs."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np


def floor_rays(
    sim: Path,
) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]]:
    """Per colour image of ``sim`` (an ``anomap sim`` folder): its stamp, each pixel's (N, 3)
    point on the plane z = 0, whether the ray meets it ahead (N,), the truth instance id (N,)
    and the image's (height, width)."""
    from anomap.core.trajectory import interpolate_poses
    from anomap.io.recording import open_recording
    from anomap.io.trajectory import read_tum
    from anomap.labeling.project import pixel_rays
    from anomap.rig.model import load_rig
    from anomap.rig.resolution import resolve_rig
    from anomap.sim.truth import read_mask

    rig = load_rig(sim / "rig.yaml")
    with open_recording(sim / "recording") as rec:
        cam = next(s for s in resolve_rig(rec, rig).sensors if s.kind == "rgb")
    truth = read_tum(sim / "truth" / "trajectory.tum")
    rays = pixel_rays(cam.camera).astype(np.float64)
    for f in sorted((sim / "truth" / "masks" / "rgb").glob("*.png")):
        stamp = int(f.stem)
        T, _ = interpolate_poses(truth, np.array([stamp]))
        T_world_cam = T[0] @ cam.T_base_sensor
        d = np.einsum("ij,nj->ni", T_world_cam[:3, :3], rays)
        o = T_world_cam[:3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[2] / d[:, 2]
            p = o[None, :] + t[:, None] * d
        inst = read_mask(f).reshape(-1)
        yield stamp, p, t > 0, inst, (int(cam.camera.height), int(cam.camera.width))


def paint_masks(
    sim: Path,
    out: Path,
    class_name: str,
    select: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
) -> int:
    """A class mask PNG per colour image in ``out`` (named by stamp): ``select(points, ahead,
    instance)`` gives the (N,) class pixels and the (N,) pixels that count as showing the
    defect; returns how many images show some of it."""
    from anomap.detect.registry import SegmentationResult
    from anomap.io.masks import write_mask_png

    out.mkdir(parents=True)
    seen = 0
    for stamp, p, ahead, inst, (h, w) in floor_rays(sim):
        cls, shown = select(p, ahead, inst)
        seen += int(shown.any())
        mask = SegmentationResult.from_class_mask(cls.reshape(h, w).astype(np.int32), (class_name,))
        write_mask_png(out / f"{stamp}.png", mask)
    return seen
