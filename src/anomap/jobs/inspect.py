"""``anomap inspect``: the main job, a recording to a map with every fault on it.

The pipeline of TA-Mapping (Sec. 4, Fig. 4): images projected onto
the point cloud (4.1) at poses from the LiDAR (4.2), alarms per modality and the multi-sensor
colour code (4.3), one map of the area with both (4.4); then findings and the report::

    run_inspection(Path("rec"), Path("rig.yaml"), Path("out"))

writes ``out/trajectory.tum``, ``out/map.ply`` (temperature_c, spl_db, alarm flags, finding_id,
RGB anomaly code), ``out/findings.json``/``.csv``, ``out/quality.json``, ``out/report.html`` and
``out/config.resolved.yaml``. Everything is written into a staging folder beside ``out`` and moved
in at the end: a run that fails leaves ``out`` as it was. :func:`run_inspection` reads as the
numbered steps of the inspection; the steps' helpers follow it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from anomap.change.against_baselines import (
    ChangeInspectConfig,
    ChangeOutcome,
    baseline_sources,
    compare_with_baselines,
)
from anomap.config.base import StageModel
from anomap.config.loading import load_model
from anomap.core.background import Worker
from anomap.core.camera import CameraModel
from anomap.core.pointcloud import PointCloud
from anomap.core.recording import Recording
from anomap.core.records import ImageRecord
from anomap.core.timing import StepClock
from anomap.core.trajectory import Trajectory, interpolate_poses
from anomap.detect.registry import create_segmenter, mask_detector, segmenter_detector
from anomap.errors import CalibrationError, InputError, RigError
from anomap.fusion import ModalityValues, fuse
from anomap.fusion.config import FusionConfig
from anomap.fusion.reflections import AcousticView
from anomap.io.atomic import staged_output_dir
from anomap.io.findings import write_findings
from anomap.io.frame_check import DroppedFrames
from anomap.io.manifest import write_manifest
from anomap.io.masks import masks_by_stamp, read_mask_folder, shared_class_names
from anomap.io.pointcloud import read_point_cloud, write_point_cloud
from anomap.io.recording import open_recording
from anomap.io.yamlfile import save_yaml
from anomap.jobs.map import MappingResult, run_mapping
from anomap.labeling import image_values, label_stream
from anomap.labeling.config import KeyframeConfig, LabelingConfig, ProjectionConfig
from anomap.mapping.config import MapJobConfig
from anomap.quantify import quantify_defects, screen_cracks, to_findings
from anomap.quantify.config import QuantifyConfig
from anomap.quantify.support import REASONS
from anomap.report import build_report
from anomap.report.thumbnails import before_after_thumbnails
from anomap.rig.model import Rig, load_rig
from anomap.rig.resolution import RigResolution, SensorResolution, resolve_rig

if TYPE_CHECKING:
    from anomap.fusion.findings import FusionResult
    from anomap.labeling.stream import Detector
    from anomap.report.html import ReportImage

FloatArray = NDArray[np.float64]

#: ``(stage, done, total)``; stages: the mapping's ("rig", "odometry", "refinement", "map"),
#: then "thermal", "acoustic" (labeling), "fusion", "report".
InspectProgress = Callable[[str, int, int | None], None]

OUTPUT_FILES = (
    "trajectory.tum",
    "map.ply",
    "quality.json",
    "findings.json",
    "findings.csv",
    "report.html",
    "config.resolved.yaml",
    "inspection.json",
    "rig.yaml",
)
#: Written when there is something to write: the change against the baselines (a rerun
#: without baselines removes the last run's, so no stale change sits beside the new map).
OPTIONAL_OUTPUT_FILES = ("changes.json", "change_map.ply")


_NS = 1_000_000_000


#: The labeling settings of the main job (see ``InspectConfig.labeling``).
INSPECT_LABELING = LabelingConfig(
    projection=ProjectionConfig(hit_radius_m=0.03, max_range_m=8.0),
    keyframes=KeyframeConfig(enabled=True, min_translation_m=0.1, min_rotation_deg=5.0),
)

INSPECT_ACOUSTIC_LABELING = LabelingConfig(
    projection=ProjectionConfig(hit_radius_m=0.04, max_range_m=8.0),
)


class ReportConfig(StageModel):
    """report.html: the overview renders and the findings' thumbnails."""

    render_width_px: int = Field(960, ge=64)
    thumbnails: bool = True
    thumbnail_width_px: int = Field(320, ge=32)


#: The labeling of defect masks: the full map (defects are measured on it), a 2 cm hit
#: radius for its 2 cm voxels (~1.7 cm median spacing), every frame (a small defect needs its
#: views).
DEFECT_LABELING = LabelingConfig(
    projection=ProjectionConfig(hit_radius_m=0.02, max_range_m=6.0),
)


class DefectsConfig(StageModel):
    """Defects in one camera's images, onto the map and measured (Charron et al. Sec. 3.3): each
    image's defect mask is labelled onto the map (log-odds over the views), each class's points
    are clustered and measured (anomap.quantify), and each defect becomes a finding."""

    detector: Literal["masks", "model", "cracks", "spalls"] | None = None
    """Where the masks come from: ``masks`` (files named by image stamp: PNG, COCO, YOLO-seg;
    ``masks_path``), ``model`` (a user's ONNX model, ``model_path``), ``cracks`` (the learned crack
    segmenter of anomap.detect.learned) or ``spalls`` (the classical spall detector); None: no
    defect detection."""
    camera: str | None = None
    """The rig sensor whose images are segmented; None: the rig's first rgb camera (else its
    first thermal camera)."""
    masks_path: Path | None = None
    """A folder of masks (``anomap inspect --masks``; docs/models-and-masks.md)."""
    model_path: Path | None = None
    """An ONNX model's yaml (``anomap inspect --model``; docs/models-and-masks.md)."""
    class_names: tuple[str, ...] | None = None
    """Names of the mask files' class ids 1, 2, ... (``--classes spall,crack``); PNG and YOLO
    masks need them, COCO files carry their own."""
    crack_widen_px: int = Field(0, ge=0)
    """``--detect cracks``: each crack's pixels grown by this many before they are labelled
    onto the map. A hairline crack is 1-3 px wide in the image, the map's points 1-2 cm apart
    (5-10 px at 2.5 m with a 1080p camera): few points project onto it and the background
    views outvote them. Measured (docs/detection.md): on the simulated soffit (seed 90, a
    1.7 mm crack at ~2.5 m, found in the images) 0 px labels 1 point (no finding), 5 px finds
    0.30 m of it, 8 px 0.83 m (0.81 m of it is in view); but in the machine room (no crack)
    5 px gives 1 and 8 px 3 false crack findings, where the widened band of a table leg or a
    room corner spills onto the wall behind. Default 0: no false cracks; raise it for
    surveys of hairline cracks on open soffits and decks."""
    mask_max_offset_s: float = Field(0.005, ge=0)
    """An image takes the mask whose stamp is within this of its own (masks are named by the
    image's header stamp; a few ms allow for rounding in tools that rename files)."""
    labeling: LabelingConfig = Field(default_factory=lambda: DEFECT_LABELING)
    quantify: QuantifyConfig = Field(default_factory=QuantifyConfig)


class InspectConfig(StageModel):
    """Everything ``anomap inspect`` runs with; written resolved to ``config.resolved.yaml``."""

    mapping: MapJobConfig = Field(default_factory=MapJobConfig)
    labeling: LabelingConfig = Field(default_factory=lambda: INSPECT_LABELING)
    """The labeling stage's defaults, but with a hit radius for the 4 cm subsample (3 cm), 8 m range
    and keyframes (a frame per 0.1 m or 5 deg): 5 Hz thermal frames of a robot at 0.4 m/s are
    8 cm apart; every other one keeps the three views a small hot part needs to be confident
    (fusion.findings.min_views) at half the cost."""
    thermal_voxel_m: float | None = Field(0.04, gt=0)
    """Voxel of the map subsample the thermal camera labels (each map point takes its voxel's
    values, as for ``acoustic_voxel_m``); None: the full 2 cm map. Ours: 4 cm still puts
    several samples on a 7 cm relay and labels 3x faster (machine room, 60 s: 15 s instead of
    46 s, the same findings)."""
    acoustic_labeling: LabelingConfig = Field(default_factory=lambda: INSPECT_ACOUSTIC_LABELING)
    """The acoustic camera's labeling: its pixels are ~10 cm at 3 m (64 px over 90 deg), so it
    labels a ``acoustic_voxel_m`` subsample of the map (hit radius to match) whose values each
    map point takes from its voxel; a 2 cm map would put hundreds of points in every pixel."""
    acoustic_voxel_m: float | None = Field(0.05, gt=0)
    """Voxel of the acoustic camera's map subsample; None: the full map."""
    fusion: FusionConfig = Field(default_factory=FusionConfig)
    report: ReportConfig = Field(default_factory=ReportConfig)
    defects: DefectsConfig = Field(default_factory=DefectsConfig)
    change: ChangeInspectConfig = Field(default_factory=ChangeInspectConfig)
    parallel: bool = True
    """Use a second core (when the machine has two or more): one worker process, started with
    the run so that its start overlaps the odometry, maps the later part of the LiDAR sweeps
    (the map pass, ``anomap map``'s pass 2) and then labels the acoustic camera while the
    thermal camera labels in this process (the two read the same map independently). The
    outputs are the same. False: everything one after the other, in this process."""

    @classmethod
    def from_options(
        cls,
        data: dict[str, Any],
        *,
        source: str,
        masks: Path | None = None,
        model: Path | None = None,
        detect: str | None = None,
        classes: str | None = None,
        defect_camera: str | None = None,
        baseline: list[Path] | None = None,
        change_model: Path | None = None,
    ) -> InspectConfig:
        """The job's configuration from a settings file's ``data`` and ``anomap inspect``'s
        options (the options win over the file's keys). Raises InputError naming the option."""
        data = dict(data)
        chosen = [(k, v) for k, v in (("masks", masks), ("model", model), ("detect", detect)) if v]
        if len(chosen) > 1:
            msg = f"give one of --masks, --model, --detect (got {', '.join(k for k, _ in chosen)})"
            raise InputError(msg)
        if chosen or defect_camera is not None or classes is not None:
            defects = dict(data.get("defects") or {})
            if masks is not None:
                defects.update(detector="masks", masks_path=str(masks))
            if model is not None:
                defects.update(detector="model", model_path=str(model))
            if detect is not None:
                if detect not in ("cracks", "spalls"):
                    msg = f"--detect {detect!r}: use cracks or spalls"
                    raise InputError(msg)
                defects["detector"] = detect
            if defect_camera is not None:
                defects["camera"] = defect_camera
            if classes is not None:
                defects["class_names"] = [c.strip() for c in classes.split(",") if c.strip()]
            data["defects"] = defects
        if baseline or change_model is not None:
            change = dict(data.get("change") or {})
            if baseline:
                change["baselines"] = [str(b) for b in baseline]
            if change_model is not None:
                if not baseline and not change.get("baselines"):
                    msg = "--change-model needs at least one --baseline PREVIOUS_OUT"
                    raise InputError(msg)
                change["model_path"] = str(change_model)
            data["change"] = change
        return load_model(cls, data, source=source, error=InputError)


@dataclass(frozen=True)
class Frame:
    """One labelled image: its index (the labeling's ``frame_of_max``), its stamp on the
    trajectory's clock (the header stamp plus the rig's ``time_offset_s``), its pose, and the
    header stamp it has in the recording (to find it there again)."""

    index: int
    stamp_ns: int
    T_map_cam: FloatArray
    record_stamp_ns: int


@dataclass
class Labels:
    """One modality fused over its frames: per-point max/mean/count/frame-of-max."""

    modality: str
    sensor: SensorResolution
    max: FloatArray
    mean: FloatArray
    count: NDArray[np.int64]
    frame_of_max: NDArray[np.int64]
    frames: list[Frame] = field(default_factory=list)
    views: list[AcousticView] = field(default_factory=list)  # per frame (acoustic)
    skipped: int = 0
    units: str = ""
    dropped: DroppedFrames = field(default_factory=DroppedFrames)


@dataclass(frozen=True)
class InspectionResult:
    """What an inspection produced (the files are in ``out_dir``)."""

    out_dir: Path
    findings: FusionResult
    map_points: int
    recording_duration_s: float
    seconds: float
    stage_seconds: dict[str, float]
    report: Path
    change: ChangeOutcome | None = None  # when baselines were given

    @property
    def real_time_factor(self) -> float:
        """Recording time / processing time (> 1: faster than the recording)."""
        return self.recording_duration_s / max(self.seconds, 1e-9)

    def text(self) -> str:
        """What ``anomap inspect`` prints: the run, one line per finding and reflection, then
        the report's path (the last line)."""
        lines = [
            f"{self.out_dir}: {self.map_points} map points; {self.recording_duration_s:.1f} s "
            f"of recording in {self.seconds:.1f} s (real-time factor "
            f"{self.real_time_factor:.2f})"
        ]
        for f in self.findings.findings:
            peaks = ", ".join(
                f"{s.modality} {s.peak:.1f} {'°C' if s.modality == 'thermal' else 'dB'}"
                for s in f.stats
            )
            x, y, z = f.center_m
            conf = " (low confidence)" if f.low_confidence else ""
            if f.kind == "change":
                m = f.measurements
                parts = [f"{f.defect_class}"]
                if "displacement_mm" in m:
                    parts.append(f"D {m['displacement_mm']:.1f} mm")
                if "delta_t_c" in m:
                    parts.append(f"ΔT {m['delta_t_c']:+.2f} °C")
                if "probability" in m:
                    parts.append(f"p {m['probability']:.2f}")
                peaks = ", ".join(parts) + "".join(f" ({n})" for n in f.confidence_notes[:1])
            elif f.kind == "defect":
                m = f.measurements
                peaks = (
                    f"{f.defect_class}{f' ({f.severity})' if f.severity else ''}, "
                    f"{m.get('area_m2', f.area_m2):.3f} m², "
                    f"{1000 * m.get('box_length_m', 0.0):.0f} x "
                    f"{1000 * m.get('box_width_m', 0.0):.0f} mm"
                )
            lines.append(f"  #{f.id} {f.level}{conf}: {peaks} at ({x:.2f}, {y:.2f}, {z:.2f}) m")
        for r in self.findings.reflections:
            x, y, z = r.position_m
            owner = f" of finding #{r.finding_id}" if r.finding_id is not None else ""
            lines.append(
                f"  acoustic reflection{owner}: {r.peak_db:.1f} dB at ({x:.2f}, {y:.2f}, {z:.2f}) m"
            )
        if self.change is not None:
            lines.extend(f"  {line}" for line in self.change.notes)
        lines.append(f"report: {self.report}")
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        """The run as JSON: the output folder, counts and times, the findings (findings.json's
        content), the change notes and the report's path."""
        return {
            "out_dir": str(self.out_dir),
            "map_points": self.map_points,
            "recording_duration_s": self.recording_duration_s,
            "seconds": self.seconds,
            "real_time_factor": self.real_time_factor,
            "stage_seconds": dict(self.stage_seconds),
            "findings": self.findings.to_json(),
            "change_notes": list(self.change.notes) if self.change is not None else [],
            "report": str(self.report),
        }


# --------------------------------------------------------------------------------------------
# the job


def run_inspection(
    recording_path: Path | str,
    rig: Rig | Path | str,
    out_dir: Path | str,
    *,
    config: InspectConfig | None = None,
    progress: InspectProgress | None = None,
) -> InspectionResult:
    """Inspect a recording (see the module doc)."""
    started = time.perf_counter()
    cfg = config or InspectConfig()
    out = _check_out(Path(out_dir))
    # the baselines' manifests first: a wrong --baseline fails before the mapping
    baselines = baseline_sources(cfg.change, recording_path)
    rig_model = rig if isinstance(rig, Rig) else load_rig(rig)
    _check_defect_camera(cfg.defects, rig_model)
    clock = StepClock()
    fused: FusionResult
    # outputs: built in a staging folder beside out, moved in complete as the block ends;
    # the second core's worker starts now and imports while the odometry runs
    with (
        staged_output_dir(out, merge=(*OUTPUT_FILES, *OPTIONAL_OUTPUT_FILES)) as staging,
        Worker("anomap.jobs.inspect", parallel=cfg.parallel) as worker,
    ):
        # 0. the trajectory and the dense map from the LiDAR (TA-Mapping Sec. 4.2; anomap map)
        mapped, cloud = _map(recording_path, rig_model, staging, cfg, progress, worker)
        clock.lap("mapping")
        with open_recording(recording_path) as recording:
            resolution = resolve_rig(recording, rig_model)
            # 1. projection: thermal and acoustic images onto the map points (Sec. 4.1)
            thermal, acoustic = _project(
                recording_path,
                recording,
                resolution,
                rig_model,
                mapped,
                cloud,
                cfg,
                progress,
                worker,
            )
            clock.lap("labeling")
            # 2.-3. alarms per modality, reflections out, colour code, findings (Sec. 4.3-4.4)
            fused = _fuse(cloud, thermal, acoustic, cfg.fusion)
            clock.lap("fusion")
            # frames left out as unusable, each counted once however many stages read it
            dropped = _dropped(mapped, thermal, acoustic)
            # 3b. defects: masks onto the map, clustered and measured (Charron et al. Sec. 3.3)
            fused, dropped = _defects(
                recording, resolution, rig_model, mapped.trajectory, cloud, fused, cfg, dropped
            )
            clock.lap("defects")
            # 3c. change against earlier inspections: objects and the site's map (STF-Inspector)
            fused, change = compare_with_baselines(
                recording_path, rig_model, staging, cloud, fused, cfg.change, baselines
            )
            if change is not None:
                clock.lap("change")
            # 4. the multi-sensor map and the findings files
            _write_map(staging, cloud, fused)
            _write_findings(staging, fused)
            clock.lap("outputs")
            # 5. the report: overview renders, findings with the frames that saw their peaks
            report = _report(
                staging,
                recording,
                cloud,
                mapped,
                fused,
                thermal,
                acoustic,
                cfg,
                clock,
                started,
                change,
                dropped,
            )
            clock.lap("report")
        # 6. what this folder is an inspection of: the resolved config and inspection.json
        _write_config(staging, cfg, mapped.config)
        _write_manifest(staging, recording_path, rig, rig_model, mapped, fused, dropped)
    seconds = time.perf_counter() - started
    return InspectionResult(
        out_dir=out,
        findings=fused,
        map_points=len(cloud),
        recording_duration_s=mapped.recording_duration_s,
        seconds=seconds,
        stage_seconds=clock.laps,
        report=out / report.name,
        change=change,
    )


#: ``anomap inspect``'s name for :func:`run_inspection` (every job is ``run_<job>``).
run_inspect = run_inspection


# --------------------------------------------------------------------------------------------
# steps


def _check_out(out: Path) -> Path:
    if out.exists() and not out.is_dir():
        msg = f"--out {out} is a file; give a folder for the inspection outputs"
        raise InputError(msg)
    return out


def _map(
    recording_path: Path | str,
    rig: Rig,
    staging: Path,
    cfg: InspectConfig,
    progress: InspectProgress | None,
    worker: Worker,
) -> tuple[MappingResult, PointCloud]:
    """``anomap map`` into ``staging/mapping`` and the map it wrote."""
    mapped = run_mapping(
        recording_path,
        rig,
        staging / "mapping",
        config=cfg.mapping,
        progress=progress,
        parallel=cfg.parallel,
        worker=worker,
    )
    return mapped, read_point_cloud(staging / "mapping" / "map.ply")


def _project(
    recording_path: Path | str,
    recording: Recording,
    resolution: RigResolution,
    rig: Rig,
    mapped: MappingResult,
    cloud: PointCloud,
    cfg: InspectConfig,
    progress: InspectProgress | None,
    worker: Worker,
) -> tuple[Labels | None, Labels | None]:
    """The thermal and the acoustic camera's labels; the acoustic camera in the worker beside
    this process (``cfg.parallel``), reading the recording on its own."""
    acoustic_later = worker.submit(
        _label_recording,
        recording_path,
        rig,
        "acoustic",
        mapped.trajectory,
        cloud.positions,
        cfg,
    )
    thermal = _label(
        recording, resolution, rig, "thermal", mapped.trajectory, cloud.positions, cfg, progress
    )
    return thermal, acoustic_later()


def _dropped(
    mapped: MappingResult, thermal: Labels | None, acoustic: Labels | None
) -> DroppedFrames:
    """The mapping's and the labelings' dropped frames together."""
    dropped = mapped.dropped_frames
    for labels in (thermal, acoustic):
        if labels is not None:
            dropped = dropped.merged(labels.dropped)
    return dropped


def _records(recording: Recording, topic: str) -> Iterator[ImageRecord]:
    for message in recording.messages([topic]):
        if isinstance(message.record, ImageRecord):
            yield message.record


def _sensor(resolution: RigResolution, kind: str) -> SensorResolution | None:
    usable = [s for s in resolution.sensors if s.kind == kind and s.found and s.count > 0]
    return usable[0] if usable else None


def _label_recording(
    recording_path: Path | str,
    rig: Rig,
    kind: str,
    trajectory: Trajectory,
    positions: FloatArray,
    cfg: InspectConfig,
) -> Labels | None:
    """:func:`_label` on a recording of its own (a worker process opens it again)."""
    with open_recording(recording_path) as recording:
        resolution = resolve_rig(recording, rig)
        return _label(recording, resolution, rig, kind, trajectory, positions, cfg, None)


def _label(
    recording: Recording,
    resolution: RigResolution,
    rig: Rig,
    kind: str,
    trajectory: Trajectory,
    positions: FloatArray,
    cfg: InspectConfig,
    progress: InspectProgress | None,
) -> Labels | None:
    """Every frame of the ``kind`` camera projected onto the map, fused per point
    (:func:`anomap.labeling.label_stream`); for the acoustic camera also its views (pose and SPL
    image per frame) for source triangulation and the reflection test."""
    sensor = _sensor(resolution, kind)
    if sensor is None:
        return None
    units = rig.sensors[sensor.name].units
    # the rig's clock correction of this camera (its header stamps + offset = trajectory time)
    offset_ns = round(rig.sensors[sensor.name].time_offset_s * _NS)
    report = None if progress is None else (lambda d, t: progress(kind, d, t))
    voxel = cfg.acoustic_voxel_m if kind == "acoustic" else cfg.thermal_voxel_m
    points, expand = _subsample(positions, voxel)
    fused = label_stream(
        recording,
        resolution,
        trajectory,
        points,
        sensor=sensor.name,
        config=cfg.acoustic_labeling if kind == "acoustic" else cfg.labeling,
        units=units,
        time_offset_ns=offset_ns,
        progress=report,
    )
    scalar = fused.scalar
    assert scalar is not None  # thermal and acoustic cameras give scalars
    stamps = fused.frame_stamps_ns
    camera, T_base_cam = _calibrated(sensor)  # label_stream checked both already
    T_map_base, _ = interpolate_poses(trajectory, stamps)
    T_map_cam = T_map_base @ T_base_cam
    frames = [Frame(k, int(t), T_map_cam[k], int(t) - offset_ns) for k, t in enumerate(stamps)]
    views: list[AcousticView] = []
    if kind == "acoustic" and len(frames):
        by_stamp = {f.record_stamp_ns: f for f in frames}
        for image in _records(recording, sensor.topic):
            f = by_stamp.get(image.stamp_ns)
            if f is not None:
                spl = image_values(image, kind="acoustic", units=units)
                views.append(AcousticView(f.index, f.T_map_cam, camera, spl_db=spl))
    return Labels(
        modality=kind,
        sensor=sensor,
        max=scalar.max[expand],
        mean=scalar.mean[expand],
        count=scalar.count[expand].astype(np.int64),
        frame_of_max=scalar.max_frame[expand].astype(np.int64),
        frames=frames,
        views=views,
        skipped=fused.frames_read - fused.frames_used,
        units=units or "",
        dropped=fused.dropped,
    )


def _defects(
    recording: Recording,
    resolution: RigResolution,
    rig: Rig,
    trajectory: Trajectory,
    cloud: PointCloud,
    fused: FusionResult,
    cfg: InspectConfig,
    dropped: DroppedFrames,
) -> tuple[FusionResult, DroppedFrames]:
    """The fusion result with the measured defects of ``cfg.defects`` added as findings (ids
    after the alarms and warnings), and the map's ``defect_class``/``finding_id`` fields; and
    ``dropped`` with the frames the defect camera's stream left out. Cracks off a large plane
    or of no crack's size are dropped (anomap.quantify.screen_cracks); the map's
    ``defect_rejected`` field holds their points' reasons (1 + index in
    anomap.quantify.support.REASONS, 0 elsewhere)."""
    import dataclasses

    dc = cfg.defects
    if dc.detector is None:
        return fused, dropped
    sensor = resolution.camera(dc.camera, option="--defect-camera")
    detector, class_names = _defect_detector(dc, sensor)
    labels = label_stream(
        recording,
        resolution,
        trajectory,
        cloud.positions,
        sensor=sensor.name,
        config=dc.labeling,
        units=rig.sensors[sensor.name].units,
        detector=detector,
        time_offset_ns=round(rig.sensors[sensor.name].time_offset_s * _NS),
    )
    assert labels.classes is not None  # a detector was given
    label = labels.classes.label
    names = {k: n for k, n in enumerate(class_names) if k != 0}
    measured = quantify_defects(
        cloud.positions,
        label,
        class_names=names,
        normals=cloud.fields.get("normals"),
        config=dc.quantify,
    )
    # cracks only where cracks can be: on a large plane, of a crack's metric size
    crack_ids = [k for k, n in names.items() if n in dc.quantify.crack_classes]
    screened = screen_cracks(
        measured,
        cloud.positions,
        crack_labelled=np.isin(label, crack_ids),
        config=dc.quantify,
    )
    fused = fused.extended(to_findings(screened.kept, cloud.positions, config=dc.quantify))
    fields = dict(fused.fields)
    fields["defect_class"] = np.where(np.isin(label, list(names)), label, 0).astype(np.uint8)
    # the dropped cracks' points, by reason (1 + index in quantify.support.REASONS), countable
    rejected = np.zeros(label.shape[0], dtype=np.uint8)
    for m, reason, _ in screened.rejected:
        rejected[np.asarray(m.point_indices, dtype=np.int64)] = 1 + REASONS.index(reason)
    fields["defect_rejected"] = rejected
    fused = dataclasses.replace(fused, fields=fields)
    return fused, dropped.merged(labels.dropped)


def _calibrated(sensor: SensorResolution) -> tuple[CameraModel, FloatArray]:
    """The camera's model and ``T_base_sensor``; CalibrationError naming what is missing."""
    if sensor.camera is None:
        msg = (
            f"sensor {sensor.name!r} has no camera model (no CameraInfo, no intrinsics in the "
            "rig); add intrinsics or intrinsics_file to the rig"
        )
        raise CalibrationError(msg)
    if sensor.T_base_sensor is None:
        msg = (
            f"sensor {sensor.name!r} has no extrinsics (no /tf_static path to the base frame); "
            "add extrinsics to the rig"
        )
        raise CalibrationError(msg)
    return sensor.camera, sensor.T_base_sensor


#: The built-in detectors that read colour images (anomap.detect.cracks / spalls).
_RGB_DETECTORS = ("cracks", "spalls")


def _check_defect_camera(dc: DefectsConfig, rig: Rig) -> None:
    """Before the mapping: the defect camera is in the rig, and an RGB camera where the
    detector needs one. Otherwise a thermal camera would be picked without a word and the
    run would end, after the whole map, with no defects or an error about the camera."""
    if dc.detector is None:
        return
    cameras = {n: s.kind for n, s in rig.sensors.items() if s.is_camera}
    listed = ", ".join(f"{n} ({k})" for n, k in cameras.items()) or "none"
    if dc.camera is not None and dc.camera not in cameras:
        msg = f"--defect-camera {dc.camera!r} is not a camera of the rig; its cameras: {listed}"
        raise RigError(msg)
    if dc.detector not in _RGB_DETECTORS:
        return
    chosen = {dc.camera: cameras[dc.camera]} if dc.camera is not None else cameras
    if "rgb" not in chosen.values():
        which = (
            f"--defect-camera {dc.camera!r} is not an rgb camera"
            if dc.camera
            else "the rig has no rgb camera"
        )
        msg = (
            f"--detect {dc.detector} finds {dc.detector} in RGB images, but {which} (cameras: "
            f"{listed}); add the RGB camera to the rig, or bring another camera's defects "
            "with --masks or --model"
        )
        raise RigError(msg)


def _defect_detector(
    dc: DefectsConfig, sensor: SensorResolution
) -> tuple[Detector, tuple[str, ...]]:
    """labeling.stream's ``detector`` and the class names (index = class id, 0 background)."""
    if dc.detector == "masks":
        if dc.masks_path is None:
            msg = "defect masks need a folder: --masks DIR (masks named by image stamp)"
            raise InputError(msg)
        camera, _ = _calibrated(sensor)
        masks = read_mask_folder(
            dc.masks_path,
            class_names=dc.class_names,
            image_size=(int(camera.width), int(camera.height)),
        )
        by_stamp = masks_by_stamp(masks)
        names = shared_class_names(by_stamp.values())
        offset = round(dc.mask_max_offset_s * _NS)
        return mask_detector(by_stamp, max_offset_ns=offset), names
    options: dict[str, Any] = {}
    if dc.detector == "model":
        if dc.model_path is None:
            msg = "a defect model needs its yaml: --model model.yaml (docs/models-and-masks.md)"
            raise InputError(msg)
        options["model_yaml"] = dc.model_path
    if dc.detector == "cracks":
        options["widen_px"] = dc.crack_widen_px
    segmenter = create_segmenter("onnx" if dc.detector == "model" else str(dc.detector), **options)
    return segmenter_detector(segmenter), tuple(segmenter.class_names)


def _subsample(points: FloatArray, voxel_m: float | None) -> tuple[FloatArray, NDArray[np.int64]]:
    """One point per ``voxel_m`` voxel (the first in it) and, per map point, its voxel's index;
    None: the map itself."""
    if voxel_m is None or points.shape[0] == 0:
        return points, np.arange(points.shape[0], dtype=np.int64)
    ijk = np.floor(points / voxel_m).astype(np.int64)
    _, first, inverse = np.unique(ijk, axis=0, return_index=True, return_inverse=True)
    return points[first], np.asarray(inverse, dtype=np.int64).reshape(-1)


def _fuse(
    cloud: PointCloud, thermal: Labels | None, acoustic: Labels | None, cfg: FusionConfig
) -> FusionResult:
    def values(labels: Labels | None) -> ModalityValues | None:
        if labels is None:
            return None
        return ModalityValues(labels.max, labels.mean, labels.count, labels.frame_of_max)

    return fuse(
        cloud.positions,
        thermal=values(thermal),
        acoustic=values(acoustic),
        acoustic_views=acoustic.views if acoustic is not None else (),
        config=cfg,
    )


def _write_map(staging: Path, cloud: PointCloud, fused: FusionResult) -> None:
    fields = {k: v for k, v in cloud.fields.items() if k not in fused.fields}
    fields.update(fused.fields)
    write_point_cloud(staging / "map.ply", PointCloud(cloud.positions, fields))
    for name in ("trajectory.tum", "quality.json"):
        (staging / "mapping" / name).replace(staging / name)


def _write_findings(staging: Path, fused: FusionResult) -> None:
    write_findings(staging, fused.to_json())


def _write_config(staging: Path, cfg: InspectConfig, mapping: MapJobConfig) -> None:
    resolved = cfg.model_copy(update={"mapping": mapping})
    save_yaml(
        staging / "config.resolved.yaml",
        resolved.model_dump(mode="json"),
        header="# anomap inspect: the configuration this inspection ran with, defaults filled in",
    )


def _write_manifest(
    staging: Path,
    recording_path: Path | str,
    rig: Rig | Path | str,
    rig_model: Rig,
    mapped: MappingResult,
    fused: FusionResult,
    dropped: DroppedFrames,
) -> None:
    """inspection.json and the rig's copy: the recording's span on the trajectory's clock, the
    number of findings and the dropped frames (io.manifest reads no stage results)."""
    stamps = np.asarray(mapped.trajectory.stamps_ns, dtype=np.int64)
    write_manifest(
        staging,
        recording_path,
        rig,
        rig_model,
        start_ns=int(stamps[0]) if stamps.size else 0,
        end_ns=int(stamps[-1]) if stamps.size else 0,
        duration_s=float(mapped.recording_duration_s),
        findings=len(fused.findings),
        dropped_frames=dropped,
    )


def _change_thumbnails(change: ChangeOutcome) -> dict[int, list[ReportImage]]:
    """The before/after thumbnails of each change finding (by id), from its captures."""
    return {
        fid: before_after_thumbnails(v.views, modality=v.modality)
        for fid, v in change.views.items()
    }


def _report(
    staging: Path,
    recording: Recording,
    cloud: PointCloud,
    mapped: MappingResult,
    fused: FusionResult,
    thermal: Labels | None,
    acoustic: Labels | None,
    cfg: InspectConfig,
    clock: StepClock,
    started: float,
    change: ChangeOutcome | None = None,
    dropped: DroppedFrames | None = None,
) -> Path:
    thumbs = {} if change is None else _change_thumbnails(change)
    sections = () if change is None else change.sections
    return build_report(
        staging / "report.html",
        recording=recording,
        points=cloud.positions,
        fused=fused,
        trajectory=mapped.trajectory,
        labels={m.modality: m for m in (thermal, acoustic) if m is not None},
        config=cfg.report,
        summary=[
            ("recording", str(getattr(recording, "path", ""))),
            ("recording duration", f"{mapped.recording_duration_s:.1f} s"),
            ("map points", f"{len(cloud)}"),
            ("poses", f"{len(mapped.trajectory)} ({mapped.quality['run']['poses']})"),
            ("stage seconds", ", ".join(f"{k} {v:.1f}" for k, v in clock.laps.items())),
            ("processing so far", f"{time.perf_counter() - started:.1f} s"),
        ],
        extra_thumbnails=thumbs,
        sections=sections,
        dropped_frames=dropped.to_json() if dropped is not None else (),
    )
