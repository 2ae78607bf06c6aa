"""TUM trajectory files: one pose per line, ``timestamp tx ty tz qx qy qz qw``.

The timestamp is seconds since the epoch; anomap writes it as ``<sec>.<nsec, 9 digits>`` from the
integer ``stamp_ns`` and parses it back as a decimal, so stamps round-trip exactly. Positions and
quaternions are written with the shortest text that reads back to the same float64. Lines that
are empty or start with ``#`` are comments. Quaternions (xyzw, Hamilton, ``R_ref_body``) are
normalised on read, with a DataQualityWarning when one is off unit length by more than 1e-3.
"""

from __future__ import annotations

import uuid
import warnings
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from anomap.core.trajectory import Trajectory
from anomap.core.transforms import T_from_translation_quat, translation_quat_from_T
from anomap.errors import DataQualityWarning, FormatError, InputError
from anomap.inputs import check_input_file

_NS_PER_S = 10**9
QUAT_NORM_TOLERANCE = 1e-3
"""|1 - |q|| above this on read draws a DataQualityWarning (the pose is normalised either way)."""


def _parse_stamp_ns(token: str) -> int:
    value = Decimal(token)
    if not value.is_finite():
        raise InvalidOperation(token)
    return int((value * _NS_PER_S).to_integral_value())


def read_tum(
    path: Path | str, *, frame_id: str = "map", child_frame: str = "base_link"
) -> Trajectory:
    """The poses in a TUM file as a Trajectory (``T_<frame_id>_<child_frame>`` per stamp).

    Returns stamps_ns (N,) int64 and T_ref_body (N, 4, 4) float64. Raises InputError for a
    missing file and FormatError (with the line number) for a malformed line or stamps that do
    not increase.
    """
    path = Path(path)
    check_input_file(path, what="trajectory file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        msg = f"cannot read trajectory file {path} as text: {err}; is it a TUM file?"
        raise FormatError(msg) from err
    stamps: list[int] = []
    values: list[list[float]] = []
    linenos: list[int] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        if len(tokens) != 8:
            msg = (
                f"{path}, line {lineno}: {len(tokens)} values, a TUM line has 8 "
                "(timestamp tx ty tz qx qy qz qw)"
            )
            raise FormatError(msg)
        try:
            stamps.append(_parse_stamp_ns(tokens[0]))
            values.append([float(t) for t in tokens[1:]])
        except (ValueError, InvalidOperation) as err:
            msg = f"{path}, line {lineno}: not a number in {line.strip()!r}"
            raise FormatError(msg) from err
        linenos.append(lineno)
    stamps_ns = np.array(stamps, dtype=np.int64)
    arr = np.array(values, dtype=np.float64).reshape(-1, 7)
    if not np.isfinite(arr).all():
        row = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        msg = f"{path}, line {linenos[row]}: NaN or inf in the pose; fix or drop that line"
        raise FormatError(msg)
    bad = np.flatnonzero(np.diff(stamps_ns) <= 0)
    if bad.size:
        i = int(bad[0])
        msg = (
            f"{path}, line {linenos[i + 1]}: stamp {stamps_ns[i + 1]} ns does not come after "
            f"line {linenos[i]} ({stamps_ns[i]} ns); TUM poses must be in increasing time order"
        )
        raise FormatError(msg)
    q = arr[:, 3:]
    norms = np.linalg.norm(q, axis=1)
    if norms.size and (norms == 0).any():
        row = int(np.flatnonzero(norms == 0)[0])
        msg = f"{path}, line {linenos[row]}: the quaternion is all zeros, not a rotation"
        raise FormatError(msg)
    off = np.abs(norms - 1.0)
    if off.size and off.max() > QUAT_NORM_TOLERANCE:
        row = int(np.argmax(off))
        msg = (
            f"{path}: {int((off > QUAT_NORM_TOLERANCE).sum())} quaternions are not unit length "
            f"(worst |q| = {norms[row]:.6f} on line {linenos[row]}); they were normalised"
        )
        warnings.warn(msg, DataQualityWarning, stacklevel=2)
    T = T_from_translation_quat(arr[:, :3], q) if len(stamps_ns) else np.zeros((0, 4, 4))
    return Trajectory(stamps_ns, T, frame_id=frame_id, child_frame=child_frame)


def _format_stamp(stamp_ns: int) -> str:
    sign = "-" if stamp_ns < 0 else ""
    sec, nsec = divmod(abs(stamp_ns), _NS_PER_S)
    return f"{sign}{sec}.{nsec:09d}"


def write_tum(path: Path | str, trajectory: Trajectory) -> Path:
    """Write ``trajectory`` as a TUM file (atomically: complete or not at all); returns the path."""
    path = Path(path)
    if not path.parent.is_dir():
        msg = f"cannot write {path}: folder {path.parent} does not exist; create it first"
        raise InputError(msg)
    if len(trajectory):
        t, q = translation_quat_from_T(trajectory.T_ref_body)  # q with qw >= 0: stable files
    else:
        t, q = np.zeros((0, 3)), np.zeros((0, 4))
    lines = [
        f"# TUM trajectory written by anomap: T_{trajectory.frame_id}_{trajectory.child_frame}",
        "# timestamp tx ty tz qx qy qz qw",
    ]
    for stamp, ti, qi in zip(trajectory.stamps_ns.tolist(), t, q, strict=True):
        numbers = " ".join(repr(float(v)) for v in (*ti, *qi))
        lines.append(f"{_format_stamp(int(stamp))} {numbers}")
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        msg = f"cannot write {path}: {err}; check the folder is writable and has space"
        raise InputError(msg) from err
    return path
