"""Thermal image files to temperatures in °C (docs/thermal.md).

:func:`read_thermal` picks the reader by the file's content, not its name:

- FLIR radiometric JPEG (APP1 "FLIR" segments) and bare FLIR FFF frames: raw counts through
  the file's Planck constants with emissivity, reflected-temperature, atmosphere and IR-window
  corrections (:mod:`anomap.core.radiometry`, :mod:`anomap.io.thermal.flir`);
- 16-bit PNG/TIFF: TLinear, kelvin x 100 (centikelvin; 0 = no measurement);
- float TIFF: °C (or kelvin with ``float_units="kelvin"``); CSV/TXT of numbers: the same;
- 8-bit RGB/grey PNG/JPEG/TIFF: palette thermograms, given the colour map and scale.

Per-image overrides (:class:`ThermalOverrides`) replace the file's emissivity, reflected
temperature, distance, humidity, atmospheric and window values.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from anomap.core.radiometry import raw_to_object_temperature_c
from anomap.errors import FormatError, InputError
from anomap.inputs import read_input_bytes
from anomap.io.images import decode_image, decode_tiff
from anomap.io.thermal.flir import FlirFrame, fff_from_jpeg, has_flir_segments, parse_fff
from anomap.io.thermal.palette import palette_to_temperature
from anomap.io.thermal.records import (
    ThermalImage,
    ThermalMetadata,
    ThermalOverrides,
    ThermalSource,
)

__all__ = [
    "ThermalImage",
    "ThermalMetadata",
    "ThermalOverrides",
    "palette_to_temperature",
    "read_thermal",
]

_KELVIN_0C = 273.15
_PNG_SIG = b"\x89PNG\r\n\x1a\n"
_TIFF_SIGS = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_EXPECTED = (
    "a FLIR radiometric JPEG or .fff, a 16-bit TLinear (centikelvin) PNG/TIFF, a float TIFF, "
    "a CSV of temperatures, or an 8-bit palette image with --palette/--t-min-c/--t-max-c"
)
_OBJECT_FIELDS = (
    "emissivity",
    "reflected_temp_c",
    "distance_m",
    "relative_humidity_pct",
    "atmospheric_temp_c",
    "window_temp_c",
    "window_transmission",
)


def read_thermal(path: Path | str, *, overrides: ThermalOverrides | None = None) -> ThermalImage:
    """Read a thermal image file as (H, W) float32 °C (see the module doc for the formats).

    Raises InputError if the file cannot be read or an override is out of range, FormatError if
    it holds no thermal image (the message names what was expected).
    """
    p = Path(path)
    ov = overrides or ThermalOverrides()
    _check_overrides(ov)
    data = read_input_bytes(p, what="thermal image")
    name = str(p)
    if data[:2] == b"\xff\xd8":
        if has_flir_segments(data):
            return _from_flir(
                parse_fff(fff_from_jpeg(data, name=name), name=name), ov, p, "flir-jpeg"
            )
        return _from_8bit(_decode_image(data, name), ov, p, name)
    if data[:4] in (b"FFF\x00", b"AFF\x00"):
        return _from_flir(parse_fff(data, name=name), ov, p, "flir-fff")
    if data[:8] == _PNG_SIG:
        return _from_array(_decode_image(data, name), ov, p, name)
    if data[:4] in _TIFF_SIGS:
        return _from_array(_read_tiff(data, name), ov, p, name)
    if _looks_like_text(data):
        return _from_csv(data, ov, p, name)
    msg = f"{name}: not a thermal image; expected {_EXPECTED}"
    raise FormatError(msg)


def _check_overrides(ov: ThermalOverrides) -> None:
    problems = _parameter_problems({f: getattr(ov, f) for f in _OBJECT_FIELDS})
    if problems:
        msg = "invalid thermal override: " + "; ".join(problems)
        raise InputError(msg)


def _parameter_problems(values: dict[str, float | None]) -> list[str]:
    """What is out of its physical range among object parameters (None: not given)."""
    problems = []
    emissivity = values["emissivity"]
    transmission = values["window_transmission"]
    distance = values["distance_m"]
    humidity = values["relative_humidity_pct"]
    if emissivity is not None and not 0.0 < emissivity <= 1.0:
        problems.append(f"emissivity {emissivity} (must be in (0, 1])")
    if transmission is not None and not 0.0 < transmission <= 1.0:
        problems.append(f"window transmission {transmission} (must be in (0, 1])")
    if distance is not None and not (np.isfinite(distance) and distance >= 0.0):
        problems.append(f"distance {distance} m (must be >= 0)")
    if humidity is not None and not 0.0 <= humidity <= 100.0:
        problems.append(f"humidity {humidity} % (must be 0-100)")
    for label, key in (
        ("reflected temperature", "reflected_temp_c"),
        ("atmospheric temperature", "atmospheric_temp_c"),
        ("window temperature", "window_temp_c"),
    ):
        value = values[key]
        if value is not None and not (np.isfinite(value) and value > -_KELVIN_0C):
            problems.append(f"{label} {value} °C (must be above absolute zero)")
    return problems


def _from_flir(
    frame: FlirFrame, ov: ThermalOverrides, path: Path, source: ThermalSource
) -> ThermalImage:
    params = {f: getattr(frame, f) for f in _OBJECT_FIELDS}
    overridden = tuple(f for f in _OBJECT_FIELDS if getattr(ov, f) is not None)
    params.update({f: getattr(ov, f) for f in overridden})
    _check_flir_values(frame, params, path)
    # constants in range can still overflow for some pixels: those are NaN, not warnings
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        temp = raw_to_object_temperature_c(
            frame.raw, planck=frame.planck, atmosphere=frame.atmosphere, **params
        )
    if frame.raw.size and not np.isfinite(temp).any():
        msg = (
            f"{path}: the FLIR constants give no temperature for any pixel (Planck "
            f"{frame.planck}); the file is damaged: use the camera's original"
        )
        raise FormatError(msg)
    meta = ThermalMetadata(
        camera_model=frame.camera_model,
        planck=frame.planck,
        atmosphere=frame.atmosphere,
        raw_value_median=frame.raw_value_median,
        raw_value_range=frame.raw_value_range,
        raw_value_range_min=frame.raw_value_range_min,
        raw_value_range_max=frame.raw_value_range_max,
        camera_range_min_c=frame.camera_range_min_c,
        camera_range_max_c=frame.camera_range_max_c,
        palette=frame.palette_name,
        overridden=overridden,
        **params,
    )
    return ThermalImage(
        temperature_c=temp.astype(np.float32),
        raw=frame.raw,
        metadata=meta,
        source=source,
        path=path,
    )


def _check_flir_values(frame: FlirFrame, params: dict[str, float], path: Path) -> None:
    """FormatError when a value the temperatures come from is not a number or out of its
    physical range (after the overrides): a damaged CameraInfo gives NaN or nonsense."""
    constants = {
        f"{group} {k}": v
        for group in ("planck", "atmosphere")
        for k, v in vars(getattr(frame, group)).items()
    }
    problems = [f"{k} {v}" for k, v in constants.items() if not np.isfinite(v)]
    problems += _parameter_problems(dict(params))
    if problems:
        msg = (
            f"{path}: the FLIR CameraInfo holds unusable values ({'; '.join(problems[:3])}); "
            "the file is damaged: use the camera's original, or override them (--emissivity, "
            "--distance-m, ...)"
        )
        raise FormatError(msg)


def _decode_image(data: bytes, name: str) -> NDArray[np.generic]:
    img = decode_image(data, name=name, hint=f"the file is damaged? expected {_EXPECTED}")
    if img.ndim == 3:
        # OpenCV decodes colour as BGR(A); palettes are RGB
        img = img[:, :, 2::-1] if img.shape[2] >= 3 else img[:, :, 0]
    return np.ascontiguousarray(img)


def _read_tiff(data: bytes, name: str) -> NDArray[np.generic]:
    return decode_tiff(data, name=name, hint=f"expected {_EXPECTED}")


def _from_array(
    img: NDArray[np.generic], ov: ThermalOverrides, path: Path, name: str
) -> ThermalImage:
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.dtype == np.uint8:
        return _from_8bit(img, ov, path, name)
    if img.ndim != 2:
        msg = (
            f"{name}: a thermal image must be single-channel, got shape {img.shape}; "
            f"expected {_EXPECTED}"
        )
        raise FormatError(msg)
    if img.dtype in (np.uint16, np.int32, np.uint32):
        return _from_centikelvin(img, path, name)
    if img.dtype.kind == "f":
        return _from_float(img, ov, path, "float")
    msg = f"{name}: {img.dtype} pixels are not a thermal image; expected {_EXPECTED}"
    raise FormatError(msg)


def _from_centikelvin(img: NDArray[np.generic], path: Path, name: str) -> ThermalImage:
    temp = img.astype(np.float64) / 100.0 - _KELVIN_0C
    temp[img == 0] = np.nan
    valid = temp[np.isfinite(temp)]
    median_c = float(np.median(valid)) if valid.size else 0.0
    # TLinear scenes lie between -90 °C and furnace temperatures; FLIR raw detector counts
    # (typically 5000..18000) read as centikelvin would give -220..-90 °C
    if not -90.0 <= median_c <= 1500.0:
        msg = (
            f"{name}: 16-bit values are not TLinear centikelvin (they would mean a median of "
            f"{median_c:.0f} °C); raw detector counts need the camera's Planck constants, "
            "read the camera's radiometric JPEG instead"
        )
        raise FormatError(msg)
    meta = ThermalMetadata()
    return ThermalImage(
        temperature_c=temp.astype(np.float32), raw=img, metadata=meta, source="tlinear", path=path
    )


def _from_float(
    img: NDArray[np.generic], ov: ThermalOverrides, path: Path, source: ThermalSource
) -> ThermalImage:
    temp = img.astype(np.float32)
    if ov.float_units == "kelvin":
        temp = temp - np.float32(_KELVIN_0C)
    temp[~np.isfinite(temp)] = np.nan
    return ThermalImage(
        temperature_c=temp, raw=img, metadata=ThermalMetadata(), source=source, path=path
    )


def _from_8bit(
    img: NDArray[np.generic], ov: ThermalOverrides, path: Path, name: str
) -> ThermalImage:
    if ov.palette is None or ov.t_min_c is None or ov.t_max_c is None:
        msg = (
            f"{name}: an 8-bit image holds colours, not temperatures; for a palette thermogram "
            "give the colour map and its scale (--palette NAME --t-min-c T --t-max-c T), "
            f"otherwise expected {_EXPECTED}"
        )
        raise FormatError(msg)
    temp = palette_to_temperature(img, colormap=ov.palette, t_min_c=ov.t_min_c, t_max_c=ov.t_max_c)
    meta = ThermalMetadata(palette=ov.palette)
    return ThermalImage(temperature_c=temp, raw=img, metadata=meta, source="palette", path=path)


def _looks_like_text(data: bytes) -> bool:
    head = data[:4096]
    if not head or b"\x00" in head:
        return False
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as err:
        # a multi-byte character may be cut at the end of the sample, nowhere else
        return len(head) == 4096 and err.start >= len(head) - 3
    return True


def _from_csv(data: bytes, ov: ThermalOverrides, path: Path, name: str) -> ThermalImage:
    text = data.decode("utf-8", errors="replace")
    rows = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        sep = "," if "," in line else (";" if ";" in line else None)
        cells = [c.strip() for c in (line.split(sep) if sep else line.split())]
        try:
            rows.append([float(c) if c else np.nan for c in cells])
        except ValueError:
            if rows:
                msg = f"{name}: line {len(rows) + 1} of the CSV is not numbers: {line[:60]!r}"
                raise FormatError(msg) from None
            continue  # a header line
    widths = {len(r) for r in rows}
    if not rows or len(widths) != 1:
        msg = (
            f"{name}: not a CSV of temperatures (needs rows of equal numbers of values); "
            f"expected {_EXPECTED}"
        )
        raise FormatError(msg)
    img = np.asarray(rows, dtype=np.float64)
    return replace(_from_float(img, ov, path, "csv"), raw=img)
