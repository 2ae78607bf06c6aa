"""report.html: one self-contained, well-formed page with the findings and embedded images."""

from __future__ import annotations

import base64
from html.parser import HTMLParser

import numpy as np

from anomap.report.html import ReportImage, ReportInput, render_html
from anomap.report.render import encode_png

_VOID = {"meta", "img", "br", "link", "input", "hr"}


class _Checker(HTMLParser):
    """Tags balance; collects img sources, table rows and text."""

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.images: list[str] = []
        self.rows = 0
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "img":
            self.images.append(dict(attrs).get("src") or "")
        if tag == "tr":
            self.rows += 1
        if tag not in _VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag: str) -> None:
        if tag in _VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:]}")
            return
        self.stack.pop()

    def handle_data(self, data: str) -> None:
        self.text.append(data)


def _doc() -> dict[str, object]:
    box = {"center": [1, 2, 3], "axes": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "size_m": [0.1] * 3}
    finding = {
        "id": 1,
        "level": "alarm",
        "modalities": ["thermal", "acoustic"],
        "center": [1.0, 2.0, 3.0],
        "extent": box,
        "peak": {"thermal": 68.2, "acoustic": 61.0},
        "views": {"thermal": 9, "acoustic": 5},
        "point_count": 40,
        "area_m2": 0.02,
        "low_confidence": False,
        "confidence_notes": [],
    }
    warning = finding | {
        "id": 2, "level": "warning", "modalities": ["thermal"], "peak": {"thermal": 40.0},
        "contrast_c": 18.0, "low_confidence": True, "confidence_notes": ["<few> views"],
    }  # fmt: skip
    reflection = {"id": 1, "position": [1, 2, -3], "mirrored_position": [1, 2, 3],
                  "finding_id": 1, "peak_db": 55.0, "points_removed": 12}  # fmt: skip
    return {
        "alarm_levels": {"thermal_c": 50.0, "acoustic_db": 50.0},
        "findings": [finding, warning],
        "reflections": [reflection],
    }


def test_report_is_well_formed_and_self_contained() -> None:
    png = encode_png(np.zeros((4, 6, 3), np.uint8))
    text = render_html(
        ReportInput(
            title="inspection <test>",
            findings=_doc(),
            overview=[ReportImage(png, "Top view")],
            thumbnails={1: [ReportImage(png, "thermal frame 3")]},
            summary=[("map points", "123")],
        )
    )
    checker = _Checker()
    checker.feed(text)
    checker.close()
    assert checker.errors == [] and checker.stack == []
    assert len(checker.images) == 2
    for src in checker.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]) == png
    body = "".join(checker.text)
    assert "inspection <test>" in body  # escaped in the source, shown as written
    assert "<few> views" in body
    assert "thermal 68.2 °C" in body and "acoustic 61.0 dB" in body
    assert "2 alarm" not in body and "1 alarm(s), 1 warning(s), 1 acoustic reflection" in body
    assert checker.rows == 1 + 2 + 1 + 1  # header + findings, header + reflection
    assert "http://" not in text and "https://" not in text  # nothing to fetch


def test_empty_report_says_so() -> None:
    text = render_html(ReportInput(title="t", findings={"findings": [], "reflections": []}))
    assert "No alarms and no warnings." in text and "None." in text
