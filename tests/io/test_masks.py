"""Mask import: PNG, COCO (polygons, RLE) and YOLO-seg, and write-then-read round trips."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from anomap.detect.registry import SegmentationResult
from anomap.errors import FormatError, InputError
from anomap.io.masks import (
    masks_by_stamp,
    read_coco,
    read_instance_id_png,
    read_mask_folder,
    read_mask_png,
    read_yolo_seg,
    shared_class_names,
    write_coco,
    write_mask_png,
)

NAMES = ("crack", "spall", "rebar")


def _instances(h: int = 40, w: int = 60) -> SegmentationResult:
    masks = np.zeros((3, h, w), dtype=bool)
    masks[0, 5:15, 5:25] = True
    masks[1, 10:30, 20:40] = True  # overlaps the first; higher score wins
    masks[2, 32:38, 50:58] = True
    return SegmentationResult.from_instances(
        masks, [1, 2, 2], height=h, width=w, class_names=NAMES, scores=[0.9, 0.5, 0.7]
    )


def test_from_instances_paints_the_higher_score_on_top() -> None:
    r = _instances()
    assert r.class_names == ("background", *NAMES)
    assert r.n_instances == 3
    assert r.class_id[12, 22] == 1  # crack (0.9) over spall (0.5)
    assert r.instance_id[12, 22] == 1
    assert r.instance_class_ids().tolist() == [1, 2, 2]
    assert int((r.class_id == 1).sum()) == 200


def test_png_class_round_trip_8_and_16_bit(tmp_path: Path) -> None:
    r = _instances()
    write_mask_png(tmp_path / "c.png", r, mode="class")
    back = read_mask_png(tmp_path / "c.png", mode="class", class_names=NAMES)
    assert np.array_equal(back.class_id, r.class_id)
    assert back.class_names == r.class_names
    # instance mode: ids and instance pixels come back (classes from instance_classes)
    write_mask_png(tmp_path / "i.png", r, mode="instance")
    inst = read_mask_png(
        tmp_path / "i.png", mode="instance", class_names=NAMES, instance_classes={1: 1, 2: 2, 3: 2}
    )
    assert np.array_equal(inst.instance_id, r.instance_id)
    assert np.array_equal(inst.class_id, r.class_id)
    # 16-bit: instance ids beyond 255 survive, and are renumbered 1..K in increasing order
    ids = np.zeros((8, 8), dtype=np.int32)
    ids[:4] = 300
    ids[4:, :4] = 7
    big = SegmentationResult(
        (ids > 0).astype(np.int32), ids, np.ones(300, np.float32), ("background", "x")
    )
    write_mask_png(tmp_path / "big.png", big, mode="instance")
    assert Image.open(tmp_path / "big.png").mode.startswith("I")
    got = read_mask_png(tmp_path / "big.png", mode="instance")
    assert got.n_instances == 2
    assert got.instance_id[0, 0] == 2 and got.instance_id[7, 0] == 1
    assert np.array_equal(got.class_id, (ids > 0).astype(np.int32))


def test_palette_and_binary_png(tmp_path: Path) -> None:
    idx = np.zeros((10, 12), dtype=np.uint8)
    idx[2:5, 3:9] = 2
    idx[6:9, 1:4] = 1
    im = Image.fromarray(idx, mode="P")
    im.putpalette([0, 0, 0, 255, 0, 0, 0, 255, 0] + [0] * (256 * 3 - 9))
    im.save(tmp_path / "pal.png")
    r = read_mask_png(tmp_path / "pal.png", mode="class", class_names=("spall", "crack"))
    assert np.array_equal(r.class_id, idx)  # the palette's indices, not its colours
    # a SAM-style 0/255 mask
    sam = (idx == 2).astype(np.uint8) * 255
    Image.fromarray(sam).save(tmp_path / "sam.png")
    b = read_mask_png(tmp_path / "sam.png", mode="binary", class_names=("spall",))
    assert b.class_names == ("background", "spall")
    assert np.array_equal(b.class_id, (idx == 2).astype(np.int32))
    # a red overlay on black works as binary, not as class ids
    rgb = np.zeros((10, 12, 3), dtype=np.uint8)
    rgb[idx == 2] = (255, 0, 0)
    Image.fromarray(rgb).save(tmp_path / "rgb.png")
    assert np.array_equal(read_mask_png(tmp_path / "rgb.png", mode="binary").class_id, b.class_id)
    with pytest.raises(FormatError, match="colour RGB image"):
        read_mask_png(tmp_path / "rgb.png", mode="class")
    with pytest.raises(FormatError, match="pixel value 2 is a class id"):
        read_mask_png(tmp_path / "pal.png", mode="class", class_names=("spall",))


def test_png_bad_files(tmp_path: Path) -> None:
    (tmp_path / "junk.png").write_bytes(b"not a png at all")
    with pytest.raises(FormatError, match=r"junk\.png: not a readable image"):
        read_mask_png(tmp_path / "junk.png")
    with pytest.raises(InputError, match="no such mask file"):
        read_mask_png(tmp_path / "missing.png")


def _coco_doc() -> dict:
    # 6 x 5 image; RLE counts are column-major runs starting with background
    return {
        "images": [
            {"id": 7, "file_name": "a.jpg", "height": 5, "width": 6},
            {"id": 8, "file_name": "empty.jpg", "height": 4, "width": 4},
        ],
        "categories": [{"id": 3, "name": "spall"}, {"id": 1, "name": "crack"}],
        "annotations": [
            {"id": 1, "image_id": 7, "category_id": 3, "segmentation": [[2, 1, 5, 1, 5, 3, 2, 3]]},
            {
                "id": 2,
                "image_id": 7,
                "category_id": 1,
                # column 0: rows 0-1 set; column 1: row 4 set
                "segmentation": {"size": [5, 6], "counts": [0, 2, 7, 1, 20]},
            },
        ],
    }


def test_coco_polygons_and_uncompressed_rle(tmp_path: Path) -> None:
    path = tmp_path / "ann.json"
    path.write_text(json.dumps(_coco_doc()))
    out = read_coco(path)
    assert set(out) == {"a.jpg", "empty.jpg"}
    a = out["a.jpg"]
    assert a.class_names == ("background", "crack", "spall")  # categories sorted by id
    expect = np.zeros((5, 6), dtype=np.int32)
    expect[1:3, 2:5] = 2  # the polygon (x 2..5, y 1..3) covers pixels x 2..4, y 1..2
    expect[0:2, 0] = 1
    expect[4, 1] = 1
    assert np.array_equal(a.class_id, expect)
    assert a.n_instances == 2
    # labelled, nothing found: all background, not missing
    assert out["empty.jpg"].class_id.shape == (4, 4)
    assert not out["empty.jpg"].class_id.any()
    # classes by name onto the caller's ids
    named = read_coco(path, class_names=("spall", "rebar", "crack"))["a.jpg"]
    assert np.array_equal(named.class_id, np.select([expect == 2, expect == 1], [1, 3], 0))
    with pytest.raises(FormatError, match=r"annotations\[1\]: category 'crack' is not one of"):
        read_coco(path, class_names=("spall",))
    # a category that no annotation uses may be missing from class_names
    doc = _coco_doc()
    doc["categories"].append({"id": 9, "name": "graffiti"})
    path.write_text(json.dumps(doc))
    assert (
        read_coco(path, class_names=("spall", "rebar", "crack"))["a.jpg"].class_names[1] == "spall"
    )


def test_coco_round_trip_with_compressed_rle(tmp_path: Path) -> None:
    r = _instances()
    sem = SegmentationResult.from_class_mask(r.class_id, NAMES)
    write_coco(tmp_path / "out.json", {"img1.png": r, "img2.png": sem})
    doc = json.loads((tmp_path / "out.json").read_text())
    assert all(isinstance(a["segmentation"]["counts"], str) for a in doc["annotations"])
    back = read_coco(tmp_path / "out.json")
    b1 = back["img1.png"]
    assert b1.class_names == r.class_names
    assert np.array_equal(b1.class_id, r.class_id)
    assert np.array_equal(b1.instance_id, r.instance_id)
    assert np.allclose(b1.scores, r.scores)
    # a semantic mask comes back with the same classes (one instance per class)
    assert np.array_equal(back["img2.png"].class_id, sem.class_id)


def test_coco_bad_files_name_the_file_and_problem(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(FormatError, match=r"bad\.json: not valid JSON"):
        read_coco(bad)
    doc = _coco_doc()
    doc["annotations"][1]["segmentation"]["counts"] = [0, 2, 7]
    bad.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"annotations\[1\]: RLE counts sum to 9"):
        read_coco(bad)
    doc = _coco_doc()
    doc["annotations"][0]["image_id"] = 99
    bad.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="image_id 99 is not in 'images'"):
        read_coco(bad)
    bad.write_text(json.dumps({"annotations": []}))
    with pytest.raises(FormatError, match="no 'images' list"):
        read_coco(bad)
    doc = _coco_doc()
    doc["annotations"][0]["category_id"] = float("inf")  # json writes Infinity, which it reads
    bad.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"annotations\[0\]"):
        read_coco(bad)


def test_yolo_seg_polygons_and_boxes(tmp_path: Path) -> None:
    txt = tmp_path / "000123.txt"
    # class 1 (spall): the square x 0.2..0.6, y 0.25..0.75 of a 50 x 40 image -> px x 10..29, y 10..29
    # class 0 (crack): a box cx 0.9 cy 0.1 w 0.2 h 0.2 -> px x 40..49, y 0..7
    txt.write_text("1 0.2 0.25 0.6 0.25 0.6 0.75 0.2 0.75\n\n0 0.9 0.1 0.2 0.2\n")
    r = read_yolo_seg(txt, image_size=(50, 40), class_names=("crack", "spall"))
    expect = np.zeros((40, 50), dtype=np.int32)
    expect[10:30, 10:30] = 2
    expect[0:8, 40:50] = 1
    assert np.array_equal(r.class_id, expect)
    assert r.n_instances == 2
    empty = tmp_path / "empty.txt"
    empty.write_text("")
    assert not read_yolo_seg(empty, image_size=(5, 4), class_names=("crack",)).class_id.any()


def test_yolo_bad_lines(tmp_path: Path) -> None:
    txt = tmp_path / "bad.txt"
    txt.write_text("0 0.1 0.1 0.5 0.1 0.5\n")
    with pytest.raises(FormatError, match=r"bad\.txt:1: 5 coordinates"):
        read_yolo_seg(txt, image_size=(10, 10), class_names=("a",))
    txt.write_text("0 0.1 0.1 0.5 0.1 0.5 0.5\n3 0.1 0.1 0.5 0.1 0.5 0.5\n")
    with pytest.raises(FormatError, match=r"bad\.txt:2: class 3 has no name"):
        read_yolo_seg(txt, image_size=(10, 10), class_names=("a",))
    txt.write_text("0 x 0.1 0.5 0.1 0.5 0.5\n")
    with pytest.raises(FormatError, match=r"bad\.txt:1: expected"):
        read_yolo_seg(txt, image_size=(10, 10), class_names=("a",))
    txt.write_text("0 10 10 50 10 50 50\n")
    with pytest.raises(FormatError, match="normalised"):
        read_yolo_seg(txt, image_size=(10, 10), class_names=("a",))


def test_mask_folder_by_stamp(tmp_path: Path) -> None:
    r = _instances()
    write_mask_png(tmp_path / "1700000000000000000.png", r)
    write_coco(tmp_path / "more.json", {"1700000000100000000.jpg": r})
    (tmp_path / "1700000000200000000.txt").write_text("0 0 0 1 0 1 1\n")
    got = read_mask_folder(tmp_path, class_names=NAMES, image_size=(60, 40))
    by_stamp = masks_by_stamp(got)
    assert sorted(by_stamp) == [1700000000000000000, 1700000000100000000, 1700000000200000000]
    assert np.array_equal(by_stamp[1700000000000000000].class_id, r.class_id)
    assert np.array_equal(by_stamp[1700000000100000000].class_id, r.class_id)
    with pytest.raises(InputError, match="not named by its image's stamp"):
        masks_by_stamp({"frame_0001": r})
    assert shared_class_names(got.values()) == ("background", *NAMES)
    other = SegmentationResult.empty(2, 2, ["rust"])
    with pytest.raises(InputError, match="disagree on class names"):
        shared_class_names([r, other])


def test_instance_id_png_keeps_the_raw_16_bit_ids(tmp_path: Path) -> None:
    # the simulator's truth masks: ids as written, 0 "nothing", above 255 too (no renumbering)
    ids = np.zeros((4, 5), np.uint16)
    ids[1:3, 1:4] = 7
    ids[3, :] = 40000
    path = tmp_path / "123.png"
    Image.fromarray(ids).save(path)
    got = read_instance_id_png(path)
    assert got.dtype == np.uint16
    np.testing.assert_array_equal(got, ids)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(InputError, match="PNG"):
        read_instance_id_png(bad)
