"""findings.json and findings.csv: the fusion stage's findings, for later tools (docs/findings.md).

``findings.json`` holds ``schema_version``, ``findings`` (one record per place on the asset with
an alarm or a warning), ``reflections`` (acoustic reflections: reported, never findings),
``acoustic_sources`` (triangulated direct sources) and, optionally, ``alarm_levels``, ``config``
and any other top-level keys a producer adds. ``findings.csv`` is one row per finding, for a
spreadsheet. Both are written atomically (a reader never sees half a file) and the JSON is
validated against the documented schema on write and on read.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from anomap.core.findings import finding_object_id
from anomap.errors import FormatError, InputError
from anomap.io.atomic import atomic_write_text

SCHEMA_VERSION = 1
FINDINGS_JSON = "findings.json"
FINDINGS_CSV = "findings.csv"

Modality = Literal["thermal", "acoustic"]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]


class _Record(BaseModel):
    # unknown keys are kept: a newer writer may add fields an older reader does not know
    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)


class ExtentRecord(_Record):
    center: Vec3
    axes: tuple[Vec3, Vec3, Vec3]
    size_m: Vec3
    corners: list[Vec3] = Field(min_length=8, max_length=8)


class SourceRecord(_Record):
    id: int
    kind: Literal["direct", "reflection"]
    position: Vec3
    frames: list[int]
    views: int = Field(ge=0)
    peak_db: Finite
    residual_rms_deg: Finite
    residual_max_deg: Finite
    parallax_deg: Finite
    blocked_fraction: Finite = Field(ge=0, le=1)
    position_sigma_m: float = Field(ge=0)


class FindingRecord(_Record):
    id: int = Field(ge=1)
    # optional (schema_version 1 files before it have none; core.findings.finding_kind infers it)
    kind: Literal["alarm", "defect", "change"] | None = None
    level: Literal["alarm", "warning"]
    modalities: list[Modality]
    center: Vec3
    extent: ExtentRecord
    peak: dict[Modality, Finite]
    mean: dict[Modality, Finite]
    unit: dict[Modality, str]
    location: dict[Modality, Vec3]
    peak_position: dict[Modality, Vec3]
    peak_frame: dict[Modality, int | None]
    points: dict[Modality, int]
    views: dict[Modality, int]
    frames: dict[Modality, list[int]]
    point_count: int = Field(ge=0)
    area_m2: Finite = Field(ge=0)
    area_method: str
    low_confidence: bool
    confidence_notes: list[str] = []
    contrast_c: Finite | None = None
    surroundings_c: Finite | None = None
    acoustic_source: SourceRecord | None = None
    defect_class: str | None = None
    severity: str | None = None
    # optional: a change finding's object (before it, measurements["object_id"])
    object_id: int | None = None
    measurements: dict[str, Finite] = {}

    @model_validator(mode="after")
    def _per_modality(self) -> FindingRecord:
        if not self.modalities and self.defect_class is None:
            msg = f"finding {self.id}: no modalities and no defect_class (one of them is needed)"
            raise ValueError(msg)
        if self.kind == "alarm" and not self.modalities:
            msg = f"finding {self.id}: kind alarm with no modalities"
            raise ValueError(msg)
        if self.kind in ("defect", "change") and self.defect_class is None:
            msg = f"finding {self.id}: kind {self.kind} with no defect_class"
            raise ValueError(msg)
        if len(set(self.modalities)) != len(self.modalities):
            msg = f"finding {self.id}: modalities repeat: {self.modalities}"
            raise ValueError(msg)
        want = set(self.modalities)
        for name in (
            "peak",
            "mean",
            "unit",
            "location",
            "peak_position",
            "peak_frame",
            "points",
            "views",
            "frames",
        ):
            have = set(getattr(self, name))
            if have != want:
                msg = f"finding {self.id}: {name} has {sorted(have)}, modalities {sorted(want)}"
                raise ValueError(msg)
        return self


class ReflectionRecord(_Record):
    id: int = Field(ge=1)
    modalities: list[Modality] = ["acoustic"]
    position: Vec3
    surface_point: Vec3 | None = None
    plane_normal: Vec3 | None = None
    mirrored_position: Vec3 | None = None
    source_id: int | None = None
    finding_id: int | None = None
    frames: list[int]
    views: int = Field(ge=0)
    peak_db: Finite
    residual_rms_deg: Finite
    blocked_fraction: Finite = Field(ge=0, le=1)
    points_removed: int = Field(0, ge=0)


class FindingsFileRecord(_Record):
    schema_version: int = Field(ge=1)
    findings: list[FindingRecord]
    reflections: list[ReflectionRecord] = []
    acoustic_sources: list[SourceRecord] = []

    @model_validator(mode="after")
    def _unique_ids(self) -> FindingsFileRecord:
        ids = [f.id for f in self.findings]
        if len(set(ids)) != len(ids):
            msg = f"finding ids repeat: {sorted(ids)}"
            raise ValueError(msg)
        return self


@dataclass(frozen=True)
class FindingsDocument:
    """A findings.json read back: the records as JSON dicts (``Finding.from_json`` of
    anomap.core.findings and ``Reflection.from_json`` turn them into records), validated against
    the schema.

    extra: the other top-level keys (``alarm_levels``, ``config``, a producer's own).
    """

    path: Path
    schema_version: int
    findings: tuple[dict[str, Any], ...]
    reflections: tuple[dict[str, Any], ...]
    acoustic_sources: tuple[dict[str, Any], ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)


def _first_error(err: ValidationError) -> str:
    e = err.errors()[0]
    where = ".".join(str(x) for x in e["loc"]) or "(top level)"
    return f"{where}: {e['msg']}"


def _validate(doc: Mapping[str, Any], what: str) -> FindingsFileRecord:
    try:
        return FindingsFileRecord.model_validate(doc)
    except ValidationError as err:
        msg = f"{what} is not a valid findings document ({_first_error(err)}); see docs/findings.md"
        raise FormatError(msg) from err


def findings_paths(path: Path | str) -> tuple[Path, Path]:
    """(findings.json, findings.csv) for an output folder, or for a ``.json`` path (the CSV
    beside it with the same stem)."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        return p, p.with_suffix(".csv")
    return p / FINDINGS_JSON, p / FINDINGS_CSV


#: The measurements of defect and change findings that findings.csv shows, one column each
#: (then the change findings' ``object_id``).
MEASUREMENT_COLUMNS: tuple[str, ...] = (
    "length_m",
    "depth_m",
    "volume_m3",
    "box_width_m",
    "box_length_m",
    "displacement_mm",
    "delta_t_c",
    "probability",
)

CSV_COLUMNS: tuple[str, ...] = (
    "id",
    "level",
    "modalities",
    "center_x_m",
    "center_y_m",
    "center_z_m",
    "size_1_m",
    "size_2_m",
    "size_3_m",
    "area_m2",
    "point_count",
    "thermal_peak_c",
    "thermal_mean_c",
    "thermal_views",
    "acoustic_peak_db",
    "acoustic_mean_db",
    "acoustic_views",
    "contrast_c",
    "low_confidence",
    "thermal_frames",
    "acoustic_frames",
    "defect_class",
    "severity",
    *MEASUREMENT_COLUMNS,
    "object_id",
)


def _num(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else ""
    return str(v)


def findings_csv(findings: Sequence[Mapping[str, Any]]) -> str:
    """The CSV text of findings.json's ``findings`` records: :data:`CSV_COLUMNS`, one row each
    (modalities and frames joined by ``;``, empty cells for what a finding does not have)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for f in findings:
        center, size = f["center"], f["extent"]["size_m"]
        peak, mean, views, frames = f["peak"], f["mean"], f["views"], f["frames"]
        writer.writerow(
            [
                _num(f["id"]),
                f["level"],
                ";".join(f["modalities"]),
                *(_num(float(c)) for c in center),
                *(_num(float(s)) for s in size),
                _num(float(f["area_m2"])),
                _num(f["point_count"]),
                _num(peak.get("thermal")),
                _num(mean.get("thermal")),
                _num(views.get("thermal")),
                _num(peak.get("acoustic")),
                _num(mean.get("acoustic")),
                _num(views.get("acoustic")),
                _num(f.get("contrast_c")),
                _num(bool(f["low_confidence"])),
                ";".join(str(x) for x in frames.get("thermal", [])),
                ";".join(str(x) for x in frames.get("acoustic", [])),
                f.get("defect_class") or "",
                f.get("severity") or "",
                *(_num((f.get("measurements") or {}).get(k)) for k in MEASUREMENT_COLUMNS),
                _num(finding_object_id(f)),
            ]
        )
    return buf.getvalue()


def write_findings(path: Path | str, document: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write ``document`` (e.g. ``FusionResult.to_json()``) as findings.json and findings.csv.

    path: an output folder (both files go in it) or a ``.json`` file (the CSV beside it).
    ``schema_version`` is set to :data:`SCHEMA_VERSION`. The document is validated first: a
    malformed one raises FormatError and writes nothing. Returns the two paths.
    """
    json_path, csv_path = findings_paths(path)
    doc = {"schema_version": SCHEMA_VERSION, **dict(document)}
    doc["schema_version"] = SCHEMA_VERSION
    _validate(doc, "the findings to write")
    try:
        text = json.dumps(doc, indent=2, allow_nan=False)
    except (TypeError, ValueError, OverflowError) as err:
        msg = f"findings document is not plain JSON ({err}); convert arrays with .tolist()"
        raise FormatError(msg) from err
    atomic_write_text(json_path, text + "\n")
    atomic_write_text(csv_path, findings_csv(doc["findings"]))
    return json_path, csv_path


def read_findings(path: Path | str) -> FindingsDocument:
    """Read and validate a findings.json (or the one in an output folder ``path``).

    Raises InputError when it is missing, FormatError when it is not JSON, not a findings
    document, or written by a newer anomap (a larger ``schema_version``).
    """
    json_path, _ = findings_paths(path)
    if not json_path.is_file():
        msg = (
            f"{json_path} does not exist; pass an inspection's output folder (with "
            f"{FINDINGS_JSON}) or the file itself"
        )
        raise InputError(msg)
    try:
        raw = json.loads(json_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        msg = f"{json_path} is not readable JSON ({err}); rewrite it with anomap"
        raise FormatError(msg) from err
    if not isinstance(raw, dict):
        msg = f"{json_path}: a findings document is a JSON object, not {type(raw).__name__}"
        raise FormatError(msg)
    version = raw.get("schema_version")
    if isinstance(version, int) and version > SCHEMA_VERSION:
        msg = (
            f"{json_path} has schema_version {version}, this anomap reads up to "
            f"{SCHEMA_VERSION}; upgrade anomap"
        )
        raise FormatError(msg)
    checked = _validate(raw, str(json_path))
    known = {"schema_version", "findings", "reflections", "acoustic_sources"}
    return FindingsDocument(
        path=json_path,
        schema_version=checked.schema_version,
        findings=tuple(raw["findings"]),
        reflections=tuple(raw.get("reflections", [])),
        acoustic_sources=tuple(raw.get("acoustic_sources", [])),
        extra={k: v for k, v in raw.items() if k not in known},
    )


def read_findings_csv(path: Path | str) -> list[dict[str, str]]:
    """The rows of a findings.csv (or the one in folder ``path``) as dicts of strings."""
    _, csv_path = findings_paths(path)
    if not csv_path.is_file():
        msg = f"{csv_path} does not exist; write it with anomap (write_findings)"
        raise InputError(msg)
    with csv_path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if rows and set(rows[0]) != set(CSV_COLUMNS):
        msg = f"{csv_path} does not have the findings.csv columns ({', '.join(CSV_COLUMNS)})"
        raise FormatError(msg)
    return rows
