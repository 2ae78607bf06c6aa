"""Image files read through one gate: the header's declared size is checked before any decoder
allocates the pixels, and the decoders' own complaints come back in the error, not on stderr.

A PNG, JPEG or TIFF header declares the image's size, and OpenCV, Pillow and tifffile allocate
that much before they find out that the body is a few bytes long (a 100000 x 100000 PNG header
is 20 GB of pixels). libpng and libjpeg also print their complaints straight to the process's
stderr, where a one-line CLI error cannot hold them. So every place anomap decodes an image file
or an image message goes through here:

- :func:`read_image_header` reads width and height from the header bytes alone (PNG IHDR, JPEG
  SOF, TIFF IFDs through tifffile, which reads tags, not pixels);
- :func:`check_image_header` refuses more pixels than :func:`max_image_pixels` (default
  :data:`DEFAULT_MAX_IMAGE_PIXELS`, ``ANOMAP_MAX_IMAGE_PIXELS`` in the environment, or
  ``max_pixels=``), and a declared size the file is too small to hold even at the format's
  best compression ratio (uncompressed TIFF: 1, deflate: 1032);
- :func:`decode_image` (OpenCV) and :func:`decode_tiff` (tifffile) decode after that check with
  the native stderr and tifffile's log captured: a failure's message quotes what the decoder
  said; a decode that succeeds but reports corrupt data draws a DataQualityWarning.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import struct
import sys
import tempfile
import threading
import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.errors import DataQualityWarning, FormatError, InputError
from anomap.inputs import check_input_file, describe_size, read_input_bytes

__all__ = [
    "DEFAULT_MAX_IMAGE_PIXELS",
    "MAX_IMAGE_PIXELS_ENV",
    "ImageHeader",
    "check_image_header",
    "check_npy_header",
    "decode_image",
    "decode_tiff",
    "max_image_pixels",
    "read_image_file",
    "read_image_header",
]

DEFAULT_MAX_IMAGE_PIXELS = 250_000_000
"""The most pixels (width x height x pages) an image may declare: 250 megapixels.

Ten times a 24-megapixel photograph and far beyond any inspection camera, yet at most a few GB
once decoded. Raise it with ``ANOMAP_MAX_IMAGE_PIXELS`` or the readers' ``max_pixels=``."""

MAX_IMAGE_PIXELS_ENV = "ANOMAP_MAX_IMAGE_PIXELS"

IMREAD_UNCHANGED = -1
"""cv2.IMREAD_UNCHANGED, without importing cv2 to name it."""

_PNG_SIG = b"\x89PNG\r\n\x1a\n"
_TIFF_SIGS = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_PNG_SAMPLES = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}  # by colour type
# JPEG start-of-frame markers: C0-CF but DHT (C4), JPG (C8) and DAC (CC)
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
# Deflate's best case is a 258-byte match in 2 bits: no stream expands more than 1032:1.
_DEFLATE_RATIO = 1032.0
# The most one stored byte can become, by TIFF compression tag: none 1, LZW (a 12-bit code for
# up to 4096 bytes) 2731, deflate 1032, PackBits (2 bytes for 128) 64; others: no bound known.
_TIFF_RATIOS = {1: 1.0, 5: 2731.0, 8: _DEFLATE_RATIO, 32946: _DEFLATE_RATIO, 32773: 64.0}
# Slack for headers, tables and rounding: a few bytes of body may always decode to this much.
_SLACK_BYTES = 1 << 16

# Decoder output that means the pixels are damaged (libjpeg's warnings); other chatter, such as
# libpng's "iCCP: known incorrect sRGB profile" or libjpeg's "extraneous bytes before marker"
# (garbage between segments, skipped), is dropped.
_DAMAGE_WORDS = ("corrupt", "premature end")

# fd 2 is one per process: decodes that capture it take turns.
_CAPTURE_LOCK = threading.RLock()

ImageBytes = bytes | bytearray | memoryview | NDArray[np.uint8]


@dataclass(frozen=True, slots=True)
class ImageHeader:
    """What an image header declares, read without decoding the pixels."""

    format: str  # "PNG", "JPEG", "TIFF"
    width: int
    height: int
    #: pixels the decoder allocates for: width x height, times the pages of a TIFF series
    pixels: int
    #: bytes of pixel data the header declares (as stored: samples x bits per pixel)
    raw_bytes: int
    #: the most one byte of the file can decode to (1: uncompressed); None when unbounded
    max_ratio: float | None


def max_image_pixels() -> int:
    """The pixel limit in force: ``ANOMAP_MAX_IMAGE_PIXELS`` if set, else the default.

    InputError when the variable is not a positive whole number."""
    raw = os.environ.get(MAX_IMAGE_PIXELS_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_IMAGE_PIXELS
    try:
        value = int(raw)
    except ValueError:
        value = 0
    if value <= 0:
        msg = (
            f"{MAX_IMAGE_PIXELS_ENV}={raw!r} is not a positive whole number of pixels; set it "
            f"to e.g. 500000000, or unset it for the default {DEFAULT_MAX_IMAGE_PIXELS}"
        )
        raise InputError(msg)
    return value


# -- headers ---------------------------------------------------------------------------------


def _bytes_view(data: ImageBytes) -> memoryview:
    if isinstance(data, np.ndarray):
        return np.ascontiguousarray(data).reshape(-1).view(np.uint8).data
    return memoryview(data).cast("B")


def read_image_header(data: ImageBytes) -> ImageHeader | None:
    """The size a PNG, JPEG or TIFF declares, or None for another format or a header that
    cannot be parsed (the decoder then says what is wrong). Never reads the pixel data."""
    view = _bytes_view(data)
    head = bytes(view[:8])
    if head == _PNG_SIG:
        return _png_header(view)
    if head[:2] == b"\xff\xd8":
        return _jpeg_header(view)
    if head[:4] in _TIFF_SIGS:
        return _tiff_header(view)
    return None


def _png_header(view: memoryview) -> ImageHeader | None:
    if len(view) < 33 or bytes(view[12:16]) != b"IHDR":
        return None
    # a damaged IHDR declares nothing: libpng refuses it, and says so
    if zlib.crc32(view[12:29]) != struct.unpack(">I", view[29:33])[0]:
        return None
    width, height, bits, colour = struct.unpack(">IIBB", view[16:26])
    samples = _PNG_SAMPLES.get(colour)
    if samples is None:
        return None
    # a lower bound for interlaced images too (their passes add filter bytes, never remove)
    raw = width * height * samples * bits // 8
    return ImageHeader("PNG", width, height, width * height, raw, _DEFLATE_RATIO)


def _jpeg_header(view: memoryview) -> ImageHeader | None:
    """The first SOF segment's size; markers are walked by their lengths, as libjpeg does."""
    pos, end = 2, len(view)
    while pos + 4 <= end:
        if view[pos] != 0xFF:
            pos += 1  # libjpeg skips extraneous bytes before a marker (with a warning)
            continue
        marker = view[pos + 1]
        if marker == 0xFF:
            pos += 1  # fill byte
            continue
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:
            pos += 2  # markers without a length
            continue
        if marker in (0xD9, 0xDA):
            return None  # image data before a frame header: for the decoder to refuse
        (length,) = struct.unpack(">H", view[pos + 2 : pos + 4])
        if marker in _JPEG_SOF:
            if pos + 9 > end:
                return None
            height, width = struct.unpack(">HH", view[pos + 5 : pos + 9])
            ncomp = view[pos + 9] if pos + 9 < end else 1
            precision = view[pos + 4]
            raw = width * height * max(1, ncomp) * max(8, precision) // 8
            return ImageHeader("JPEG", width, height, width * height, raw, None)
        pos += 2 + length
    return None


def _tiff_header(view: memoryview) -> ImageHeader | None:
    import tifffile

    try:
        with _decoder_output() as _, tifffile.TiffFile(io.BytesIO(view)) as tif:
            if not tif.series:
                return None
            series = tif.series[0]
            page = series.pages[0] if series.pages else None
            if not isinstance(page, tifffile.TiffPage):
                return None
            samples = max(1, int(getattr(page, "samplesperpixel", 1) or 1))
            bits = max(1, int(getattr(page, "bitspersample", 8) or 8))
            elements = math.prod(int(s) for s in series.shape)
            width, height = int(page.imagewidth), int(page.imagelength)
            compression = int(page.compression)
    except Exception:  # tifffile raises many kinds on damaged headers; its reader reports them
        return None
    pixels = elements // samples
    raw = elements * bits // 8
    return ImageHeader("TIFF", width, height, pixels, raw, _TIFF_RATIOS.get(compression))


def check_image_header(
    data: ImageBytes,
    *,
    name: str,
    max_pixels: int | None = None,
    error: type[InputError] = FormatError,
) -> ImageHeader | None:
    """The header of ``data`` (see :func:`read_image_header`), after checking that it declares at
    most ``max_pixels`` pixels (None: :func:`max_image_pixels`) and no more pixel data than the
    file can hold. Raises ``error`` naming ``name`` otherwise."""
    header = read_image_header(data)
    if header is None:
        return None
    limit = max_image_pixels() if max_pixels is None else max_pixels
    size = f"{header.width} x {header.height} pixels"
    if header.pixels != header.width * header.height:
        size += f" ({header.pixels} in all its pages)"
    if header.pixels > limit:
        msg = (
            f"{name}: the {header.format} header declares {size}, more than the limit of "
            f"{_megapixels(limit)}; the header is corrupt, or for a real image this large set "
            f"{MAX_IMAGE_PIXELS_ENV} (pixels) higher"
        )
        raise error(msg)
    n_bytes = len(_bytes_view(data))
    ratio = header.max_ratio
    if ratio is not None and header.raw_bytes > ratio * n_bytes + (ratio > 1) * _SLACK_BYTES:
        how = "uncompressed" if ratio == 1 else "at the best compression its format allows"
        msg = (
            f"{name}: the {header.format} header declares {size} "
            f"({describe_size(header.raw_bytes)} of pixel data) but the file holds only "
            f"{describe_size(n_bytes)}, too little for that {how}; the file is truncated or "
            "its header is corrupt"
        )
        raise error(msg)
    return header


def _megapixels(pixels: int) -> str:
    return f"{pixels / 1e6:g} megapixels" if pixels >= 1_000_000 else f"{pixels} pixels"


# -- decoding --------------------------------------------------------------------------------


@contextlib.contextmanager
def _decoder_output() -> Iterator[list[str]]:
    """Capture what native decoders write to fd 2 (libpng, libjpeg, OpenCV's log) and what
    tifffile logs, for the duration; yields the list the lines are added to on exit."""
    lines: list[str] = []
    tiff_log = logging.getLogger("tifffile")
    handler = _ListHandler(lines)
    with _CAPTURE_LOCK:
        saved_propagate = tiff_log.propagate
        tiff_log.addHandler(handler)
        tiff_log.propagate = False
        try:
            with _native_stderr(lines):
                yield lines
        finally:
            tiff_log.removeHandler(handler)
            tiff_log.propagate = saved_propagate


@contextlib.contextmanager
def _native_stderr(lines: list[str]) -> Iterator[None]:
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield  # no fd 2 to capture (embedded interpreter): the decoder may print
        return
    try:
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
                tmp.seek(0)
                text = tmp.read().decode("utf-8", "replace")
                lines.extend(line.strip() for line in text.splitlines() if line.strip())
    finally:
        os.close(saved)


class _ListHandler(logging.Handler):
    def __init__(self, lines: list[str]) -> None:
        super().__init__(logging.WARNING)
        self._lines = lines

    def emit(self, record: logging.LogRecord) -> None:
        self._lines.append(record.getMessage().splitlines()[0] if record.getMessage() else "")


def _said(lines: list[str]) -> str:
    """The decoder's lines, once each, as one clause."""
    unique = list(dict.fromkeys(line for line in lines if line))
    return "; ".join(unique[:3]) + ("; ..." if len(unique) > 3 else "")


def _warn_if_damaged(name: str, lines: list[str]) -> None:
    damage = [
        line
        for line in lines
        if any(w in line.lower() for w in _DAMAGE_WORDS) and "extraneous bytes" not in line
    ]
    if damage:
        msg = (
            f"{name}: the image decoder reported damage ({_said(damage)}); parts of the image "
            "may be blank"
        )
        warnings.warn(msg, DataQualityWarning, stacklevel=3)


def decode_image(
    data: ImageBytes,
    *,
    name: str,
    flags: int = IMREAD_UNCHANGED,
    max_pixels: int | None = None,
    error: type[InputError] = FormatError,
    hint: str = "the file is damaged or not an image OpenCV reads (PNG, JPEG, TIFF, BMP)",
) -> NDArray[Any]:
    """Encoded image bytes decoded by OpenCV (``cv2.imdecode(data, flags)``: BGR(A) colour),
    after :func:`check_image_header`. Raises ``error`` naming ``name``, with what the decoder
    said and ``hint``, when the bytes do not decode."""
    import cv2

    buf = np.frombuffer(_bytes_view(data), np.uint8)
    check_image_header(buf, name=name, max_pixels=max_pixels, error=error)
    if buf.size == 0:
        msg = f"cannot decode {name}: it is empty (0 bytes); {hint}"
        raise error(msg)
    with _decoder_output() as lines:
        try:
            img = cv2.imdecode(buf, flags)
        except cv2.error as err:
            img = None
            lines.append(str(err).strip().splitlines()[-1] if str(err).strip() else "cv2.error")
    if img is None:
        said = f" ({_said(lines)})" if lines else ""
        msg = f"cannot decode {name}{said}; {hint}"
        raise error(msg)
    _warn_if_damaged(name, lines)
    return np.asarray(img)


def decode_tiff(
    data: ImageBytes,
    *,
    name: str,
    max_pixels: int | None = None,
    error: type[InputError] = FormatError,
    hint: str = "the file is damaged or not a TIFF",
) -> NDArray[Any]:
    """A TIFF's first series decoded by tifffile (every page, in the file's dtype), after
    :func:`check_image_header`. Raises ``error`` naming ``name`` when it does not decode."""
    import tifffile

    check_image_header(data, name=name, max_pixels=max_pixels, error=error)
    with _decoder_output() as lines:
        try:
            img = np.asarray(tifffile.imread(io.BytesIO(_bytes_view(data))))
        except Exception as err:  # tifffile raises many kinds on damaged files
            text = str(err).strip().splitlines()
            lines.insert(0, text[0] if text else type(err).__name__)
            img = None
    if img is None:
        msg = f"cannot decode {name} as a TIFF ({_said(lines)}); {hint}"
        raise error(msg)
    _warn_if_damaged(name, lines)
    return img


def read_image_file(
    path: Path | str,
    *,
    what: str = "image",
    flags: int = IMREAD_UNCHANGED,
    max_pixels: int | None = None,
    error: type[InputError] = FormatError,
    hint: str = "the file is damaged or not an image OpenCV reads (PNG, JPEG, TIFF, BMP)",
) -> NDArray[Any]:
    """An image file decoded by OpenCV (the gate for what ``cv2.imread`` did): a regular file
    (:func:`anomap.inputs.check_input_file`), then :func:`decode_image`."""
    data = read_input_bytes(path, what=what)
    return decode_image(
        data, name=str(path), flags=flags, max_pixels=max_pixels, error=error, hint=hint
    )


def check_npy_header(
    path: Path | str, *, max_pixels: int | None = None, error: type[InputError] = FormatError
) -> tuple[tuple[int, ...], np.dtype[Any]]:
    """(shape, dtype) of a ``.npy`` image file from its header, after checking that its first
    two axes hold at most ``max_pixels`` pixels and that the file holds the data it declares."""
    from numpy.lib import format as npy_format

    p = Path(path)
    size = check_input_file(p, what="image")
    try:
        with p.open("rb") as f:
            version = npy_format.read_magic(f)
            read = (
                npy_format.read_array_header_1_0
                if version == (1, 0)
                else npy_format.read_array_header_2_0
            )
            shape, _, dtype = read(f)
            offset = f.tell()
    except (ValueError, OSError, SyntaxError, EOFError) as err:
        msg = f"{p}: not a readable .npy array ({err}); the file is damaged"
        raise error(msg) from err
    limit = max_image_pixels() if max_pixels is None else max_pixels
    pixels = math.prod(shape[:2]) if shape else 1
    if pixels > limit:
        msg = (
            f"{p}: the .npy header declares an image of shape {shape}, more than the limit of "
            f"{_megapixels(limit)}; the header is corrupt, or for a real image this large set "
            f"{MAX_IMAGE_PIXELS_ENV} (pixels) higher"
        )
        raise error(msg)
    need = math.prod(shape) * dtype.itemsize
    if need > size - offset:
        msg = (
            f"{p}: the .npy header declares shape {shape} of {dtype} ({describe_size(need)}) "
            f"but the file holds only {describe_size(max(0, size - offset))} of data; the file "
            "is truncated"
        )
        raise error(msg)
    return tuple(int(s) for s in shape), dtype
