"""The CrackForest dataset (Shi et al. 2016; Cui et al. 2015): road images and crack labels.

Layout of a CrackForest folder (as distributed, 118 road images of 480 x 320 px; the copy in
``../shared/data/cracks/crackforest`` holds the 59 that have labels)::

    image/NNN.jpg          RGB road surface image
    seg/NNN.seg            labels as a Berkeley Segmentation Dataset (BSDS) ".seg" ascii file
    groundTruth/NNN.mat    the same labels as a BSDS MATLAB struct (Segmentation, Boundaries)

A ``.seg`` file is a header (``width``, ``height``, ``segments``, ``format ascii cr``, ...) ended by
``data``, then one run per line: ``segment row col_first col_last`` (0-based, inclusive). Segment
0 is the road, 1 the crack; two images (040, 054) have a segment 2 of a few pixels, a second
crack label of the annotator. ``groundTruth/*.mat`` holds the same labels +1 (1-based, MATLAB).
:func:`crack_mask` counts every segment but 0 as crack, which is what the published evaluations
use (the ``.mat`` files' ``Segmentation > 1``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from anomap.errors import FormatError, InputError
from anomap.inputs import check_input_file
from anomap.io.images import max_image_pixels, read_image_file

_REQUIRED_HEADER = ("width", "height")


@dataclass(frozen=True)
class CrackForestSample:
    """One labelled image: ``image_rgb`` (H, W, 3) uint8, ``labels`` (H, W) int32 segment ids."""

    name: str
    image_rgb: np.ndarray
    labels: np.ndarray

    @property
    def crack(self) -> np.ndarray:
        """(H, W) bool: the crack pixels (every segment but the road, 0)."""
        return crack_mask(self.labels)


def crack_mask(labels: np.ndarray) -> np.ndarray:
    """(H, W) bool crack mask from (H, W) integer segment labels of a ``.seg`` file (0 = road)."""
    result: np.ndarray = np.asarray(labels) != 0
    return result


def parse_seg(text: str, *, source: str = "<seg>") -> np.ndarray:
    """Labels (height, width) int32 from the text of a BSDS ``.seg`` file.

    Pixels no run covers keep label 0. Raises FormatError naming ``source`` for a missing header
    key, a non-ascii format, or a run outside the image.
    """
    lines = text.splitlines()
    header: dict[str, str] = {}
    start = None
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped == "data":
            start = i + 1
            break
        if stripped:
            key, _, value = stripped.partition(" ")
            header[key.lower()] = value.strip()
    missing = [k for k in _REQUIRED_HEADER if k not in header]
    if start is None or missing:
        what = "no 'data' line" if start is None else f"no {', '.join(missing)} in the header"
        msg = f"{source}: not a BSDS .seg file ({what}); expected a header ended by 'data'"
        raise FormatError(msg)
    fmt = header.get("format", "ascii cr")
    if not fmt.startswith("ascii"):
        msg = f"{source}: .seg format {fmt!r} is not supported; only 'ascii cr' files can be read"
        raise FormatError(msg)
    try:
        width, height = int(header["width"]), int(header["height"])
        body = " ".join(lines[start:])
        runs = np.array(body.split(), dtype=np.int64).reshape(-1, 4)
    except ValueError as err:
        msg = f"{source}: the .seg body must be lines of four integers 'segment row col1 col2'"
        raise FormatError(msg) from err
    # the header sizes the label image: refuse what no image is before allocating it
    if width < 1 or height < 1 or width * height > max_image_pixels():
        msg = (
            f"{source}: the .seg header declares a {width} x {height} image; it must be at "
            f"least 1 x 1 and at most {max_image_pixels()} pixels (ANOMAP_MAX_IMAGE_PIXELS)"
        )
        raise FormatError(msg)
    labels = np.zeros((height, width), dtype=np.int32)
    if runs.size == 0:
        return labels
    seg, row, c1, c2 = runs.T
    bad = (row < 0) | (row >= height) | (c1 < 0) | (c2 >= width) | (c2 < c1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        msg = (
            f"{source}: run {runs[k].tolist()} lies outside the {width} x {height} image "
            "(rows and columns are 0-based, col2 inclusive)"
        )
        raise FormatError(msg)
    # one flat index range per run; runs never overlap in BSDS files, later runs win if they do
    lengths = c2 - c1 + 1
    offsets = np.repeat(row * width + c1 - np.cumsum(lengths) + lengths, lengths)
    flat = offsets + np.arange(int(lengths.sum()))
    labels.reshape(-1)[flat] = np.repeat(seg, lengths).astype(np.int32)
    return labels


def read_seg(path: Path | str) -> np.ndarray:
    """Labels (H, W) int32 of a BSDS ``.seg`` file; see :func:`parse_seg`."""
    p = Path(path)
    check_input_file(p, what="CrackForest seg file")
    try:
        text = p.read_text(encoding="latin-1")
    except OSError as err:
        msg = f"cannot read {p}: {err.strerror}; check the path of the CrackForest seg/ file"
        raise InputError(msg) from err
    return parse_seg(text, source=str(p))


def read_groundtruth_mat(path: Path | str) -> np.ndarray:
    """Labels (H, W) int32 from a BSDS ``groundTruth/*.mat`` (its ``Segmentation`` - 1).

    Subtracting 1 makes them equal to the ``.seg`` labels (road 0). Raises FormatError when the
    file has no ``groundTruth`` struct with a ``Segmentation`` field.
    """
    import scipy.io

    p = Path(path)
    try:
        mat = scipy.io.loadmat(str(p))
        seg = np.asarray(mat["groundTruth"][0, 0]["Segmentation"])
        while seg.dtype == object:  # older scipy keeps one more level of 1 x 1 cell arrays
            seg = np.asarray(seg.flat[0])
    except (OSError, ValueError) as err:
        msg = f"cannot read {p} as a MATLAB file: {err}; is it a CrackForest groundTruth/*.mat?"
        raise FormatError(msg) from err
    except (KeyError, IndexError) as err:
        msg = f"{p}: no groundTruth.Segmentation in the file; is it a BSDS ground-truth .mat?"
        raise FormatError(msg) from err
    return seg.astype(np.int32) - 1


def read_image_rgb(path: Path | str) -> np.ndarray:
    """(H, W, 3) uint8 RGB image read with OpenCV; InputError when it cannot be decoded."""
    import cv2

    bgr = read_image_file(
        path, flags=cv2.IMREAD_COLOR, error=InputError, hint="is it a CrackForest image/*.jpg?"
    )
    return np.ascontiguousarray(bgr[:, :, ::-1])


def sample_names(root: Path | str) -> list[str]:
    """Sorted names (``001``, ...) of the ``root/image`` images that have a ``root/seg`` label."""
    r = Path(root)
    if not (r / "image").is_dir() or not (r / "seg").is_dir():
        msg = f"{r} is not a CrackForest folder: it needs image/ and seg/ subfolders"
        raise InputError(msg)
    images = {p.stem for p in (r / "image").glob("*.jpg")}
    segs = {p.stem for p in (r / "seg").glob("*.seg")}
    return sorted(images & segs)


def read_sample(root: Path | str, name: str, *, labels_from: str = "seg") -> CrackForestSample:
    """One image and its labels; ``labels_from`` is ``"seg"`` (default) or ``"mat"``."""
    r = Path(root)
    image = read_image_rgb(r / "image" / f"{name}.jpg")
    if labels_from == "seg":
        labels = read_seg(r / "seg" / f"{name}.seg")
    elif labels_from == "mat":
        labels = read_groundtruth_mat(r / "groundTruth" / f"{name}.mat")
    else:
        msg = f"labels_from must be 'seg' or 'mat', not {labels_from!r}"
        raise InputError(msg)
    if labels.shape != image.shape[:2]:
        msg = (
            f"{name}: labels are {labels.shape[1]} x {labels.shape[0]} but the image is "
            f"{image.shape[1]} x {image.shape[0]}; the seg file belongs to another image"
        )
        raise FormatError(msg)
    return CrackForestSample(name=name, image_rgb=image, labels=labels)


def iter_samples(root: Path | str, *, labels_from: str = "seg") -> Iterator[CrackForestSample]:
    """Every labelled sample of a CrackForest folder, in name order."""
    for name in sample_names(root):
        yield read_sample(root, name, labels_from=labels_from)
