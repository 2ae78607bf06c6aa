"""The pages' templates: autoescaped, strict about missing variables, all parse, all shipped."""

from __future__ import annotations

import fnmatch
import json
import tomllib
from importlib.resources import files
from pathlib import Path

import jinja2
import pytest

from anomap.jobs.history import site_history, write_history
from anomap.report.html import ReportImage, ReportInput, render_html
from anomap.report.templating import environment, render

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = "<script>alert(1)</script>"


def _templates() -> list[str]:
    """Every template file in report/templates/, relative to it."""
    folder = Path(str(files("anomap.report") / "templates"))
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.j2"))


def test_every_template_parses_and_is_autoescaped() -> None:
    names = _templates()
    assert {"base.html.j2", "report.html.j2", "history.html.j2"} <= set(names)
    env = environment()
    assert sorted(env.list_templates(filter_func=lambda n: n.endswith(".j2"))) == names
    for name in names:
        env.get_template(name)  # compiles, or raises TemplateSyntaxError naming the line
        assert callable(env.autoescape) and env.autoescape(name) is True, name
    assert environment() is env  # built once


def test_every_template_is_package_data() -> None:
    setup = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    globs = setup["package-data"]["anomap"]
    for name in _templates():
        path = f"report/templates/{name}"
        assert any(fnmatch.fnmatch(path, g) and g.count("/") == path.count("/") for g in globs)


def test_report_escapes_what_it_shows() -> None:
    finding = {
        "id": 1,
        "level": "alarm",
        "modalities": [],
        "defect_class": SCRIPT,
        "center": [0.0, 0.0, 0.0],
        "extent": {"size_m": [0.1, 0.1, 0.1]},
        "low_confidence": True,
        "confidence_notes": [SCRIPT],
    }
    text = render_html(
        ReportInput(
            title=SCRIPT,
            findings={"findings": [finding], "reflections": []},
            thumbnails={1: [ReportImage(b"png", f'"{SCRIPT}')]},
            summary=[("recording", f"/data/{SCRIPT}.bag")],
            sections=[(SCRIPT, [(SCRIPT, SCRIPT)])],
            dropped_frames=[{"topic": SCRIPT, "reason": SCRIPT, "frames": 1, "of": 2}],
        )
    )
    assert "<script" not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert 'alt="&#34;&lt;script&gt;' in text  # attribute quotes too
    assert "<title>&lt;script&gt;alert(1)&lt;/script&gt;</title>" in text
    assert text.endswith("</body></html>\n")


def test_history_escapes_folders_and_recordings(tmp_path: Path) -> None:
    out = tmp_path / "<script>"
    out.mkdir()
    manifest = {"schema_version": 1, "recording": f"/data/{SCRIPT}.bag", "recording_start_ns": 0}
    (out / "inspection.json").write_text(json.dumps(manifest))
    alarm = {"id": 1, "level": "alarm", "modalities": ["thermal"], "center": [0.0, 0.0, 0.0]}
    (out / "findings.json").write_text(
        json.dumps({"findings": [alarm | {"peak": {"thermal": 60}}]})
    )
    (page,) = write_history(site_history([out]), html_path=tmp_path / "history.html")
    text = page.read_text()
    assert "<script" not in text
    assert "(recording /data/&lt;script&gt;alert(1)&lt;/script&gt;.bag, start 0 ns" in text
    assert "<small>&lt;script&gt;</small>" in text
    assert text.count("<svg") == 1 and "<polyline" in text  # its sparkline is markup still


def test_a_missing_variable_is_an_error() -> None:
    with pytest.raises(jinja2.UndefinedError, match="'title' is undefined"):
        render("report.html.j2")
    with pytest.raises(jinja2.UndefinedError, match="tolerance_m"):
        render("history.html.j2", inspections=[], tracks=[])
    with pytest.raises(jinja2.UndefinedError, match="polylines"):
        render("partials/sparkline.svg.j2", spark={"width": 1, "height": 1, "dots": []})


def test_no_page_is_built_with_html_escape() -> None:
    src = ROOT / "src" / "anomap"
    assert [p for p in src.rglob("*.py") if "html.escape" in p.read_text()] == []
