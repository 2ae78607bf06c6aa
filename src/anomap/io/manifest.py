"""inspection.json: what an ``anomap inspect`` output folder is an inspection of
(docs/change-in-inspect.md), so that a later inspection (``--baseline``) or ``anomap history``
can find its recording, rig and time.

``{"schema_version": 1, "recording", "rig", "rig_copy": "rig.yaml", "recording_start_ns",
"recording_end_ns", "recording_duration_s", "anomap_version", "ran_utc", "findings",
"dropped_frames"}``; ``dropped_frames`` lists the unusable images left out,
``[{"topic", "reason", "frames", "of"}]`` (anomap.io.frame_check; empty when none were).
"""

from __future__ import annotations

import datetime as dt
import json
import shutil
from pathlib import Path
from typing import Any

from anomap import __version__
from anomap.errors import InputError
from anomap.io.frame_check import DroppedFrames
from anomap.io.jsonfile import write_json
from anomap.io.yamlfile import save_yaml
from anomap.rig.model import Rig

#: The inspection manifest's file name and schema.
MANIFEST_FILE = "inspection.json"
MANIFEST_SCHEMA_VERSION = 1


def write_manifest(
    staging: Path,
    recording_path: Path | str,
    rig: Rig | Path | str,
    rig_model: Rig,
    *,
    start_ns: int,
    end_ns: int,
    duration_s: float,
    findings: int,
    dropped_frames: DroppedFrames | None = None,
) -> None:
    """``inspection.json`` and a copy of the rig (``rig.yaml``): the folder says what it is an
    inspection of, so that a later inspection can compare itself with it. start_ns, end_ns:
    the recording's first and last pose stamps (0 when none); duration_s: the recording's
    duration; findings: how many the inspection found; dropped_frames: the run's unusable
    images, if any."""
    rig_path = None
    if isinstance(rig, Rig):
        save_yaml(
            staging / "rig.yaml",
            rig_model.to_yaml_dict(),
            header="# anomap inspect: the rig this inspection ran with",
        )
    else:
        rig_path = str(Path(rig).resolve())
        shutil.copyfile(rig, staging / "rig.yaml")
    manifest = {
        "schema_version": MANIFEST_SCHEMA_VERSION,
        "recording": str(Path(recording_path).resolve()),
        "rig": rig_path,
        "rig_copy": "rig.yaml",
        "recording_start_ns": int(start_ns),
        "recording_end_ns": int(end_ns),
        "recording_duration_s": float(duration_s),
        "anomap_version": __version__,
        "ran_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "findings": int(findings),
        "dropped_frames": dropped_frames.to_json() if dropped_frames is not None else [],
    }
    write_json(staging / MANIFEST_FILE, manifest)


def read_manifest(out_dir: Path | str, *, option: str = "--baseline") -> dict[str, Any]:
    """The inspection.json of an ``anomap inspect`` output folder, its recording checked to
    exist. Raises InputError naming what is missing."""
    folder = Path(out_dir)
    path = folder / MANIFEST_FILE
    if not path.is_file():
        what = "does not exist" if not folder.exists() else f"has no {MANIFEST_FILE}"
        msg = (
            f"{f'{option} {folder}'.strip()} {what}: give the output folder of an earlier "
            "`anomap inspect` (re-run it with this anomap to write the manifest)"
        )
        raise InputError(msg)
    try:
        data = json.loads(path.read_text())
        version = int(data["schema_version"])
        data["recording"] = str(data["recording"])
    except (ValueError, KeyError, TypeError, OverflowError) as err:
        msg = f"{path} is not an anomap inspection manifest ({err}); re-run that inspection"
        raise InputError(msg) from err
    if version != MANIFEST_SCHEMA_VERSION:
        msg = f"{path} is schema_version {version}; this anomap reads {MANIFEST_SCHEMA_VERSION}"
        raise InputError(msg)
    return dict(data)
