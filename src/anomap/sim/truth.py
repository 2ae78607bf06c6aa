"""Ground truth of a simulated inspection: what the scene was and what each sensor saw.

``DIR/truth/`` (formats in docs/simulator.md):

- ``trajectory.tum``: ``T_map_base`` at every sensor stamp (TUM, anomap.io.trajectory);
- ``objects.json``: one record per scene object (instance id, name, label, temperature,
  bounds, material);
- ``defects.json``, ``faults.json``: the scene's Defect and FaultTruth records;
- ``scene.json``: ambient conditions, surface patches, sound sources, the scene's metadata
  (its expected findings), the inspection state and the faults asked for;
- ``mesh.ply``: every object's triangles with a per-face ``instance_id`` (what LiDAR returns and
  depth pixels are checked against);
- ``masks/<sensor>/<stamp_ns>.png``: per-image instance masks, 16-bit PNG of instance ids;
- ``lidar_labels/<sensor>.npz``: per-point instance ids of every sweep, one member
  ``<stamp_ns>`` per sweep, in the order of the message's points;
- ``acoustic_peaks.json``: per acoustic image, the direct and reflected sound peaks.

Kernels turn scene records into JSON-ready data; :class:`TruthWriter` streams the per-message
truth to files while the recording is written (bounded memory on any duration).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.core.trajectory import Trajectory
from anomap.errors import InputError
from anomap.io.jsonfile import finite_or_none
from anomap.io.masks import read_instance_id_png
from anomap.io.trajectory import write_tum
from anomap.sim.scene import Scene

FloatArray = NDArray[np.float64]

#: Fixed zip member time: truth archives are the same bytes for the same inputs.
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


# ----------------------------------------------------------------------------------------------
# kernels: scene records -> JSON-ready data


def to_jsonable(value: Any) -> Any:
    """Plain JSON types from numpy arrays/scalars, tuples, dataclasses and mappings; non-finite
    floats become None (JSON has no NaN): anomap's one rule, ``io.jsonfile.finite_or_none``."""
    return finite_or_none(value)


def objects_records(scene: Scene) -> list[dict[str, Any]]:
    """One record per object: instance_id, name, label, temperature_c, bounds (min/max xyz, m),
    material (every Material field), triangle count."""
    out = []
    for obj in scene.objects:
        lo, hi = obj.bounds
        out.append(
            {
                "instance_id": obj.instance_id,
                "name": obj.name,
                "label": obj.label,
                "temperature_c": obj.temperature_c,
                "bounds": {"min": lo.tolist(), "max": hi.tolist()},
                "material": to_jsonable(obj.material),
                "triangles": len(obj.triangles),
            }
        )
    return out


def scene_record(
    scene: Scene, *, state: int, faults: Iterable[str], seed: int, scene_name: str
) -> dict[str, Any]:
    """Scene-level truth: ambient, reflected temperature, lamp, bounds, patches, sources and the
    builder's metadata (expected findings)."""
    return {
        "scene": scene_name,
        "name": scene.name,
        "seed": seed,
        "state": state,
        "faults_requested": list(faults),
        "ambient_temperature_c": scene.ambient_temperature_c,
        "ambient_humidity": scene.ambient_humidity,
        "reflected_temperature_c": scene.reflected_temperature_c,
        "lamp_rgb": list(scene.lamp_rgb),
        "bounds_m": to_jsonable(scene.bounds_m),
        "patches": to_jsonable(scene.patches),
        "sources": to_jsonable(scene.sources),
        "metadata": to_jsonable(scene.metadata),
    }


def mesh_ply_bytes(scene: Scene) -> bytes:
    """Every object's mesh as one binary little-endian PLY: float64 vertices, faces with an
    ``instance_id`` property (readable by Open3D, CloudCompare, MeshLab)."""
    vertices, faces, ids = [], [], []
    offset = 0
    for obj in scene.objects:
        v = np.asarray(obj.vertices, dtype=np.float64)
        f = np.asarray(obj.triangles, dtype=np.int64)
        vertices.append(v)
        faces.append(f + offset)
        ids.append(np.full(len(f), obj.instance_id, dtype=np.int32))
        offset += len(v)
    V = np.concatenate(vertices) if vertices else np.zeros((0, 3))
    F = np.concatenate(faces) if faces else np.zeros((0, 3), dtype=np.int64)
    ids_f = np.concatenate(ids) if ids else np.zeros(0, dtype=np.int32)
    header = "\n".join(
        [
            "ply",
            "format binary_little_endian 1.0",
            f"comment anomap simulator truth: scene {scene.name}, map frame, metres",
            f"element vertex {len(V)}",
            "property double x",
            "property double y",
            "property double z",
            f"element face {len(F)}",
            "property list uchar int vertex_indices",
            "property int instance_id",
            "end_header",
        ]
    )
    face_dtype = np.dtype([("n", "u1"), ("v", "<i4", (3,)), ("id", "<i4")])
    face_rows = np.zeros(len(F), dtype=face_dtype)
    face_rows["n"] = 3
    face_rows["v"] = F
    face_rows["id"] = ids_f
    return (header + "\n").encode("ascii") + V.astype("<f8").tobytes() + face_rows.tobytes()


def read_mesh_ply(path: Path | str) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int32]]:
    """Vertices (V, 3), triangles (F, 3) and per-face instance ids (F,) of a ``mesh.ply``
    written by :func:`mesh_ply_bytes`."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    n_v = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    n_f = int(next(h for h in header if h.startswith("element face")).split()[-1])
    V = np.frombuffer(data, dtype="<f8", count=3 * n_v, offset=end).reshape(n_v, 3)
    face_dtype = np.dtype([("n", "u1"), ("v", "<i4", (3,)), ("id", "<i4")])
    rows = np.frombuffer(data, dtype=face_dtype, count=n_f, offset=end + 24 * n_v)
    return V.astype(np.float64), rows["v"].astype(np.int64), rows["id"].astype(np.int32)


def mask_png_bytes(instance_id: NDArray[np.integer[Any]]) -> bytes:
    """A 16-bit single-channel PNG of instance ids (H, W); 0 is "nothing hit"."""
    import cv2

    ids = np.asarray(instance_id)
    if ids.ndim != 2:
        msg = f"an instance mask must be (H, W), got shape {ids.shape}"
        raise InputError(msg)
    if ids.size and (ids.min() < 0 or ids.max() > 65535):
        msg = "instance ids must be in 0..65535 to fit a 16-bit mask; renumber the scene"
        raise InputError(msg)
    ok, buf = cv2.imencode(".png", ids.astype(np.uint16))
    if not ok:  # pragma: no cover - cv2 fails only without PNG support
        msg = "OpenCV could not encode a PNG; reinstall opencv-python-headless"
        raise InputError(msg)
    return bytes(buf)


def read_mask(path: Path | str) -> NDArray[np.uint16]:
    """An instance mask written by :func:`mask_png_bytes`: (H, W) uint16
    (:func:`anomap.io.masks.read_instance_id_png`, the product's reader)."""
    return read_instance_id_png(path)


def _json_text(data: Any) -> str:
    return json.dumps(to_jsonable(data), indent=2) + "\n"


# ----------------------------------------------------------------------------------------------
# streaming writer


class TruthWriter:
    """Writes one inspection's ``truth/`` folder at ``root`` (inside the run's staging folder,
    so it needs no atomic renames of its own). Use :meth:`write_scene` once, the ``add_*``
    methods while messages are made, and :meth:`finish` at the end."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.root.mkdir(parents=True, exist_ok=False)
        self._stamps: set[int] = set()
        self._labels: dict[str, zipfile.ZipFile] = {}
        self._peaks: dict[str, list[dict[str, Any]]] = {}
        self._mask_dirs: set[str] = set()
        self.counts: dict[str, int] = {}

    # -- static truth -------------------------------------------------------------------------

    def write_scene(
        self, scene: Scene, *, scene_name: str, seed: int, state: int, faults: Iterable[str]
    ) -> None:
        """objects.json, defects.json, faults.json, scene.json and mesh.ply."""
        self._text("objects.json", _json_text(objects_records(scene)))
        self._text("defects.json", _json_text(scene.defects))
        self._text("faults.json", _json_text(scene.faults))
        record = scene_record(scene, state=state, faults=faults, seed=seed, scene_name=scene_name)
        self._text("scene.json", _json_text(record))
        (self.root / "mesh.ply").write_bytes(mesh_ply_bytes(scene))

    # -- per message --------------------------------------------------------------------------

    def add_stamp(self, stamp_ns: int) -> None:
        """A sensor stamp the trajectory truth must cover."""
        self._stamps.add(int(stamp_ns))

    def add_mask(self, sensor: str, stamp_ns: int, instance_id: NDArray[np.integer[Any]]) -> None:
        """The instance mask (H, W) of the image ``sensor`` took at ``stamp_ns``."""
        folder = self.root / "masks" / sensor
        if sensor not in self._mask_dirs:
            folder.mkdir(parents=True, exist_ok=True)
            self._mask_dirs.add(sensor)
        (folder / f"{int(stamp_ns)}.png").write_bytes(mask_png_bytes(instance_id))
        self._count(f"masks/{sensor}")

    def add_lidar_labels(
        self, sensor: str, stamp_ns: int, instance_id: NDArray[np.integer[Any]]
    ) -> None:
        """Per-point instance ids (N,) of the sweep ``sensor`` started at ``stamp_ns``."""
        archive = self._labels.get(sensor)
        if archive is None:
            folder = self.root / "lidar_labels"
            folder.mkdir(exist_ok=True)
            archive = zipfile.ZipFile(
                folder / f"{sensor}.npz", "w", compression=zipfile.ZIP_DEFLATED
            )
            self._labels[sensor] = archive
        info = zipfile.ZipInfo(f"{int(stamp_ns)}.npy", date_time=_ZIP_TIME)
        info.compress_type = zipfile.ZIP_DEFLATED
        ids = np.ascontiguousarray(np.asarray(instance_id, dtype=np.uint16))
        with archive.open(info, "w") as f:
            np.lib.format.write_array(f, ids, allow_pickle=False)
        self._count(f"lidar_labels/{sensor}")

    def add_acoustic_peaks(self, sensor: str, stamp_ns: int, peaks: Any) -> None:
        """The direct and reflected peaks of one acoustic image (any JSON-able record)."""
        self._peaks.setdefault(sensor, []).append(
            {"stamp_ns": int(stamp_ns), "peaks": to_jsonable(peaks)}
        )

    # -- end ----------------------------------------------------------------------------------

    def finish(self, trajectory: Trajectory) -> None:
        """trajectory.tum and acoustic_peaks.json; closes the label archives."""
        for archive in self._labels.values():
            archive.close()
        self._labels.clear()
        write_tum(self.root / "trajectory.tum", trajectory)
        if self._peaks:
            self._text("acoustic_peaks.json", _json_text(self._peaks))

    def abort(self) -> None:
        """Close open files (the staging folder is removed by the caller)."""
        for archive in self._labels.values():
            archive.close()
        self._labels.clear()

    def trajectory_stamps(self) -> NDArray[np.int64]:
        """The sorted unique sensor stamps seen so far."""
        return np.asarray(sorted(self._stamps), dtype=np.int64)

    def _text(self, name: str, text: str) -> None:
        (self.root / name).write_text(text, encoding="utf-8")

    def _count(self, key: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1
