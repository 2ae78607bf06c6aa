from __future__ import annotations

import math

import numpy as np
import pytest

from anomap.core.findings import Finding
from anomap.errors import InputError
from anomap.quantify import DefectMeasurement, QuantifyConfig, quantify_defects, to_findings
from anomap.quantify.synthetic import (
    jagged_crack,
    label_crack,
    label_shape,
    label_spall,
    labelled_map,
    random_rotation,
    smooth_crack,
)

NAMES = {1: "patch", 2: "spall", 3: "crack"}


def _only(ms: list[DefectMeasurement], cls: str) -> DefectMeasurement:
    same = [m for m in ms if m.class_name == cls]
    assert len(same) == 1, [(m.class_name, m.n_points) for m in ms]
    return same[0]


@pytest.mark.parametrize("kind", ["rect", "ellipse"])
def test_patch_area_within_2_percent(kind: str) -> None:
    rng = np.random.default_rng(11 if kind == "rect" else 12)
    errors = []
    for _ in range(4):
        s = float(rng.uniform(0.005, 0.01))
        a = float(rng.uniform(0.2, 0.6))
        b = a * float(rng.uniform(0.4, 1.0))
        m = labelled_map(
            rng,
            half_extent_m=0.6 * a + 0.1,
            spacing_m=s,
            jitter_m=0.2 * s,
            noise_m=float(rng.uniform(0.001, 0.002)),
        )
        truth = label_shape(m, kind=kind, size_m=(a, b), angle_rad=float(rng.uniform(0, 3)))
        got = _only(quantify_defects(m.points, m.class_id, class_names=NAMES), "patch")
        errors.append(got.area_m2 / truth - 1)
        assert got.area_m2 == pytest.approx(truth, rel=0.03)
        assert got.convex_area_m2 == pytest.approx(truth, rel=0.06 if kind == "rect" else 0.04)
        assert got.spacing_m == pytest.approx(s, rel=0.03)
        assert abs(abs(float(np.dot(got.normal, m.R[2]))) - 1) < 1e-3
        if kind == "rect":
            assert got.box_width_m == pytest.approx(b, abs=max(0.02 * b, 0.5 * s))
            assert got.box_length_m == pytest.approx(a, abs=max(0.02 * a, 0.5 * s))
            assert got.box_area_m2 == pytest.approx(got.box_width_m * got.box_length_m)
        assert got.length_m is None
        assert got.depth_m is None
    assert abs(float(np.median(errors))) < 0.02


def test_rim_correction_fixes_the_hull_underestimate() -> None:
    # the region through the outermost points misses about half a spacing around the rim; the
    # raster grown by s/2 (and the point count) have no such bias
    rng = np.random.default_rng(5)
    raw = QuantifyConfig(rim_spacings=0.0, concave_method="raster")
    fixed = QuantifyConfig(concave_method="raster")
    counted = QuantifyConfig()
    err: dict[str, list[float]] = {"raw": [], "fixed": [], "count": []}
    for k in range(8):
        s = float(rng.uniform(0.008, 0.01))
        a = float(rng.uniform(0.15, 0.4))
        m = labelled_map(
            rng, half_extent_m=0.6 * a + 0.05, spacing_m=s, jitter_m=0.2 * s, noise_m=0.001
        )
        truth = label_shape(
            m,
            kind="rect" if k % 2 else "ellipse",
            size_m=(a, 0.6 * a),
            angle_rad=float(rng.uniform(0, 3)),
        )
        for key, cfg in (("raw", raw), ("fixed", fixed), ("count", counted)):
            got = _only(
                quantify_defects(m.points, m.class_id, class_names=NAMES, config=cfg), "patch"
            )
            err[key].append(got.area_m2 / truth - 1)
    med = {k: float(np.median(v)) for k, v in err.items()}
    assert med["raw"] < -0.04
    assert abs(med["fixed"]) < 0.02
    assert abs(med["count"]) < 0.01


@pytest.mark.parametrize("shape", ["smooth", "jagged"])
def test_crack_length_within_3_percent(shape: str) -> None:
    rng = np.random.default_rng(21 if shape == "smooth" else 22)
    for _ in range(3):
        s = float(rng.uniform(0.005, 0.01))
        length = float(rng.uniform(0.3, 1.0))
        line = smooth_crack(rng, length) if shape == "smooth" else jagged_crack(rng, length)
        m = labelled_map(
            rng,
            half_extent_m=float(np.abs(line).max()) + 0.08,
            spacing_m=s,
            jitter_m=0.2 * s,
            noise_m=0.0015,
        )
        truth = label_crack(m, line, width_m=0.002, spacing_m=s, class_value=3)
        got = _only(quantify_defects(m.points, m.class_id, class_names=NAMES), "crack")
        assert got.length_m == pytest.approx(truth, rel=0.03)
        assert got.max_extent_m <= got.length_m * 1.01
        assert got.mean_width_m is not None
        assert 0.5 * s < got.mean_width_m < 2.5 * s  # the band's footprint: width + a spacing


def test_spall_depth_volume_and_severity() -> None:
    rng = np.random.default_rng(31)
    s = 0.007
    m = labelled_map(rng, half_extent_m=0.45, spacing_m=s, jitter_m=0.2 * s, noise_m=0.0015)
    area, volume = label_spall(
        m, rng, axes_m=(0.5, 0.35), depth_m=0.04, edge_fraction=0.3, angle_rad=0.7, noise_m=0.0015
    )
    got = _only(quantify_defects(m.points, m.class_id, class_names=NAMES), "spall")
    assert got.area_m2 == pytest.approx(area, rel=0.02)
    assert got.depth_m == pytest.approx(0.04, rel=0.04)
    assert got.volume_m3 == pytest.approx(volume, rel=0.04)
    assert float(np.dot(got.normal, m.R[2])) > 0.999  # out of the material, towards the sensor
    assert got.severity == "severe"  # OSIM: 300-600 mm in any direction
    with_normals = quantify_defects(
        m.points, m.class_id, class_names=NAMES, normals=np.tile(-m.R[2], (len(m.points), 1))
    )
    # normals say the other side is out: the spall is then a bump with no depth below
    assert _only(with_normals, "spall").depth_m == pytest.approx(0.0, abs=0.003)


def test_invariant_to_rigid_motion() -> None:
    rng = np.random.default_rng(41)
    s = 0.008
    m = labelled_map(rng, half_extent_m=0.5, spacing_m=s, jitter_m=0.2 * s, noise_m=0.0015)
    label_shape(m, kind="ellipse", size_m=(0.3, 0.2), angle_rad=0.3, center_uv=(-0.2, -0.2))
    label_crack(m, smooth_crack(rng, 0.3) + 0.25, width_m=0.002, spacing_m=s, class_value=3)
    R = random_rotation(rng)
    t = np.array([100.0, -50.0, 7.0])
    moved = m.points @ R.T + t
    a = quantify_defects(m.points, m.class_id, class_names=NAMES)
    b = quantify_defects(moved, m.class_id, class_names=NAMES)
    assert [x.class_name for x in a] == [x.class_name for x in b] == ["patch", "crack"]
    for x, y in zip(a, b, strict=True):
        # the density is counted at raster cells, which turn with the plane's basis: on a
        # crack's thin band (a handful of cells across) that moves its density by up to ~1 %
        rel = 1e-2 if x.class_name == "crack" else 5e-3
        for key in ("area_m2", "convex_area_m2", "box_width_m", "box_length_m", "max_extent_m"):
            assert getattr(y, key) == pytest.approx(getattr(x, key), rel=rel), key
        assert y.max_extent_m == pytest.approx(x.max_extent_m, rel=1e-9)
        np.testing.assert_allclose(np.asarray(x.center) @ R.T + t, y.center, atol=1e-9)
        assert x.point_indices == y.point_indices
    assert b[1].length_m == pytest.approx(a[1].length_m, rel=0.01)


def test_two_defects_far_apart_are_two_clusters_and_findings() -> None:
    rng = np.random.default_rng(51)
    s = 0.01
    m = labelled_map(rng, half_extent_m=0.8, spacing_m=s, jitter_m=0.2 * s, noise_m=0.001)
    t1 = label_shape(m, kind="rect", size_m=(0.3, 0.2), angle_rad=0.0, center_uv=(-0.4, 0))
    t2 = label_shape(m, kind="rect", size_m=(0.2, 0.2), angle_rad=0.0, center_uv=(0.4, 0))
    ms = quantify_defects(m.points, m.class_id, class_names=NAMES)
    assert [x.class_name for x in ms] == ["patch", "patch"]
    assert [x.id for x in ms] == [1, 2]
    assert ms[0].area_m2 == pytest.approx(t1, rel=0.04)
    assert ms[1].area_m2 == pytest.approx(t2, rel=0.04)
    findings = to_findings(ms, m.points, first_id=7)
    assert [f.id for f in findings] == [7, 8]
    f = findings[0]
    assert isinstance(f, Finding)
    assert f.area_m2 == ms[0].area_m2
    assert f.area_method == "defect:patch"
    assert f.point_count == ms[0].n_points
    assert f.modalities == ()
    assert f.defect_class == "patch" and f.severity == ms[0].severity
    assert f.kind == "defect" and f.object_id is None
    record = f.to_json()
    assert record["kind"] == "defect"
    assert record["measurements"]["area_m2"] == pytest.approx(ms[0].area_m2)
    # findings.json round trip: what is written reads back the same
    back = Finding.from_json(record)
    assert back == f and back.measurements == pytest.approx(dict(f.measurements))


def test_bad_input_says_what_is_wrong() -> None:
    p = np.zeros((10, 3))
    with pytest.raises(InputError, match="class_id has 3 values for 10"):
        quantify_defects(p, np.zeros(3, int), class_names=NAMES)
    with pytest.raises(InputError, match="normals"):
        quantify_defects(p, np.zeros(10, int), class_names=NAMES, normals=np.zeros((3, 3)))
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        quantify_defects(np.zeros((10, 2)), np.zeros(10, int), class_names=NAMES)
    assert quantify_defects(p, np.zeros(10, int), class_names=NAMES) == []
    assert math.isfinite(QuantifyConfig().cluster_tolerance_m)
