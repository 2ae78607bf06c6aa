"""FLIR radiometric files: JPEG with FLIR APP1 segments, and bare FFF frames.

Layout (as ExifTool's FLIR.pm documents it; parsed here with ``struct``, no ExifTool needed):

- **JPEG**: the FFF blob is split over APP1 (0xFFE1) segments whose payload starts with
  ``b"FLIR\\0"``, then one byte (1), the segment's index and the index of the last segment;
  the data after those 8 bytes, joined in index order, is the FFF blob. Segments come before
  the first SOS marker.
- **FFF header** (64 bytes): ``b"FFF\\0"`` (or ``AFF\\0``), creator (16 bytes), uint32 version
  at 0x14 (100..199; its byte order is the header's: big-endian in JPEGs, little in
  ResearchIR/DJI frames), uint32 offset of the record directory at 0x18, uint32 entry count at
  0x1c.
- **Record directory**: 32-byte entries: uint16 type, uint16 subtype, uint32 version, uint32 id,
  uint32 offset, uint32 length, ... Type 0 is free; 0x01 RawData, 0x20 CameraInfo.
- **RawData** (0x01): its own byte order (the uint16 at 0 reads 2), width at byte 2, height
  at 4, the image from byte 32: raw little/big-endian uint16 (subtype 2) or a 16-bit PNG
  (subtype 3) whose samples FLIR stores byte-swapped (little-endian in a big-endian format),
  or (rarely) a TIFF.
- **CameraInfo** (0x20): its own byte order (uint16 at 0 reads 2); float32 at 0x20 emissivity,
  0x24 object distance (m), 0x28 reflected apparent temperature (K), 0x2c atmospheric (K),
  0x30 IR window temperature (K), 0x34 window transmission, 0x3c relative humidity (fraction;
  percent if > 2), 0x58 Planck R1, 0x5c B, 0x60 F, 0x70/0x74 atmospheric alpha1/alpha2,
  0x78/0x7c beta1/beta2, 0x80 X, 0x90/0x94 camera range max/min (K); string[32] at 0xd4 the
  camera model; int32 at 0x308 Planck O, float32 at 0x30c Planck R2; uint16 at 0x310/0x312 raw
  value range min/max, 0x338 raw value median, 0x33c raw value range. The palette scale the
  camera rendered with is RawValueMedian +- RawValueRange / 2.
- **PaletteInfo** (0x22): uint8 colour count at 0, string[32] at 0x50 the palette's name, from
  0x70 the colours as (Y, Cr, Cb) bytes, full-range JPEG YCrCb.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.core.radiometry import KELVIN_0C, AtmosphereConstants, PlanckConstants
from anomap.errors import FormatError
from anomap.io.images import decode_image, decode_tiff

__all__ = ["FlirFrame", "fff_from_jpeg", "has_flir_segments", "parse_fff"]

_FLIR_MAGIC = b"FLIR\x00"
_FFF_MAGICS = (b"FFF\x00", b"AFF\x00")
_RAW_DATA = 0x01
_CAMERA_INFO = 0x20
_PALETTE_INFO = 0x22
_PNG_SIG = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class FlirFrame:
    """One FFF frame: the raw image (H, W) uint16 counts and its CameraInfo values.

    Temperatures in °C (converted from the file's kelvin), humidity in %, distance in m.
    """

    raw: NDArray[np.uint16]
    camera_model: str
    emissivity: float
    distance_m: float
    reflected_temp_c: float
    atmospheric_temp_c: float
    window_temp_c: float
    window_transmission: float
    relative_humidity_pct: float
    planck: PlanckConstants
    atmosphere: AtmosphereConstants
    camera_range_min_c: float | None
    camera_range_max_c: float | None
    raw_value_range_min: int | None
    raw_value_range_max: int | None
    raw_value_median: int | None
    raw_value_range: int | None
    palette_name: str = ""
    #: (K, 3) uint8 RGB of the palette the camera rendered with (coldest first), or None
    palette_rgb: NDArray[np.uint8] | None = None


def _segments(data: bytes) -> dict[int, tuple[int, bytes]]:
    """FLIR APP1 payloads by segment index: (last index, data)."""
    out: dict[int, tuple[int, bytes]] = {}
    i = 2
    n = len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            break  # not at a marker any more: a damaged header; what was found stays
        marker = data[i + 1]
        if marker == 0xFF:
            i += 1
            continue
        if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        if marker in (0xDA, 0xD9):
            break  # image data: FLIR segments are all before it
        (length,) = struct.unpack(">H", data[i + 2 : i + 4])
        payload = data[i + 4 : i + 2 + length]
        if marker == 0xE1 and payload[:5] == _FLIR_MAGIC and len(payload) >= 8:
            out[payload[6]] = (payload[7], payload[8:])
        i += 2 + length
    return out


def has_flir_segments(data: bytes) -> bool:
    """Whether JPEG bytes carry FLIR APP1 segments."""
    return data[:2] == b"\xff\xd8" and bool(_segments(data))


def fff_from_jpeg(data: bytes, *, name: str = "file") -> bytes:
    """The FFF blob of a FLIR radiometric JPEG, its APP1 segments reassembled in index order."""
    segs = _segments(data)
    if not segs:
        msg = (
            f"{name}: a JPEG without FLIR APP1 segments is not a radiometric FLIR image; "
            "for a palette thermogram give the colour map and scale (--palette, --t-min-c, "
            "--t-max-c)"
        )
        raise FormatError(msg)
    last = max(v[0] for v in segs.values())
    missing = [k for k in range(last + 1) if k not in segs]
    if missing:
        msg = (
            f"{name}: FLIR APP1 segments {missing} of 0..{last} are missing; the file is "
            "truncated or was re-saved by a tool that drops segments, use the camera's original"
        )
        raise FormatError(msg)
    return b"".join(segs[k][1] for k in range(last + 1))


def _record_order(rec: bytes, what: str, name: str) -> str:
    if len(rec) < 2:
        msg = f"{name}: FLIR {what} record is empty"
        raise FormatError(msg)
    if struct.unpack("<H", rec[:2])[0] == 2:
        return "<"
    if struct.unpack(">H", rec[:2])[0] == 2:
        return ">"
    msg = f"{name}: FLIR {what} record has no byte-order mark (expected 2 at its start)"
    raise FormatError(msg)


def _raw_image(rec: bytes, subtype: int, name: str) -> NDArray[np.uint16]:
    order = _record_order(rec, "RawData", name)
    width, height = struct.unpack(order + "HH", rec[2:6])
    body = rec[32:]
    if body[:8] == _PNG_SIG:
        img = decode_image(body, name=f"{name} (FLIR raw PNG)", hint="the file is damaged")
        if img.dtype != np.uint16 or img.ndim != 2:
            msg = f"{name}: FLIR raw PNG cannot be decoded as a 16-bit grey image"
            raise FormatError(msg)
        # FLIR writes the PNG samples little-endian although PNG is big-endian
        img = img.byteswap()
    elif body[:4] in (b"II*\x00", b"MM\x00*"):
        img = decode_tiff(body, name=f"{name} (FLIR raw TIFF)", hint="the file is damaged")
    else:
        count = width * height
        if len(body) < 2 * count:
            msg = (
                f"{name}: FLIR raw image (subtype {subtype}) holds {len(body)} bytes, "
                f"{2 * count} needed for {width}x{height} 16-bit; the file is truncated"
            )
            raise FormatError(msg)
        img = np.frombuffer(body[: 2 * count], dtype=np.dtype(order + "u2")).reshape(height, width)
    if img.shape != (height, width):
        msg = (
            f"{name}: FLIR raw image is {img.shape[1]}x{img.shape[0]}, header says {width}x{height}"
        )
        raise FormatError(msg)
    return np.ascontiguousarray(img, dtype=np.uint16)


def _camera_info(rec: bytes, name: str) -> dict[str, Any]:
    order = _record_order(rec, "CameraInfo", name)
    if len(rec) < 0x314:
        msg = f"{name}: FLIR CameraInfo record is {len(rec)} bytes, too short for Planck constants"
        raise FormatError(msg)

    def f32(off: int) -> float:
        return float(struct.unpack(order + "f", rec[off : off + 4])[0])

    def u16(off: int) -> int | None:
        if off + 2 > len(rec):
            return None
        return int(struct.unpack(order + "H", rec[off : off + 2])[0])

    humidity = f32(0x3C)
    model = rec[0xD4 : 0xD4 + 32].split(b"\x00", 1)[0].decode("latin-1").strip()
    return {
        "camera_model": model,
        "emissivity": f32(0x20),
        "distance_m": f32(0x24),
        "reflected_temp_c": f32(0x28) - KELVIN_0C,
        "atmospheric_temp_c": f32(0x2C) - KELVIN_0C,
        "window_temp_c": f32(0x30) - KELVIN_0C,
        "window_transmission": f32(0x34),
        # a fraction in most files, a percentage in some FFF frames (ExifTool's rule)
        "relative_humidity_pct": humidity if humidity > 2 else humidity * 100.0,
        "planck": PlanckConstants(
            r1=f32(0x58),
            r2=f32(0x30C),
            b=f32(0x5C),
            f=f32(0x60),
            o=float(struct.unpack(order + "i", rec[0x308:0x30C])[0]),
        ),
        "atmosphere": AtmosphereConstants(
            alpha1=f32(0x70), alpha2=f32(0x74), beta1=f32(0x78), beta2=f32(0x7C), x=f32(0x80)
        ),
        "camera_range_max_c": f32(0x90) - KELVIN_0C,
        "camera_range_min_c": f32(0x94) - KELVIN_0C,
        "raw_value_range_min": u16(0x310),
        "raw_value_range_max": u16(0x312),
        "raw_value_median": u16(0x338),
        "raw_value_range": u16(0x33C),
    }


def _palette(rec: bytes) -> tuple[str, NDArray[np.uint8] | None]:
    """(name, (K, 3) uint8 RGB) of a PaletteInfo record; ("", None) if it holds no colours."""
    if len(rec) < 0x70:
        return "", None
    count = rec[0]
    label = rec[0x50:0x70].split(b"\x00", 1)[0].decode("latin-1").strip()
    body = rec[0x70 : 0x70 + 3 * count]
    if count < 2 or len(body) < 3 * count:
        return label, None
    import cv2

    ycrcb = np.frombuffer(body, np.uint8).reshape(1, count, 3)
    return label, np.ascontiguousarray(cv2.cvtColor(ycrcb, cv2.COLOR_YCrCb2RGB)[0])


def parse_fff(blob: bytes, *, name: str = "file") -> FlirFrame:
    """The raw image and CameraInfo of an FFF blob (a .fff file or a JPEG's reassembled one)."""
    if blob[:4] not in _FFF_MAGICS or len(blob) < 0x40:
        msg = f"{name}: not a FLIR FFF frame (expected 'FFF\\0' at its start)"
        raise FormatError(msg)
    (ver_be,) = struct.unpack(">I", blob[0x14:0x18])
    order = ">" if 100 <= ver_be < 200 else "<"
    version, dir_off, count = struct.unpack(order + "III", blob[0x14:0x20])
    if not 100 <= version < 200 or dir_off + 32 * count > len(blob):
        msg = f"{name}: FLIR FFF header is damaged (version {version}, {count} records)"
        raise FormatError(msg)
    raw: NDArray[np.uint16] | None = None
    info: dict[str, Any] | None = None
    palette: tuple[str, NDArray[np.uint8] | None] = ("", None)
    for k in range(count):
        entry = blob[dir_off + 32 * k : dir_off + 32 * k + 20]
        rtype, subtype, _ver, _id, off, length = struct.unpack(order + "HHIIII", entry)
        if rtype not in (_RAW_DATA, _CAMERA_INFO, _PALETTE_INFO):
            continue
        if off + length > len(blob):
            msg = f"{name}: FLIR record 0x{rtype:02x} runs past the end; the file is truncated"
            raise FormatError(msg)
        rec = blob[off : off + length]
        if rtype == _RAW_DATA and raw is None:
            raw = _raw_image(rec, subtype, name)
        elif rtype == _CAMERA_INFO and info is None:
            info = _camera_info(rec, name)
        elif rtype == _PALETTE_INFO and palette[1] is None:
            palette = _palette(rec)
    if raw is None or info is None:
        lacking = "RawData" if raw is None else "CameraInfo"
        msg = f"{name}: FLIR FFF data has no {lacking} record, so no temperatures can be computed"
        raise FormatError(msg)
    return FlirFrame(raw=raw, palette_name=palette[0], palette_rgb=palette[1], **info)
