"""``anomap inspect --baseline``: this inspection against earlier ones of the same site
(STF-Inspector; docs/change-in-inspect.md).

For a capture recording (RGB-D + thermal stop-and-capture) every object is compared with the
baselines' (anomap.change.extract: percentile distance D, Eq. 8; relative ΔT, Fig. 9; the mean
over baselines, Eq. 5) and decided by threshold rules or a trained model
(``anomap change train``); changed objects become findings (kind ``change``, ``defect_class``
deformation, leakage or foreign_object, the ``object_id``, ``displacement_mm``/``delta_t_c``
measurements and before/after thumbnails). For any recording with a map, the whole map is
compared with the first baseline's (aligned, C2C + M3C2: ``change_map.ply``). ``changes.json``
keeps every compared object for ``anomap history``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from anomap.change.associate import vote_evidence
from anomap.change.capture import read_captures
from anomap.change.config import ChangeConfig
from anomap.change.extract import prepare_inspection, sample_features
from anomap.change.features import density_corrected, subsample
from anomap.change.model import decide, load_model
from anomap.change.sitemap import change_map_summary, site_change_map, write_change_map
from anomap.config.base import StageModel
from anomap.core.findings import Finding, pca_box
from anomap.core.pointcloud import PointCloud
from anomap.core.transforms import invert_T, transform_points
from anomap.errors import AlignmentError, DataQualityWarning, InputError
from anomap.inputs import first_repeat
from anomap.io.jsonfile import write_json
from anomap.io.manifest import read_manifest
from anomap.io.pointcloud import read_point_cloud
from anomap.io.recording import open_recording
from anomap.mapping.align import align_clouds
from anomap.rig.model import Rig, load_rig
from anomap.rig.resolution import resolve_rig

if TYPE_CHECKING:
    from anomap.change.extract import ObjectData


class ChangeInspectConfig(StageModel):
    """Change against earlier inspections of the same site (STF-Inspector;
    docs/change-in-inspect.md): each object of a capture recording compared with the
    baselines' (percentile distance D, Eq. 8; relative ΔT, Fig. 9; mean over baselines, Eq. 5),
    and the whole map against the first baseline's map (C2C + M3C2)."""

    baselines: tuple[Path, ...] = ()
    """Earlier ``anomap inspect`` output folders of the same site (``--baseline``, repeatable;
    each found through its inspection.json). Empty: no change detection."""
    model_path: Path | None = None
    """A model of ``anomap change train`` (``--change-model``); None: the threshold rules
    below decide."""
    masks: Literal["auto", "truth", "none"] = "auto"
    """Object masks of the captures: ``truth`` (the simulator's ``truth/`` beside the
    recording), ``none`` (the geometric segmenter of anomap.change.segment); ``auto``: truth
    when the recording has a ``truth/`` folder beside it, else geometric."""
    detection: ChangeConfig = Field(default_factory=ChangeConfig)
    """The change stages' settings (anomap.change.config.ChangeConfig: captures, segmenter,
    association, features, classifier)."""
    min_displacement_m: float = Field(0.005, gt=0)
    """Rule: an object whose percentile distance D (Eq. 8), less what sampling alone gives
    (``density_corrected``), averaged over the baselines (Eq. 5), exceeds this has moved or
    deformed. The seed's smallest displacements are 10-20 mm (Sec. 2.2); a member shifted
    partly along its own surface moves D by about half its shift, so 5 mm (ours; fault-free
    simulated plenum inspections give 0 mm on every judged object)."""
    max_delta_t_c: float = Field(-1.0, lt=0)
    """Rule: an object whose relative ΔT (object minus its ring, test minus baseline, Fig. 9;
    mean over baselines) is below this is wet. 20 NETD of the Lepton 3.5 (50 mK, Table 1);
    ours: fault-free simulated plenum inspections reach -0.8 °C (view-dependent ring
    contents), a saturated leak -3 to -4 °C."""
    max_spot_delta_t_c: float = Field(-0.15, lt=0)
    """Rule, with ``max_delta_t_c``: the object's coldest spot must also have cooled against
    the same 3D spot in the baselines (spot contrast, change.features; ours) by at least this,
    3 NETD (``FeatureConfig.netd_factor``): a wet patch is a local cold spot, whereas the ring
    of a chilled pipe changes with the view and the pipe itself does not (simulated plenum: a
    chilled pipe at -1.7 °C relative, -0.07 °C spot; a saturated leak -2.8 / -1.1 °C). Objects
    without a spot value are judged on the relative ΔT alone."""
    foreign_min_points: int = Field(100, ge=1)
    """A test object with no match in any baseline, at least this many points, and whose
    place a baseline saw through (associate.vote_evidence) is a foreign object (ours)."""
    site_map: bool = True
    """Also the whole map against the first baseline's map.ply: aligned
    (anomap.mapping.align), C2C and M3C2 distances (change.sitemap) -> change_map.ply."""
    site_core_spacing_m: float = Field(0.05, ge=0)
    """M3C2 core points: one per this voxel (0: every map point); 5 cm keeps a room's map at
    a few ten thousand core points (ours)."""
    map_radius_m: float = Field(0.03, gt=0)
    """Map points this close to a changed object's points take its finding id (ours: 1.5
    map voxels)."""


class ChangeView(NamedTuple):
    """One capture of a change finding's object: ``when`` "before" (a baseline's) or "after"
    (this inspection's), the capture's stamp (ns), its (H, W) float values (°C or depth m) and
    the (H, W) bool outline of the object."""

    when: str
    stamp_ns: int
    values: NDArray[Any]
    outline: NDArray[np.bool_]


@dataclass(frozen=True)
class ChangeViews:
    """The before/after captures of a change finding (the report's thumbnails of it:
    anomap.report.thumbnails.before_after_thumbnails): thermal for a leak, depth otherwise."""

    modality: Literal["thermal", "depth"]
    views: tuple[ChangeView, ...]


@dataclass
class ChangeOutcome:
    """The change step's results beside the findings: per-object records (changes.json),
    the before/after captures per finding id, report sections, one-line notes for the CLI."""

    objects: list[dict[str, Any]] = field(default_factory=list)
    views: dict[int, ChangeViews] = field(default_factory=dict)
    sections: list[tuple[str, list[tuple[str, str]]]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    site_map: dict[str, Any] | None = None


@dataclass(frozen=True)
class _Inspection:
    """One inspection as the change step reads it (change.capture.read_captures): its
    recording, the rig it is read with, and the simulator's ``truth/`` beside the recording
    (None where there is none)."""

    recording: Path
    rig: Rig
    truth: Path | None


def _inspection(recording: Path, rig: Rig) -> _Inspection:
    rec = recording.resolve()
    truth = rec.parent / "truth"
    return _Inspection(rec, rig, truth if truth.is_dir() else None)


def baseline_sources(
    cc: ChangeInspectConfig, recording: Path | str | None = None
) -> list[tuple[Path, dict[str, Any]]]:
    """(folder, manifest) of each baseline, checked before anything runs: its manifest, its
    recording where the manifest says, the change model's file; and that no baseline is given
    twice or is an inspection of ``recording`` (the one being inspected)."""
    # a repeated baseline would count twice in the mean over baselines (Eq. 5)
    repeat = first_repeat(cc.baselines)
    if repeat is not None:
        i, j = repeat
        msg = (
            f"--baseline {cc.baselines[j]} is given twice (baselines {i + 1} and {j + 1}, the "
            "same folder); give each earlier inspection once"
        )
        raise InputError(msg)
    out = []
    for b in cc.baselines:
        manifest = read_manifest(b)
        if not Path(manifest["recording"]).exists():
            msg = (
                f"--baseline {b}: its recording {manifest['recording']} (inspection.json) is "
                "missing; put it back there or edit the path in inspection.json"
            )
            raise InputError(msg)
        if recording is not None and first_repeat([recording, manifest["recording"]]):
            # compared with itself, every object would come out unchanged
            msg = (
                f"--baseline {b} is an inspection of {recording}, the recording being "
                "inspected; give an earlier inspection of the site as the baseline"
            )
            raise InputError(msg)
        out.append((Path(b), manifest))
    if cc.model_path is not None and not Path(cc.model_path).is_file():
        msg = f"--change-model {cc.model_path} not found; train one with `anomap change train`"
        raise InputError(msg)
    return out


def compare_with_baselines(
    recording_path: Path | str,
    rig: Rig,
    staging: Path,
    cloud: Any,
    fused: Any,
    cc: ChangeInspectConfig,
    baselines: list[tuple[Path, dict[str, Any]]],
) -> tuple[Any, ChangeOutcome | None]:
    """The fusion result with change findings added (ids after the others) and the map's
    ``finding_id`` set on their points (``FusionResult.extended``); None when no baseline is
    given."""
    if not baselines:
        return fused, None
    outcome = ChangeOutcome()
    test = _inspection(Path(recording_path), rig)
    findings: list[Any] = []
    if _is_capture_recording(test):
        findings = _object_changes(test, baselines, cloud, fused, cc, outcome)
    else:
        outcome.notes.append("object change: not a capture recording (RGB-D + thermal stops)")
    if cc.site_map:
        _site_change(staging, cloud, baselines[0][0], cc, outcome)
    _write_changes(staging, outcome, baselines)
    if not findings:
        return fused, outcome
    return fused.extended(findings), outcome


def _is_capture_recording(inspection: _Inspection) -> bool:
    """Whether change.capture can read the recording: a depth and a thermal camera."""
    kinds = {s.kind for s in inspection.rig.sensors.values()}
    if not {"depth", "thermal"} <= kinds:
        return False
    with open_recording(inspection.recording) as recording:
        res = resolve_rig(recording, inspection.rig)
    found = {s.kind for s in res.sensors if s.found and s.count > 0}
    return {"depth", "thermal"} <= found


def _prepare(inspection: _Inspection, cfg: ChangeConfig, name: str) -> Any:

    masks = "truth" if cfg.segmenter.source == "imported" else "none"
    captures = read_captures(
        inspection.recording,
        inspection.rig,
        truth=inspection.truth,
        config=cfg.capture_settings,
        masks=masks,  # type: ignore[arg-type]
        global_alignment=cfg.association.global_alignment,
    )
    return prepare_inspection(captures, cfg, name=name)


def _detection_config(inspections: list[_Inspection], cc: ChangeInspectConfig) -> ChangeConfig:
    """The change settings with the segmenter the masks allow: imported truth masks only
    where every inspection has them (ids then agree across inspections)."""
    if cc.detection.segmenter.source == "onnx":
        return cc.detection  # the user's model segments every inspection alike
    truth = all(i.truth is not None for i in inspections)
    use_truth = cc.masks == "truth" or (cc.masks == "auto" and truth)
    source = "imported" if use_truth else "geometric"
    seg = cc.detection.segmenter.model_copy(update={"source": source})
    return cc.detection.model_copy(update={"segmenter": seg})


def _object_names(truth: Path | None) -> dict[int, str]:
    import json

    if truth is None or not (path := truth / "objects.json").is_file():
        return {}
    try:
        return {int(o["instance_id"]): str(o.get("name", "")) for o in json.loads(path.read_text())}
    except (ValueError, KeyError, TypeError):
        return {}


def _object_row(j: int, o: ObjectData, name: str, **values: Any) -> dict[str, Any]:
    """One object's row of the comparison (what findings and the history read): its id,
    class, name, size and centre, then ``values``."""
    return {
        "object_id": j,
        "label": o.label,
        "name": name,
        "points": int(o.points.shape[0]),
        "center": [float(x) for x in o.points.mean(axis=0)],
        **values,
    }


def _mean(values: list[float]) -> float:
    v = [x for x in values if np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def _object_changes(
    test_inspection: _Inspection,
    baselines: list[tuple[Path, dict[str, Any]]],
    cloud: Any,
    fused: Any,
    cc: ChangeInspectConfig,
    outcome: ChangeOutcome,
) -> list[Any]:
    """Each object of the test inspection against the baselines' (sample_features with its
    object comparisons), decided per object by the rules or the model; the change
    findings."""
    inspections = [
        _inspection(Path(m["recording"]), load_rig(out_b / "rig.yaml")) for out_b, m in baselines
    ]
    cfg = _detection_config([test_inspection, *inspections], cc)
    test = _prepare(test_inspection, cfg, "test")
    base = [_prepare(i, cfg, str(b)) for i, (b, _) in zip(inspections, baselines, strict=True)]
    sf = sample_features(test, base, cfg, keep_objects=True)
    fv = sf.features
    names = _object_names(test_inspection.truth)
    # per object, over the baselines (Eq. 5 averages over baselines)
    per: dict[int, dict[str, Any]] = {}
    for c in sf.objects:
        r = per.setdefault(c.test_id, {"D": [], "Dc": [], "T": [], "S": [], "matched": 0})
        r["matched"] += 1
        if c.judged and np.isfinite(c.distance_m) and c.baseline_id is not None:
            spacing = max(
                test.objects[c.test_id].spacing_m(),
                base[c.baseline].objects[c.baseline_id].spacing_m(),
            )
            r["D"].append(c.distance_m)
            r["Dc"].append(
                density_corrected(c.distance_m, spacing, percentile=cfg.features.percentile)
            )
        r["T"].append(float(c.delta_t_rel_c))
        r["S"].append(float(c.delta_t_spot_c))
    # foreign objects: matched in no baseline, and some baseline saw through their place
    ac = cfg.association
    unmatched = [
        j
        for j, o in test.objects.items()
        if j not in per and o.points.shape[0] >= cc.foreign_min_points
    ]
    foreign: set[int] = set()
    if unmatched:
        pts = [
            subsample(test.objects[j].points, max_points=ac.max_vote_points, seed=j)
            for j in unmatched
        ]
        absent = np.zeros(len(unmatched), dtype=np.int64)
        seen = np.zeros(len(unmatched), dtype=np.int64)
        for b, align in zip(base, sf.alignments, strict=True):
            votes, evidence = vote_evidence(
                pts,
                np.asarray(align.T_base_test, dtype=np.float64),
                b.captures,
                depth_tolerance_m=ac.depth_tolerance_m,
                min_vote_fraction=ac.min_vote_fraction,
                masks_without_depth=cfg.shared_ids,
            )
            for k, (v, e) in enumerate(zip(votes, evidence, strict=True)):
                seen[k] += int(e > 0)
                absent[k] += int(v is None and e > 0)
        # with one labeller's ids (truth masks) an id in none of the baselines' masks is new
        # where a baseline saw its place (as for η, anomap.change.extract); otherwise its
        # points must also find nothing there (saw through)
        known = set().union(*(b.present_ids for b in base)) if cfg.shared_ids else set()
        foreign = {
            j
            for k, j in enumerate(unmatched)
            if seen[k] > 0 and (j not in known if cfg.shared_ids else absent[k] == seen[k])
        }
    nan = float("nan")
    rows: dict[int, dict[str, Any]] = {}
    for j, r in per.items():
        rows[j] = _object_row(
            j,
            test.objects[j],
            names.get(j, ""),
            displacement_mm=1000.0 * _mean(r["D"]),
            displacement_corrected_mm=1000.0 * _mean(r["Dc"]),
            delta_t_c=_mean(r["T"]),
            delta_t_spot_c=_mean(r["S"]),
            judged=bool(r["D"]),
            baselines_matched=int(r["matched"]),
            classes=[],
        )
    for j in sorted(foreign):
        rows[j] = _object_row(
            j,
            test.objects[j],
            names.get(j, ""),
            displacement_mm=nan,
            displacement_corrected_mm=nan,
            delta_t_c=nan,
            delta_t_spot_c=nan,
            judged=False,
            baselines_matched=0,
            classes=["foreign_object"],
        )
    moved = [
        j
        for j, r in rows.items()
        if r["displacement_corrected_mm"] >= 1000.0 * cc.min_displacement_m
    ]
    wet = [
        j
        for j, r in rows.items()
        if r["delta_t_c"] <= cc.max_delta_t_c
        and not r["delta_t_spot_c"] > cc.max_spot_delta_t_c  # NaN: no spot to ask
    ]
    model_p: tuple[float, float] | None = None
    if cc.model_path is not None:
        model = load_model(cc.model_path)
        pr = model.predict_features([fv])[0]
        model_p = (float(pr[0]), float(pr[1]))
        probabilities = np.asarray(pr, dtype=np.float64)
        threshold = cfg.classifier.threshold
    else:
        probabilities = np.array([float(bool(moved or foreign)), float(bool(wet))])
        threshold = 0.5
    decision = decide(probabilities, fv, threshold=threshold, feature_config=cfg.features)
    # (object, class, confident) to report
    reports: list[tuple[int, str, bool]] = []

    def top(keys: list[int], key: str, sign: float) -> list[int]:
        finite = [j for j in keys if np.isfinite(rows[j][key])]
        return [max(finite, key=lambda j: sign * rows[j][key])] if finite else []

    if model_p is None:
        reports += [(j, "deformation", True) for j in moved]
        reports += [(j, "foreign_object", True) for j in sorted(foreign)]
        reports += [(j, "leakage", True) for j in wet]
    else:
        fault_d, fault_l = decision.deformation == "fault", decision.leakage == "fault"
        d_objs = moved or ([] if foreign else top(list(rows), "displacement_mm", 1.0))
        reports += [(j, "deformation", fault_d) for j in (d_objs if fault_d else moved)]
        reports += [(j, "foreign_object", fault_d) for j in sorted(foreign)]
        l_objs = wet or top(list(rows), "delta_t_c", -1.0)
        reports += [(j, "leakage", fault_l) for j in (l_objs if fault_l else wet)]
    for j, kind, _ in reports:
        rows[j]["classes"] = sorted({*rows[j]["classes"], kind})
    outcome.objects = [rows[j] for j in sorted(rows)]
    first_id = len(fused.findings) + 1
    findings = []
    for k, (j, kind, confident) in enumerate(reports):
        f = _change_finding(
            first_id + k, j, kind, confident, rows[j], test, cloud, cc, model_p, len(base)
        )
        findings.append(f)
        outcome.views[f.id] = _change_views(test, base, j, kind)
    fault_words = {"fault": "fault", "normal": "no fault", "undecidable": "undecidable"}
    rows_out = [
        ("baselines", ", ".join(str(b) for b, _ in baselines)),
        (
            "objects compared",
            f"{len(per)} ({sum(r['judged'] for r in rows.values())} judged geometrically)",
        ),
        (
            "deformation",
            fault_words[decision.deformation]
            + (
                f" (model p {model_p[0]:.2f})"
                if model_p
                else f" (D above {1000 * cc.min_displacement_m:.0f} mm: {len(moved)} objects)"
            ),
        ),
        ("foreign objects", str(len(foreign))),
        (
            "leakage",
            fault_words[decision.leakage]
            + (
                f" (model p {model_p[1]:.2f})"
                if model_p
                else f" (ΔT below {cc.max_delta_t_c:.1f} °C: {len(wet)} objects)"
            ),
        ),
        ("ambient vs baselines", f"ΔT_e {fv.delta_te_c:+.2f} °C, ΔH_e {fv.delta_he:+.3f}"),
        (
            "alignment to the baselines",
            ", ".join(f"{a.method} {'ok' if a.ok else 'not ok'}" for a in sf.alignments),
        ),
    ]
    outcome.sections.append(("Change against the baselines", rows_out))
    for fault, o in (("deformation", decision.deformation), ("leakage", decision.leakage)):
        if o == "undecidable":
            why = (
                "no object dense enough to judge geometrically"
                if fault == "deformation"
                else "the air is too humid for a wet surface to cool visibly, or nothing "
                "could be compared thermally"
            )
            outcome.notes.append(f"change: {fault} undecidable ({why})")
    return findings


def _change_finding(
    fid: int,
    object_id: int,
    kind: str,
    confident: bool,
    row: dict[str, Any],
    test: Any,
    cloud: Any,
    cc: ChangeInspectConfig,
    model_p: tuple[float, float] | None,
    n_baselines: int,
) -> Any:
    """A change finding: the object's points (map frame) give centre, box and the map points
    that take its id."""
    from scipy.spatial import cKDTree

    pts = test.objects[object_id].points
    box = pca_box(pts)
    dist, _ = cKDTree(pts).query(cloud.positions, distance_upper_bound=cc.map_radius_m)
    near = np.flatnonzero(np.isfinite(dist))
    measurements: dict[str, float] = {"baselines": float(n_baselines)}
    for key in ("displacement_mm", "displacement_corrected_mm", "delta_t_c", "delta_t_spot_c"):
        if np.isfinite(row[key]):
            measurements[key] = float(row[key])
    if model_p is not None:
        measurements["probability"] = model_p[1] if kind == "leakage" else model_p[0]
    who = f"object {object_id}" + (f" {row['name']!r}" if row["name"] else "")
    who += f" ({row['label']})" if row["label"] else ""
    notes = [who]
    if not confident:
        p = measurements.get("probability", float("nan"))
        notes.append(f"the rule flags it but the change model does not (p {p:.2f})")
    size = sorted(box.size_m, reverse=True)
    return Finding(
        id=fid,
        kind="change",
        level="alarm" if confident else "warning",
        modalities=(),
        center_m=box.center_m,
        extent=box,
        stats=(),
        area_m2=float(size[0] * size[1]),
        area_method="box",
        point_count=int(pts.shape[0]),
        low_confidence=not confident,
        confidence_notes=tuple(notes),
        defect_class=kind,
        object_id=int(object_id),
        measurements=measurements,
        point_indices=tuple(int(i) for i in near),
    )


def _best_capture(captures: list[Any], object_id: int) -> Any:
    best, count = None, 0
    for c in captures:
        if c.instance_mask is None:
            continue
        n = int(np.count_nonzero(c.instance_mask == object_id))
        if n > count:
            best, count = c, n
    return best


def _change_views(test: Any, base: list[Any], object_id: int, kind: str) -> ChangeViews:
    """Before (the first baseline's capture that saw the object most) and after (the test's),
    thermal for a leak, depth otherwise, with the object's outline."""
    thermal = kind == "leakage"
    after = _best_capture(test.captures, object_id)
    before = _best_capture(base[0].captures, object_id) if base else None
    outline_from_after = False
    if before is None and after is not None and base:
        # a new object: the baseline's capture at the same stop (the route repeats), with
        # this inspection's outline
        k = next(i for i, c in enumerate(test.captures) if c is after)
        same = base[0].captures[k] if k < len(base[0].captures) else None
        if same is not None and same.shape == after.shape:
            before, outline_from_after = same, True
    views = tuple(
        ChangeView(
            when,
            c.stamp_ns,
            np.asarray(c.thermal_c if thermal else c.depth_m),
            np.asarray((after if when == "before" and outline_from_after else c).instance_mask)
            == object_id,
        )
        for when, c in (("before", before), ("after", after))
        if c is not None
    )
    return ChangeViews("thermal" if thermal else "depth", views)


def _write_changes(
    staging: Path, outcome: ChangeOutcome, baselines: list[tuple[Path, dict[str, Any]]]
) -> None:
    """changes.json: every compared object's D, ΔT and verdict (what ``anomap history``
    trends), and the site change map's summary."""
    doc = {
        "schema_version": 1,
        "baselines": [str(Path(b).resolve()) for b, _ in baselines],
        "objects": outcome.objects,
        "site_map": outcome.site_map,
    }
    # NaN (an object no baseline measured) is written as null by write_json
    write_json(staging / "changes.json", doc, indent=1)


def _site_change(
    staging: Path, cloud: Any, baseline_out: Path, cc: ChangeInspectConfig, outcome: ChangeOutcome
) -> None:
    """change_map.ply: this map against the first baseline's, after aligning the two
    (identity first: maps of one site from recorded poses share a frame; then FPFH + RANSAC).
    A failed alignment skips it with a note."""
    import warnings

    ref_path = baseline_out / "map.ply"
    if not ref_path.is_file():
        outcome.notes.append(f"site change map skipped: {ref_path} is missing")
        return
    reference = read_point_cloud(ref_path)
    current = PointCloud(np.asarray(cloud.positions, dtype=np.float64), {})
    alignment = None
    for init in (np.eye(4), None):
        try:
            alignment = align_clouds(current, reference, T_target_source_init=init)
            break
        except AlignmentError:
            continue
    if alignment is None:
        msg = f"site change map skipped: this map does not align with {ref_path}"
        warnings.warn(msg, DataQualityWarning, stacklevel=2)
        outcome.notes.append(msg)
        return
    # the baseline's map into this inspection's frame: the change map lies on map.ply
    T_cur_ref = invert_T(alignment.T_target_source)
    ref_here = PointCloud(transform_points(T_cur_ref, reference.positions), {})
    change = site_change_map(
        ref_here,
        current,
        core_spacing_m=cc.site_core_spacing_m,
        registration_error_m=float(alignment.inlier_rmse_m),
    )
    write_change_map(staging / "change_map.ply", change)
    summary = change_map_summary(change)
    summary["alignment"] = {
        "fitness": float(alignment.fitness),
        "inlier_rmse_m": float(alignment.inlier_rmse_m),
        "translation_m": alignment.translation_m,
        "rotation_deg": alignment.rotation_deg,
    }
    outcome.site_map = summary
    med = summary["m3c2_median_abs_m"]
    p95 = summary["c2c_p95_m"]
    outcome.sections.append(
        (
            f"Site change map (change_map.ply, against {baseline_out})",
            [
                ("core points", f"{summary['points']} ({summary['m3c2_defined']} with M3C2)"),
                (
                    "significant change (M3C2 beyond its level of detection)",
                    f"{summary['significant']} points "
                    f"({100 * summary['significant_fraction']:.1f} %)",
                ),
                ("median |M3C2|", "-" if med is None else f"{1000 * med:.1f} mm"),
                ("C2C 95th percentile", "-" if p95 is None else f"{1000 * p95:.1f} mm"),
                (
                    "alignment",
                    f"fitness {alignment.fitness:.2f}, "
                    f"rmse {1000 * alignment.inlier_rmse_m:.1f} mm, "
                    f"{alignment.translation_m:.3f} m, {alignment.rotation_deg:.2f} deg",
                ),
            ],
        )
    )
