"""Masks from labelling tools and models, read into :class:`SegmentationResult` records.

Charron et al. Sec. 3.2.2 labels images with a trained model (DIS-YOLO) or with SAM and a
person's prompts: "The only requirement for the labeling is that pixels be labeled on the image to
quantify some class type." These readers bring such labels in, whatever tool made them:

- PNG (:func:`read_mask_png`): 1/8/16-bit grey or palette images of class ids, instance ids or
  a binary mask (SAM's output, ``mask.png`` of most tools);
- COCO (:func:`read_coco`): ``annotations`` with polygons or RLE (compressed ``counts``
  strings and uncompressed lists), for instance CVAT, Label Studio, SAM's own exports;
- YOLO-seg (:func:`read_yolo_seg`): one ``cls x1 y1 x2 y2 ...`` line per instance, coordinates
  normalised to the image (ultralytics' label format; 5-number lines are YOLO boxes).

Writers (:func:`write_mask_png`, :func:`write_coco`) make files the readers read back to the
same masks. RLE and polygons are decoded by pycocotools (the COCO reference implementation, so
a polygon covers exactly the pixels the COCO tools say it does).

Class ids: the ``class_names`` a reader is given are the object classes, ids 1, 2, ... (id 0 is
background); see docs/models-and-masks.md for how each format's classes map onto them.
A file that cannot be read raises one FormatError naming the file and the problem.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.segmentation import BACKGROUND, MaskWindow, SegmentationResult
from anomap.errors import FormatError, InputError
from anomap.inputs import read_input_bytes
from anomap.io.atomic import atomic_path, atomic_write_text
from anomap.io.images import check_image_header, read_image_file

PngMode = Literal["instance", "class", "binary"]


# ----------------------------------------------------------------------------------------------
# PNG


def _open_png(path: Path, *, palette_to_grey: bool = False) -> tuple[NDArray[Any], str]:
    """(pixel array, PIL mode) of an image file; InputError when missing, FormatError when
    unreadable. palette_to_grey: palette images as their grey levels, not their indices."""
    import io

    from PIL import Image, UnidentifiedImageError

    if not path.exists():
        msg = f"{path}: no such mask file"
        raise InputError(msg)
    data = read_input_bytes(path, what="mask file")
    check_image_header(data, name=str(path))
    try:
        with Image.open(io.BytesIO(data)) as im:
            im.load()
            mode = im.mode
            arr = np.asarray(im.convert("L") if palette_to_grey and mode == "P" else im)
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as err:
        msg = f"{path}: not a readable image ({(str(err).splitlines() or [repr(err)])[0]})"
        raise FormatError(msg) from err
    except Image.DecompressionBombError as err:  # formats without a header check of ours
        msg = f"{path}: {err}; is it the right file?"
        raise FormatError(msg) from err
    return arr, mode


def _read_png_values(path: Path) -> NDArray[np.int64]:
    """(H, W) integer pixel values of a 1/8/16-bit grey or palette PNG (palette: the indices)."""
    arr, mode = _open_png(path)
    if mode in ("RGB", "RGBA", "LA"):
        chans = arr[:, :, :3] if mode != "LA" else arr[:, :, :1]
        if mode == "LA" or np.all(chans == chans[:, :, :1]):
            return chans[:, :, 0].astype(np.int64)
        msg = (
            f"{path}: a colour {mode} image, not a mask; save masks as grey (class or instance "
            "ids) or palette PNGs, or read it with mode='binary'"
        )
        raise FormatError(msg)
    if arr.ndim != 2:
        msg = f"{path}: a mask must be one channel, got {mode} with shape {arr.shape}"
        raise FormatError(msg)
    return arr.astype(np.int64)


def read_mask_png(
    path: Path | str,
    *,
    mode: PngMode = "class",
    class_names: Sequence[str] | None = None,
    instance_classes: Mapping[int, int] | None = None,
) -> SegmentationResult:
    """A mask image as a segmentation.

    mode: ``class``: pixel values are class ids (0 background), no instances; ``instance``:
    values are instance ids (0 none), renumbered 1..K in increasing order, each of class
    ``instance_classes[value]`` (default 1); ``binary``: any non-zero value (any channel of a
    colour image) is class 1, e.g. a SAM mask saved as 0/255.
    class_names: the object classes, ids 1.. (None: ``class_<id>`` for ``class``, ``object``
    for the others). A value without a name raises FormatError.
    """
    p = Path(path)
    if mode == "binary":
        values = _read_binary_png(p)
    elif mode in ("class", "instance"):
        values = _read_png_values(p)
    else:
        msg = f"mask mode {mode!r} is not one of instance, class, binary"
        raise InputError(msg)
    if mode == "class":
        top = int(values.max()) if values.size else 0
        names = (
            tuple(class_names)
            if class_names is not None
            else tuple(f"class_{i}" for i in range(1, top + 1))
        )
        if top > len(names):
            msg = (
                f"{p}: pixel value {top} is a class id, but only {len(names)} class names are "
                f"given ({', '.join(names) or 'none'})"
            )
            raise FormatError(msg)
        return SegmentationResult.from_class_mask(values, names)
    names = tuple(class_names) if class_names is not None else ("object",)
    if mode == "binary":
        return SegmentationResult.from_class_mask((values != 0).astype(np.int32), names)
    ids, inst = np.unique(values, return_inverse=True)
    inst = inst.reshape(values.shape).astype(np.int32)
    if ids.size and ids[0] != 0:
        inst += 1  # no background pixel: every value is an instance
        ids = np.concatenate([[0], ids])
    lookup = instance_classes or {}
    cls_of = np.array([0] + [int(lookup.get(int(v), 1)) for v in ids[1:]], dtype=np.int64)
    if cls_of.size and int(cls_of.max()) > len(names):
        msg = f"{p}: instance class id {int(cls_of.max())} has no name in {names}"
        raise FormatError(msg)
    return SegmentationResult(
        cls_of[inst].astype(np.int32),
        inst.astype(np.int32),
        np.ones(ids.size - 1, np.float32),
        (BACKGROUND, *names),
    )


def _read_binary_png(path: Path) -> NDArray[np.int64]:
    arr, _ = _open_png(path, palette_to_grey=True)
    if arr.ndim == 3:
        arr = arr[:, :, : min(3, arr.shape[2])].max(axis=2)
    nonzero: NDArray[np.int64] = (arr != 0).astype(np.int64)
    return nonzero


def read_instance_id_png(path: Path | str) -> NDArray[np.uint16]:
    """A 16-bit single-channel PNG of instance ids, 0 "nothing" (the simulator's
    ``truth/masks/<sensor>/<stamp>.png``, a recording's imported masks): (H, W) uint16, the
    raw values (no renumbering, unlike :func:`read_mask_png` with ``mode="instance"``)."""
    mask = read_image_file(path, what="mask", error=InputError, hint="is it a PNG?")
    return np.asarray(mask, dtype=np.uint16)


def write_mask_png(
    path: Path | str, result: SegmentationResult, *, mode: Literal["class", "instance"] = "class"
) -> Path:
    """Write class ids (or instance ids) as a grey PNG: 8-bit when they fit, else 16-bit.

    Atomic. Raises InputError for ids above 65535.
    """
    import cv2

    ids = result.labels(mode)
    top = int(ids.max()) if ids.size else 0
    if top > 65535:
        msg = f"{mode} ids up to {top} do not fit a 16-bit PNG"
        raise InputError(msg)
    img: NDArray[np.unsignedinteger[Any]] = ids.astype(np.uint8 if top < 256 else np.uint16)
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - only without PNG support in OpenCV
        msg = "OpenCV could not encode a PNG; reinstall opencv-python-headless"
        raise InputError(msg)
    target = Path(path)
    with atomic_path(target, suffix=".png") as tmp:
        tmp.write_bytes(bytes(buf))
    return target


# ----------------------------------------------------------------------------------------------
# COCO


def _coco_fail(path: Path, problem: str) -> FormatError:
    return FormatError(f"{path}: {problem}")


def _coco_decode(rle: Any) -> NDArray[np.uint8]:
    """pycocotools' decode, without the DeprecationWarning it gives under numpy 2."""
    import warnings

    from pycocotools import mask as coco_mask

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="pycocotools")
        return np.asarray(coco_mask.decode(rle), dtype=np.uint8)


def _decode_segmentation(seg: Any, height: int, width: int, where: str) -> NDArray[np.bool_]:
    """(H, W) bool of a COCO segmentation: polygons, uncompressed or compressed RLE."""
    from pycocotools import mask as coco_mask

    if isinstance(seg, list):
        polys = [[float(v) for v in poly] for poly in seg if len(poly) >= 6]
        if not polys:
            msg = f"{where}: no polygon with at least 3 points"
            raise ValueError(msg)
        if any(len(p) % 2 for p in polys):
            msg = f"{where}: a polygon has an odd number of coordinates"
            raise ValueError(msg)
        rles = coco_mask.frPyObjects(polys, height, width)
        rle = coco_mask.merge(rles)
    elif isinstance(seg, dict) and "counts" in seg and "size" in seg:
        h, w = (int(v) for v in seg["size"])
        if (h, w) != (height, width):
            msg = f"{where}: RLE size {h}x{w} (h x w) differs from the image's {height}x{width}"
            raise ValueError(msg)
        counts = seg["counts"]
        if isinstance(counts, list):
            if sum(int(c) for c in counts) != h * w:
                msg = f"{where}: RLE counts sum to {sum(counts)}, not {h} x {w} pixels"
                raise ValueError(msg)
            rle = coco_mask.frPyObjects({"size": [h, w], "counts": counts}, h, w)
        elif isinstance(counts, str | bytes):
            raw = counts.encode("ascii") if isinstance(counts, str) else counts
            rle = {"size": [h, w], "counts": raw}
        else:
            msg = f"{where}: RLE counts must be a string or a list of run lengths"
            raise ValueError(msg)
    else:
        msg = f"{where}: segmentation must be a list of polygons or an RLE with size and counts"
        raise ValueError(msg)
    m = _coco_decode(rle)
    if m.ndim == 3:
        m = m[:, :, 0]
    if m.shape != (height, width):
        msg = f"{where}: decoded to {m.shape[1]}x{m.shape[0]}, not the image's {width}x{height}"
        raise ValueError(msg)
    out: NDArray[np.bool_] = m.astype(bool)
    return out


def _window(m: NDArray[np.bool_]) -> MaskWindow:
    """The smallest window holding all of a full-image mask (keeps many instances small)."""
    rows = np.flatnonzero(m.any(axis=1))
    if rows.size == 0:
        return MaskWindow(0, 0, np.zeros((0, 0), dtype=bool))
    cols = np.flatnonzero(m.any(axis=0))
    y0, y1, x0, x1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    return MaskWindow(y0, x0, np.ascontiguousarray(m[y0:y1, x0:x1]))


def read_coco(
    path_json: Path | str, *, class_names: Sequence[str] | None = None
) -> dict[str, SegmentationResult]:
    """Every image of a COCO instances file: ``file_name`` -> its segmentation.

    Each annotation is one instance (``score`` when present, else 1.0; overlaps go to the
    higher score, then the later annotation). An image listed without annotations is all
    background: it was labelled and holds nothing. Class ids: with ``class_names`` None, the
    categories sorted by id become 1, 2, ... (names from the file); with ``class_names``, each
    category goes to the id of its name (an annotation of a category not among them raises
    FormatError; unused categories may be missing from ``class_names``).
    Raises FormatError naming the file for bad JSON or a bad annotation.
    """
    p = Path(path_json)
    if not p.is_file():
        msg = f"{p}: no such COCO file"
        raise InputError(msg)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise _coco_fail(p, f"not valid JSON ({err})") from err
    if not isinstance(doc, dict) or not isinstance(doc.get("images"), list):
        raise _coco_fail(p, "no 'images' list; is it a COCO instances file?")
    categories = doc.get("categories") or []
    try:
        cat_names = {int(c["id"]): str(c.get("name", f"class_{c['id']}")) for c in categories}
    except (TypeError, KeyError, ValueError, OverflowError) as err:
        raise _coco_fail(p, f"bad 'categories' entry ({err})") from err
    if class_names is None:
        ordered = sorted(cat_names)
        names = tuple(cat_names[c] for c in ordered)
        cat_to_id = {c: i + 1 for i, c in enumerate(ordered)}
    else:
        names = tuple(class_names)
        by_name = {n: i + 1 for i, n in enumerate(names)}
        # a category no annotation uses may be left out of class_names (tools export them all)
        cat_to_id = {c: by_name[n] for c, n in cat_names.items() if n in by_name}
    images: dict[int, tuple[str, int, int]] = {}
    for k, im in enumerate(doc["images"]):
        try:
            images[int(im["id"])] = (str(im["file_name"]), int(im["height"]), int(im["width"]))
        except (TypeError, KeyError, ValueError, OverflowError) as err:
            raise _coco_fail(p, f"images[{k}] needs id, file_name, height, width ({err})") from err
    per_image: dict[int, list[tuple[int, NDArray[np.bool_], float]]] = {i: [] for i in images}
    for k, ann in enumerate(doc.get("annotations") or []):
        where = f"annotations[{k}]"
        try:
            image_id = int(ann["image_id"])
            cat = int(ann["category_id"])
            if image_id not in images:
                msg = f"{where}: image_id {image_id} is not in 'images'"
                raise ValueError(msg)
            if cat not in cat_names:
                msg = f"{where}: category_id {cat} is not in 'categories'"
                raise ValueError(msg)
            if cat not in cat_to_id:
                msg = (
                    f"{where}: category {cat_names[cat]!r} is not one of the classes "
                    f"{', '.join(names)}"
                )
                raise ValueError(msg)
            _, h, w = images[image_id]
            m = _decode_segmentation(ann["segmentation"], h, w, where)
            score = float(ann.get("score", 1.0))
        except (TypeError, KeyError, ValueError, OverflowError) as err:
            problem = str(err) if isinstance(err, ValueError) else f"{where}: {err!r}"
            raise _coco_fail(p, problem) from err
        per_image[image_id].append((cat_to_id[cat], m, score))
    out: dict[str, SegmentationResult] = {}
    for image_id, (file_name, h, w) in images.items():
        anns = per_image[image_id]
        out[file_name] = SegmentationResult.from_instances(
            [_window(m) for _, m, _ in anns],
            [c for c, _, _ in anns],
            height=h,
            width=w,
            class_names=names,
            scores=[s for _, _, s in anns],
        )
    return out


def write_coco(path: Path | str, results: Mapping[str, SegmentationResult]) -> Path:
    """A COCO instances file of the results (keyed by file name), masks as compressed RLE.

    Each instance is one annotation (its class the most common class of its pixels, its score
    written); class pixels outside every instance become one annotation per class. Category
    ids are the class ids. All results must share their class names. Atomic.
    """
    from pycocotools import mask as coco_mask

    names: tuple[str, ...] | None = None
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for image_id, (file_name, r) in enumerate(results.items(), start=1):
        if names is None:
            names = r.class_names
        elif r.class_names != names:
            msg = f"{file_name}: class names {r.class_names} differ from {names}"
            raise InputError(msg)
        images.append(
            {"id": image_id, "file_name": file_name, "height": r.height, "width": r.width}
        )
        inst_cls = r.instance_class_ids()
        parts: list[tuple[int, NDArray[np.bool_], float | None]] = [
            (int(inst_cls[k]), r.instance_id == k + 1, float(r.scores[k]))
            for k in range(r.n_instances)
        ]
        loose = (r.instance_id == 0) & (r.class_id > 0)
        parts += [(int(c), loose & (r.class_id == c), None) for c in np.unique(r.class_id[loose])]
        for cat, m, score in parts:
            rle = coco_mask.encode(np.asfortranarray(m.astype(np.uint8)))
            ann: dict[str, Any] = {
                "id": len(annotations) + 1,
                "image_id": image_id,
                "category_id": cat,
                "segmentation": {"size": [r.height, r.width], "counts": rle["counts"].decode()},
                "area": int(m.sum()),
                "bbox": [float(v) for v in coco_mask.toBbox(rle)],
                "iscrowd": 0,
            }
            if score is not None:
                ann["score"] = score
            annotations.append(ann)
    cats = [{"id": i, "name": n} for i, n in enumerate(names or (BACKGROUND,)) if i > 0]
    doc = {"images": images, "annotations": annotations, "categories": cats}
    return atomic_write_text(path, json.dumps(doc) + "\n")


# ----------------------------------------------------------------------------------------------
# YOLO


def read_yolo_seg(
    txt_path: Path | str, *, image_size: tuple[int, int], class_names: Sequence[str]
) -> SegmentationResult:
    """A YOLO label file of one image as instances.

    txt_path: one instance per line, ``cls x1 y1 x2 y2 ...`` with coordinates normalised to
    [0, 1] of the image (segmentation), or ``cls cx cy w h`` (a box). image_size: (W, H) of the
    image in pixels. class_names: YOLO's ``names`` in order; YOLO class k is id k + 1. An empty
    file is an image labelled with nothing (all background). Raises FormatError naming the file
    and line for a malformed line or a class index without a name.
    """
    from pycocotools import mask as coco_mask

    p = Path(txt_path)
    W, H = (int(v) for v in image_size)
    if not p.is_file():
        msg = f"{p}: no such YOLO label file"
        raise InputError(msg)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        msg = f"{p}: cannot read it as text ({err})"
        raise FormatError(msg) from err
    names = tuple(class_names)
    masks: list[MaskWindow] = []
    classes: list[int] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        try:
            k = int(fields[0])
            coords = np.array([float(v) for v in fields[1:]], dtype=np.float64)
        except ValueError as err:
            msg = f"{p}:{lineno}: expected 'class x1 y1 x2 y2 ...' numbers, got {line.strip()!r}"
            raise FormatError(msg) from err
        if not 0 <= k < len(names):
            msg = f"{p}:{lineno}: class {k} has no name; class_names has {len(names)} (0-based)"
            raise FormatError(msg)
        if coords.size == 4:
            cx, cy, bw, bh = coords
            coords = np.array(
                [cx - bw / 2, cy - bh / 2, cx + bw / 2, cy - bh / 2,
                 cx + bw / 2, cy + bh / 2, cx - bw / 2, cy + bh / 2]
            )  # fmt: skip
        elif coords.size < 6 or coords.size % 2:
            msg = (
                f"{p}:{lineno}: {coords.size} coordinates; a polygon needs an even number, at "
                "least 6 (3 points), a box 4"
            )
            raise FormatError(msg)
        if np.any(~np.isfinite(coords)) or coords.min() < -0.01 or coords.max() > 1.01:
            msg = f"{p}:{lineno}: coordinates must be normalised to [0, 1] of the image"
            raise FormatError(msg)
        poly = (coords.reshape(-1, 2) * np.array([W, H])).reshape(-1)
        rle = coco_mask.frPyObjects([poly.tolist()], H, W)
        m = _coco_decode(coco_mask.merge(rle)).astype(bool)
        masks.append(_window(m))
        classes.append(k + 1)
    return SegmentationResult.from_instances(masks, classes, height=H, width=W, class_names=names)


# ----------------------------------------------------------------------------------------------
# folders of masks: anomap inspect --masks DIR

_STAMP = re.compile(r"^\d+$")


def read_mask_folder(
    folder: Path | str,
    *,
    class_names: Sequence[str] | None = None,
    png_mode: PngMode = "class",
    image_size: tuple[int, int] | None = None,
) -> dict[str, SegmentationResult]:
    """Every mask in a folder, keyed by image name (the file stem, or COCO's file name stem).

    Reads ``*.png`` (``png_mode``), ``*.txt`` (YOLO-seg; needs ``image_size`` (W, H)) and
    ``*.json`` (COCO; all its images). ``class_names``: the object classes (YOLO needs them).
    Raises InputError for an empty folder or a name given twice.
    """
    root = Path(folder)
    if not root.is_dir():
        msg = f"{root}: no such mask folder"
        raise InputError(msg)
    out: dict[str, SegmentationResult] = {}

    def add(name: str, result: SegmentationResult, source: Path) -> None:
        if name in out:
            msg = f"{source}: a second mask for image {name!r}; keep one mask file per image"
            raise InputError(msg)
        out[name] = result

    for f in sorted(root.iterdir()):
        suffix = f.suffix.lower()
        if suffix == ".png":
            add(f.stem, read_mask_png(f, mode=png_mode, class_names=class_names), f)
        elif suffix == ".json":
            for file_name, r in read_coco(f, class_names=class_names).items():
                add(Path(file_name).stem, r, f)
        elif suffix == ".txt":
            if image_size is None or class_names is None:
                msg = f"{f}: YOLO labels need the image size (W, H) and the class names"
                raise InputError(msg)
            add(f.stem, read_yolo_seg(f, image_size=image_size, class_names=class_names), f)
    if not out:
        msg = f"{root}: no masks (*.png, *.json COCO, *.txt YOLO) in the folder"
        raise InputError(msg)
    return out


def masks_by_stamp(masks: Mapping[str, SegmentationResult]) -> dict[int, SegmentationResult]:
    """Masks keyed by image name -> by stamp (ns), for names that are stamps (folder format:
    ``1700000000123456789.png``). Raises InputError naming a name that is not a stamp."""
    out: dict[int, SegmentationResult] = {}
    for name, r in masks.items():
        if not _STAMP.match(name):
            msg = (
                f"mask {name!r} is not named by its image's stamp in nanoseconds "
                "(e.g. 1700000000123456789.png); name masks like the images of the folder format"
            )
            raise InputError(msg)
        out[int(name)] = r
    return out


def shared_class_names(results: Iterable[SegmentationResult]) -> tuple[str, ...]:
    """The class names all results share (InputError when they differ)."""
    names: tuple[str, ...] | None = None
    for r in results:
        if names is None:
            names = r.class_names
        elif r.class_names != names:
            msg = f"masks disagree on class names: {names} and {r.class_names}"
            raise InputError(msg)
    return names or (BACKGROUND,)
