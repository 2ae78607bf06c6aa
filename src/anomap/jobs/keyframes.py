"""What ``anomap keyframes`` runs: the images of one camera worth labelling, written as PNG files
named by their stamp, so that a person or a tool (SAM, CVAT, a model) can label them and
``anomap inspect --masks`` can bring the masks back onto the map.

    export = export_keyframes("rec", "rig.yaml", "out/trajectory.tum", "keyframes/")

The selection is Charron et al. Sec. 3.2.1 (``anomap.labeling.keyframes``): a frame once the camera
has moved ``min_translation_m`` or turned ``min_rotation_deg`` since the last one, never while it
turns faster than ``max_rotation_rate_deg_s`` (the authors' example thresholds by default). The
poses are the trajectory of an earlier ``anomap map``/``inspect`` (the rig's base in the map)
composed with the camera's extrinsics, at the image stamps plus the rig's ``time_offset_s``.

Outputs (atomically, in a staging folder moved into place): ``<stamp_ns>.png`` per keyframe
(colour as RGB; thermal as an iron false-colour image over the frame's own range; acoustic
likewise), ``keyframes.tum`` (the camera's pose in the map at each keyframe's stamp) and
``keyframes.yaml`` (camera, thresholds, counts).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from anomap.core.records import ImageRecord
from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.errors import InputError
from anomap.io.atomic import staged_output_dir
from anomap.io.recording import open_recording
from anomap.io.thermal.export import write_png
from anomap.io.thermal.palette import temperature_to_palette
from anomap.io.trajectory import read_tum, write_tum
from anomap.io.yamlfile import save_yaml
from anomap.labeling.config import KeyframeConfig
from anomap.labeling.keyframes import AUTHORS_EXAMPLE, select_keyframes_config
from anomap.labeling.values import image_values
from anomap.rig.model import load_rig
from anomap.rig.resolution import resolve_rig

#: ``(images done, images in the topic or None)``.
KeyframeProgress = Callable[[int, int | None], None]

_NS = 1_000_000_000


@dataclass(frozen=True)
class KeyframeExport:
    """What :func:`export_keyframes` wrote: the folder, the camera, the selected stamps and
    how many images the topic had (with a pose)."""

    out_dir: Path
    camera: str
    stamps_ns: tuple[int, ...]
    images: int
    posed: int

    def text(self) -> str:
        return (
            f"{len(self.stamps_ns)} keyframes of {self.posed} posed images ({self.images} in "
            f"the recording) of {self.camera} -> {self.out_dir}"
        )


def export_keyframes(
    recording_path: Path | str,
    rig_path: Path | str,
    trajectory_path: Path | str,
    out_dir: Path | str,
    *,
    camera: str | None = None,
    config: KeyframeConfig | None = None,
    progress: KeyframeProgress | None = None,
) -> KeyframeExport:
    """Select and write the keyframes of ``camera`` (module doc); None: the rig's first rgb
    camera, else its first thermal one."""

    cfg = config or AUTHORS_EXAMPLE
    rig = load_rig(rig_path)
    trajectory = read_tum(trajectory_path)
    if len(trajectory) == 0:
        msg = (
            f"trajectory file {trajectory_path} holds no poses; give the trajectory.tum that "
            "anomap map or anomap inspect wrote for this recording"
        )
        raise InputError(msg)
    out = Path(out_dir)
    with open_recording(recording_path) as recording:
        resolution = resolve_rig(recording, rig)
        sensor = resolution.camera(
            camera, kinds=("rgb", "thermal", "acoustic"), need_extrinsics=True
        )
        offset_ns = round(rig.sensors[sensor.name].time_offset_s * _NS)
        units = rig.sensors[sensor.name].units
        # 1. the stamps of the camera's images (one pass over its topic)
        stamps = np.asarray(
            [r.stamp_ns for r in _images(recording, sensor.topic, progress)], dtype=np.int64
        )
        # 2. their camera poses on the trajectory, and the keyframe rule (Charron et al. Sec. 3.2.1)
        t = np.unique(stamps + offset_ns)
        T_map_base, ok = interpolate_poses(trajectory, t)
        if not ok.any():
            # otherwise the export "succeeds" with no keyframes and an empty folder
            msg = (
                f"trajectory {trajectory_path} ({_span(trajectory.stamps_ns)}) does not overlap "
                f"the {t.size} images of {sensor.name} ({_span(t)}); give the trajectory.tum "
                "that anomap map or anomap inspect wrote for this recording"
            )
            raise InputError(msg)
        assert sensor.T_base_sensor is not None  # need_extrinsics
        T_map_cam = T_map_base[ok] @ sensor.T_base_sensor
        chosen = t[ok][select_keyframes_config(t[ok], T_map_cam, cfg)]
        poses = dict(zip(t[ok].tolist(), T_map_cam, strict=True))
        # 3. the chosen images as PNG, named by their header stamp (what --masks matches)
        wanted = {int(s) - offset_ns for s in chosen}
        names = [*(f"{s}.png" for s in sorted(wanted)), "keyframes.tum", "keyframes.yaml"]
        with staged_output_dir(out, merge=names) as staging:
            for record in _images(recording, sensor.topic, None):
                if record.stamp_ns in wanted:
                    _write_png(staging / f"{record.stamp_ns}.png", record, sensor.kind, units)
            _write_index(staging, chosen, offset_ns, poses, sensor.name)
            _write_summary(staging, sensor.name, cfg, len(stamps), int(ok.sum()), len(chosen))
    return KeyframeExport(
        out_dir=out,
        camera=sensor.name,
        stamps_ns=tuple(int(s) - offset_ns for s in chosen),
        images=int(stamps.size),
        posed=int(ok.sum()),
    )


def _span(stamps_ns: np.ndarray) -> str:
    return f"{stamps_ns.min() / _NS:.3f} s to {stamps_ns.max() / _NS:.3f} s"


def _images(recording: Any, topic: str, progress: KeyframeProgress | None) -> Any:

    total = getattr(recording.topics().get(topic), "count", None)
    for n, message in enumerate(recording.messages([topic]), start=1):
        if isinstance(message.record, ImageRecord):
            yield message.record
        if progress is not None:
            progress(n, total)


def _write_png(path: Path, record: Any, kind: str, units: str | None) -> None:

    if kind == "rgb":
        write_png(path, image_values(record, kind="rgb"))
        return
    values = image_values(record, kind=kind, units=units)
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    rgb = temperature_to_palette(values, colormap="iron", t_min_c=lo, t_max_c=max(hi, lo + 1e-3))
    write_png(path, rgb)


def _write_index(
    staging: Path, chosen: np.ndarray, offset_ns: int, poses: dict[int, np.ndarray], camera: str
) -> None:
    """keyframes.tum: T_map_<camera> at each keyframe's header stamp (TUM, seconds)."""

    stamps = np.asarray([int(s) - offset_ns for s in chosen.tolist()], dtype=np.int64)
    T = np.asarray([poses[int(s)] for s in chosen.tolist()]).reshape(-1, 4, 4)
    write_tum(staging / "keyframes.tum", Trajectory(stamps, T, frame_id="map", child_frame=camera))


def _write_summary(
    staging: Path, camera: str, cfg: KeyframeConfig, images: int, posed: int, chosen: int
) -> None:

    save_yaml(
        staging / "keyframes.yaml",
        {
            "camera": camera,
            "images": images,
            "posed": posed,
            "keyframes": chosen,
            "config": cfg.model_dump(mode="json"),
        },
        header="# anomap keyframes: the images selected for labelling (Charron et al. Sec. 3.2.1)",
    )
