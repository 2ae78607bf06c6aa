"""What ``anomap info`` reports: a recording's topics (and a rig resolved on it), or a point
cloud's fields. Orchestration only: readers and the rig resolver do the work."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from anomap.core.pointcloud import PointCloud
from anomap.core.recording import ProgressCallback
from anomap.core.transforms import translation_quat_from_T
from anomap.errors import DamagedRecordingWarning
from anomap.io.pointcloud import POINT_CLOUD_FORMATS, read_point_cloud
from anomap.io.recording import open_recording
from anomap.io.recording.summary import RecordingSummary, summarize_recording
from anomap.rig.model import load_rig
from anomap.rig.resolution import RigResolution, SensorResolution, resolve_rig


def _camera_text(sensor: SensorResolution) -> tuple[str | None, dict[str, Any] | None]:
    cam = sensor.camera
    if cam is None:
        return None, None
    params = {k: v for k, v in vars_of(cam).items() if isinstance(v, int | float | str | tuple)}
    model = type(cam).__name__
    fx = params.get("fx")
    fy = params.get("fy")
    text = f"{model} {cam.width}x{cam.height}"
    if fx is not None and fy is not None:
        text += f" fx={fx:.1f} fy={fy:.1f}"
    dist = params.get("distortion_model")
    if dist and dist != "none":
        text += f" {dist}"
    text += f" ({sensor.camera_source})"
    return text, {"model": model, **params, "source": sensor.camera_source}


def vars_of(obj: object) -> dict[str, Any]:
    """Fields of a dataclass (slots or not) as a dict."""
    import dataclasses

    if dataclasses.is_dataclass(obj):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    return dict(getattr(obj, "__dict__", {}))


def _extrinsics_text(sensor: SensorResolution) -> tuple[str | None, dict[str, Any] | None]:
    T = sensor.T_base_sensor
    if T is None:
        return None, None

    t, q = translation_quat_from_T(T)
    text = (
        f"t=[{t[0]:.3f} {t[1]:.3f} {t[2]:.3f}] q=[{q[0]:.3f} {q[1]:.3f} {q[2]:.3f} {q[3]:.3f}]"
        f" ({sensor.extrinsics_source})"
    )
    return text, {
        "translation": [float(v) for v in t],
        "rotation_xyzw": [float(v) for v in q],
        "T_base_sensor": T.tolist(),
        "source": sensor.extrinsics_source,
    }


@dataclass(frozen=True, slots=True)
class RecordingReport:
    """``anomap info`` on a recording."""

    summary: RecordingSummary
    rig: RigResolution | None

    @property
    def damaged(self) -> bool:
        return self.summary.damage is not None

    def damage_line(self) -> str:
        d = self.summary.damage
        if d is None:
            return ""
        # the reason already names the file and says it is damaged
        return (
            f"{d.reason}; read {d.messages_read} messages up to log time "
            f"{d.last_good_stamp_ns / 1e9:.3f} s, the rest is lost; re-record or repair the file "
            "(rosbag reindex / ros2 bag reindex) if more is needed"
        )

    def errors(self) -> list[str]:
        return [p.message for _, p in self.rig.errors] if self.rig else []

    def text(self) -> str:
        """The command's printed text: the tables of ``report_text``."""
        return report_text(self.to_json())

    def to_json(self) -> dict[str, Any]:
        s = self.summary
        data: dict[str, Any] = {
            "kind": "recording",
            "path": str(s.path),
            "format": s.format,
            "size_bytes": s.size_bytes,
            "message_count": s.message_count,
            "start_ns": s.start_ns,
            "end_ns": s.end_ns,
            "duration_s": (s.end_ns - s.start_ns) / 1e9,
            "topics": [
                {
                    "name": t.name,
                    "msgtype": t.msgtype,
                    "count": t.count,
                    "index_count": t.index_count,
                    "rate_hz": t.rate_hz,
                    "first_stamp_ns": t.first_stamp_ns,
                    "last_stamp_ns": t.last_stamp_ns,
                    "first_stamp_s": t.first_stamp_ns / 1e9,
                    "last_stamp_s": t.last_stamp_ns / 1e9,
                    "size_bytes": t.size_bytes,
                    "stamps_from_header": t.stamps_from_header,
                    "log_delay_s": t.log_delay_s,
                    "backward_jumps": t.backward_jumps,
                }
                for t in s.topics
            ],
            "damage": None,
        }
        if s.damage is not None:
            data["damage"] = {
                "reason": s.damage.reason,
                "last_good_stamp_ns": s.damage.last_good_stamp_ns,
                "messages_read": s.damage.messages_read,
            }
        if self.rig is not None:
            sensors = []
            for sensor in self.rig.sensors:
                cam_text, cam = _camera_text(sensor)
                ext_text, ext = _extrinsics_text(sensor)
                sensors.append(
                    {
                        "name": sensor.name,
                        "kind": sensor.kind,
                        "topic": sensor.topic,
                        "found": sensor.found,
                        "msgtype": sensor.msgtype,
                        "count": sensor.count,
                        "frame_id": sensor.frame_id,
                        "encoding": sensor.encoding,
                        "image_size": sensor.image_size,
                        "intrinsics": cam,
                        "intrinsics_text": cam_text,
                        "extrinsics": ext,
                        "extrinsics_text": ext_text,
                        "problems": [
                            {"severity": p.severity, "message": p.message} for p in sensor.problems
                        ],
                    }
                )
            data["rig"] = {
                "base_frame": self.rig.base_frame,
                "frames": list(self.rig.frames),
                "sensors": sensors,
                "problems": [
                    {"sensor": name, "severity": p.severity, "message": p.message}
                    for name, p in [*self.rig.errors, *self.rig.missing]
                ],
            }
        return data


@dataclass(frozen=True, slots=True)
class PointCloudReport:
    """``anomap info`` on a point-cloud file."""

    path: Path
    cloud: PointCloud
    damaged: bool = False

    def errors(self) -> list[str]:
        return []

    def damage_line(self) -> str:
        return ""

    def text(self) -> str:
        """The command's printed text: the tables of ``report_text``."""
        return report_text(self.to_json())

    def to_json(self) -> dict[str, Any]:
        def stats(name: str, values: np.ndarray) -> dict[str, Any]:
            finite = values[np.isfinite(values)] if values.dtype.kind == "f" else values
            return {
                "name": name,
                "dtype": str(values.dtype),
                "shape": list(values.shape[1:]),
                "min": float(finite.min()) if finite.size else float("nan"),
                "max": float(finite.max()) if finite.size else float("nan"),
            }

        fields = [stats(axis, self.cloud.positions[:, i]) for i, axis in enumerate("xyz")]
        fields += [stats(name, values) for name, values in self.cloud.fields.items()]
        return {
            "kind": "point_cloud",
            "path": str(self.path),
            "points": len(self.cloud),
            "fields": fields,
        }


def report_text(data: dict[str, Any]) -> str:
    """What ``anomap info`` prints for a report's ``to_json()``: tables, 240 columns wide (every
    cell whole, for a file or a pager)."""
    import io

    from rich.console import Console
    from rich.table import Table

    buffer = io.StringIO()
    console = Console(file=buffer, highlight=False, width=240)
    if data["kind"] == "point_cloud":
        console.print(f"[bold]{data['path']}[/]  point cloud, {data['points']} points")
        table = Table("field", "dtype", "shape", "min", "max")
        for f in data["fields"]:
            table.add_row(
                f["name"], f["dtype"], str(f["shape"]), f"{f['min']:.6g}", f"{f['max']:.6g}"
            )
        console.print(table)
        return buffer.getvalue()
    size_mb = data["size_bytes"] / 1e6
    console.print(
        f"[bold]{data['path']}[/]  {data['format']}, {size_mb:.1f} MB, "
        f"{data['message_count']} messages, {data['duration_s']:.2f} s"
    )
    table = Table("topic", "type", "count", "rate Hz", "start (s)", "end (s)", "stamps")
    for t in data["topics"]:
        count = str(t["count"])
        if t["count"] != t["index_count"]:
            count += f" of {t['index_count']}"
        table.add_row(
            t["name"],
            t["msgtype"],
            count,
            f"{t['rate_hz']:.2f}",
            f"{t['first_stamp_s']:.3f}",
            f"{t['last_stamp_s']:.3f}",
            "header" if t["stamps_from_header"] else "log",
        )
    console.print(table)
    rig = data.get("rig")
    if rig:
        console.print(f"[bold]rig[/]  base frame {rig['base_frame']}")
        table = Table(
            "sensor", "kind", "topic", "count", "frame", "intrinsics", "extrinsics (to base)"
        )
        for s in rig["sensors"]:
            table.add_row(
                s["name"],
                s["kind"],
                s["topic"] if s["found"] else f"[red]{s['topic']} (absent)[/]",
                str(s["count"]),
                s["frame_id"] or "-",
                s["intrinsics_text"] or "-",
                s["extrinsics_text"] or "-",
            )
        console.print(table)
        for p in rig["problems"]:
            style = "red" if p["severity"] == "error" else "yellow"
            console.print(f"[{style}]{p['severity']}[/]: {p['message']}")
    # a damaged recording is said once, by the warning after the report
    return buffer.getvalue()


def describe_path(
    path: Path | str,
    *,
    rig_path: Path | str | None = None,
    progress: ProgressCallback | None = None,
) -> RecordingReport | PointCloudReport:
    """Everything ``anomap info`` prints about ``path`` (and the rig at ``rig_path``)."""

    path = Path(path)
    suffixes = {s for fmt in POINT_CLOUD_FORMATS.values() for s in fmt.suffixes}
    # any non-folder (a FIFO, a device) goes to the cloud reader, which says why it refuses it
    if path.exists() and not path.is_dir() and path.suffix.lower() in suffixes:
        return PointCloudReport(path, read_point_cloud(path))
    # validate the rig before a long scan, so a typo fails in a second
    rig = load_rig(rig_path) if rig_path is not None else None
    with open_recording(path) as recording, warnings.catch_warnings():
        # the report carries the damage (damage_line, "damage" in JSON): the reader's own
        # warning would say it a second time
        warnings.simplefilter("ignore", DamagedRecordingWarning)
        # 1. every topic's count, rate and sensor-time range (one stamp pass)
        summary = summarize_recording(recording, progress=progress)
        # 2. the rig's sensors, camera models and extrinsics (reads only what it needs)
        resolution = resolve_rig(recording, rig) if rig is not None else None
    return RecordingReport(summary, resolution)
