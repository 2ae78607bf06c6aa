"""What a pixel means: images of each sensor kind turned into the values transferred to the map.

Thermal images become °C per the rig's ``units`` (rig/model.py ``UNITS_BY_KIND``):
``centikelvin`` (16UC1/mono16, K x 100: FLIR Lepton's TLinear, the simulator), ``kelvin`` and
``celsius`` (32FC1/64FC1). Acoustic images are SPL in dB (32FC1/64FC1). Colour images become RGB
uint8 whatever their channel order. Pixels that carry no measurement (0 in a centikelvin image,
NaN or inf) become NaN and are never fused.
"""

from __future__ import annotations

from typing import Literal, overload

import numpy as np
from numpy.typing import NDArray

from anomap.core.records import ImageRecord
from anomap.errors import DecodeError, InputError

#: Kinds of camera whose images carry a field worth putting on the map.
LABEL_KINDS = ("thermal", "acoustic", "rgb")

_KELVIN_0C = 273.15


def thermal_celsius(
    pixels: NDArray[np.generic], *, units: str, encoding: str
) -> NDArray[np.float32]:
    """(H, W) temperatures in °C of a thermal image in the rig's ``units``.

    pixels: (H, W) as decoded (uint16 for 16UC1/mono16, float for 32FC1/64FC1). Returns float32
    °C, NaN where a pixel carries no temperature (0 centikelvin, non-finite).
    """
    img = np.asarray(pixels)
    if img.ndim != 2:
        msg = f"a thermal image must be single-channel, got shape {img.shape} ({encoding})"
        raise DecodeError(msg)
    if units == "centikelvin":
        if img.dtype.kind not in "ui":
            msg = (
                f"centikelvin thermal images are 16UC1/mono16 integers, got {encoding} "
                f"({img.dtype}); set the sensor's units to kelvin or celsius"
            )
            raise DecodeError(msg)
        out = img.astype(np.float32) / np.float32(100.0) - np.float32(_KELVIN_0C)
        out[img == 0] = np.nan
        return out
    if units in ("kelvin", "celsius"):
        if img.dtype.kind != "f":
            msg = (
                f"{units} thermal images are 32FC1/64FC1 floats, got {encoding} ({img.dtype}); "
                "set the sensor's units to centikelvin for 16-bit images"
            )
            raise DecodeError(msg)
        out = img.astype(np.float32)
        if units == "kelvin":
            out -= np.float32(_KELVIN_0C)
        out[~np.isfinite(out)] = np.nan
        return out
    if units == "radiometric":
        msg = (
            "radiometric thermal images (raw counts) need the Planck constants of the camera; "
            "convert them to temperatures first, or use a driver that publishes centikelvin"
        )
        raise InputError(msg)
    msg = f"unknown thermal units {units!r}; use centikelvin, kelvin or celsius"
    raise InputError(msg)


def acoustic_db(pixels: NDArray[np.generic], *, encoding: str) -> NDArray[np.float32]:
    """(H, W) sound pressure level in dB of an acoustic image (32FC1/64FC1), NaN where none."""
    img = np.asarray(pixels)
    if img.ndim != 2 or img.dtype.kind != "f":
        msg = (
            f"acoustic images must be single-channel float SPL in dB (32FC1/64FC1), got "
            f"{encoding} {img.shape}; an RGB rendering of the SPL cannot be read back"
        )
        raise DecodeError(msg)
    out = img.astype(np.float32)
    out[~np.isfinite(out)] = np.nan
    return out


def rgb_colors(pixels: NDArray[np.generic], *, encoding: str) -> NDArray[np.uint8]:
    """(H, W, 3) uint8 RGB of a colour or grey image (rgb8, bgr8, rgba8, bgra8, mono8, mono16)."""
    img = np.asarray(pixels)
    enc = encoding.lower()
    if img.ndim == 2:
        grey = img
        if grey.dtype != np.uint8:
            if grey.dtype.kind not in "uif":
                msg = f"cannot read {encoding} ({grey.dtype}) as a grey image"
                raise DecodeError(msg)
            top = float(np.iinfo(grey.dtype).max) if grey.dtype.kind in "ui" else 1.0
            grey = np.clip(grey.astype(np.float64) * (255.0 / top), 0, 255).astype(np.uint8)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
        msg = f"colour images must be 8-bit RGB/BGR(A), got {encoding} {img.shape} {img.dtype}"
        raise DecodeError(msg)
    rgb = img[:, :, :3]
    if enc.startswith("bgr"):
        rgb = rgb[:, :, ::-1]
    return np.ascontiguousarray(rgb)


@overload
def image_values(
    record: ImageRecord, *, kind: Literal["thermal", "acoustic"], units: str | None = None
) -> NDArray[np.float32]: ...


@overload
def image_values(
    record: ImageRecord, *, kind: Literal["rgb"], units: str | None = None
) -> NDArray[np.uint8]: ...


@overload
def image_values(
    record: ImageRecord, *, kind: str, units: str | None = None
) -> NDArray[np.generic]: ...


def image_values(
    record: ImageRecord, *, kind: str, units: str | None = None
) -> NDArray[np.generic]:
    """The values an image of a ``kind`` camera transfers to the map.

    thermal: (H, W) float32 °C; acoustic: (H, W) float32 dB; rgb: (H, W, 3) uint8 RGB.
    units: the rig's units of the sensor (None: the kind's default, centikelvin for thermal).
    """
    if kind == "thermal":
        return thermal_celsius(
            record.pixels, units=units or "centikelvin", encoding=record.encoding
        )
    if kind == "acoustic":
        return acoustic_db(record.pixels, encoding=record.encoding)
    if kind == "rgb":
        return rgb_colors(record.pixels, encoding=record.encoding)
    msg = (
        f"a {kind} image has no field to put on the map; label from a "
        f"{', '.join(LABEL_KINDS)} camera (depth images build maps, anomap map)"
    )
    raise InputError(msg)
