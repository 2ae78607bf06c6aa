from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from anomap.errors import InputError
from anomap.quantify import QuantifyConfig, quantify_defects
from anomap.quantify.clustering import link_collinear
from anomap.quantify.config import CrackSupportConfig
from anomap.quantify.measure import DefectMeasurement, screen_cracks, to_findings
from anomap.quantify.support import (
    REASONS,
    CrackSupport,
    band_fill,
    crack_rejection,
    crack_support,
)
from anomap.quantify.synthetic import (
    label_crack,
    label_shape,
    labelled_map,
    lattice,
    random_rotation,
    smooth_crack,
)

S = 0.01  # map spacing of the synthetic maps (m)
NAMES = {1: "crack", 2: "spall"}


def _measure(points: np.ndarray, cid: np.ndarray) -> list[DefectMeasurement]:
    return quantify_defects(points, cid, class_names=NAMES, config=QuantifyConfig(spacing_m=S))


def _plane_with_crack(
    seed: int, length_m: float, *, half_m: float = 0.5
) -> tuple[np.ndarray, np.ndarray, float]:
    rng = np.random.default_rng(seed)
    m = labelled_map(rng, half_extent_m=half_m, spacing_m=S, jitter_m=0.2 * S, noise_m=0.002)
    true = label_crack(m, smooth_crack(rng, length_m), width_m=0.002, spacing_m=S)
    return m.points, m.class_id, true


def _strip_with_crack(width_m: float, length_m: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """A flat strip ``width_m`` wide (a small part, a plate), a crack along its middle."""
    rng = np.random.default_rng(7)
    uv = lattice(
        rng,
        np.array([-length_m / 2, -width_m / 2]),
        np.array([length_m / 2, width_m / 2]),
        spacing_m=S,
        jitter_m=0.2 * S,
    )
    keep = (np.abs(uv[:, 0]) <= length_m / 2) & (np.abs(uv[:, 1]) <= width_m / 2)
    uv = uv[keep]
    R = random_rotation(rng)
    pts = uv[:, :1] * R[0] + uv[:, 1:] * R[1]
    cid = np.where((np.abs(uv[:, 1]) <= 0.5 * S + 0.001) & (np.abs(uv[:, 0]) < 0.25), 1, 0)
    return pts, cid


def _cable_with_crack(radius_m: float = 0.015, length_m: float = 0.8) -> tuple[np.ndarray, ...]:
    """The visible half of a cable (a cylinder along x), a dark line along its top."""
    x = np.arange(-length_m / 2, length_m / 2, S)
    phi = np.arange(0.0, math.pi, S / radius_m)
    xx, pp = np.meshgrid(x, phi, indexing="ij")
    pts = np.stack(
        [xx.ravel(), radius_m * np.cos(pp.ravel()), radius_m * np.sin(pp.ravel())], axis=1
    )
    top = np.abs(pp.ravel() - math.pi / 2) <= 0.5 * S / radius_m + 1e-9
    cid = np.where(top & (np.abs(xx.ravel()) < 0.3), 1, 0)
    return pts, cid


def _grille_with_crack() -> tuple[np.ndarray, np.ndarray]:
    """A grille: 2 cm bars every 5 cm (3 cm gaps) in a plane 1 m across; a line along a bar."""
    g = np.arange(-0.5, 0.5, S)
    a, b = np.meshgrid(g, g, indexing="ij")
    uv = np.stack([a.ravel(), b.ravel()], axis=1)
    uv = uv[np.mod(uv[:, 1] + 0.005, 0.05) < 0.02]
    pts = np.concatenate([uv, np.zeros((uv.shape[0], 1))], axis=1)
    cid = np.where((np.abs(uv[:, 1]) < 0.001) & (np.abs(uv[:, 0]) < 0.3), 1, 0)
    return pts, cid


def test_crack_on_a_large_plane_is_kept_with_its_length() -> None:
    pts, cid, true = _plane_with_crack(0, 0.4)
    ms = _measure(pts, cid)
    sc = screen_cracks(ms, pts)
    assert [m.class_name for m in sc.kept] == ["crack"] and not sc.rejected
    assert sc.counts["kept"] == 1 and sum(sc.counts[r] for r in REASONS) == 0
    assert sc.kept[0].id == 1
    assert sc.kept[0].length_m == pytest.approx(true, rel=0.03)
    assert len(to_findings(sc.kept, pts)) == 1


def test_support_of_a_plane_crack_is_planar_and_full() -> None:
    pts, cid, _ = _plane_with_crack(1, 0.5)
    mem = pts[cid == 1]
    centre = mem.mean(axis=0)
    others = pts[(cid == 0) & (np.linalg.norm(pts - centre, axis=1) < 0.45)]
    s = crack_support(mem, others, band_m=0.15, threshold_m=0.03, cell_m=2 * S)
    assert s.planar_fraction > 0.95 and s.on_plane_fraction > 0.95
    assert s.fill_fraction > 0.9
    assert s.rms_m < 0.005 and s.n_points == mem.shape[0] + others.shape[0]


@pytest.mark.parametrize(
    ("case", "reason"),
    [
        ("cable", "small_support"),
        ("strip", "small_support"),
        ("grille", "small_support"),
    ],
)
def test_crack_off_a_large_plane_is_rejected(case: str, reason: str) -> None:
    pts, cid = {
        "cable": _cable_with_crack,
        "strip": lambda: _strip_with_crack(0.08),
        "grille": _grille_with_crack,
    }[case]()
    ms = [m for m in _measure(pts, cid) if m.class_name == "crack"]
    assert len(ms) == 1 and (ms[0].length_m or 0.0) > 0.4  # a crack's size: only its support fails
    sc = screen_cracks(ms, pts)
    assert not sc.kept
    assert [r for _, r, _ in sc.rejected] == [reason]
    assert sc.counts[reason] == 1 and sc.counts["kept"] == 0
    _, _, support = sc.rejected[0]
    assert support.fill_fraction < CrackSupportConfig().min_fill_fraction


def test_crack_on_a_wide_enough_strip_is_kept() -> None:
    # a plate 0.4 m across holds the 0.15 m band on both sides of its crack
    pts, cid = _strip_with_crack(0.4)
    sc = screen_cracks(_measure(pts, cid), pts)
    assert len(sc.kept) == 1 and not sc.rejected


def test_short_crack_is_rejected_before_any_support() -> None:
    pts, cid, _ = _plane_with_crack(2, 0.10)
    sc = screen_cracks(_measure(pts, cid), pts)
    assert not sc.kept and [r for _, r, _ in sc.rejected] == ["short"]
    assert sc.rejected[0][2].n_points == 0  # no plane was fitted


def test_blob_is_rejected_as_wide_or_not_elongated() -> None:
    rng = np.random.default_rng(4)
    m = labelled_map(rng, half_extent_m=0.5, spacing_m=S, jitter_m=0.2 * S, noise_m=0.002)
    label_shape(m, kind="ellipse", size_m=(0.3, 0.12), angle_rad=0.3)
    sc = screen_cracks(_measure(m.points, m.class_id), m.points)
    assert not sc.kept and [r for _, r, _ in sc.rejected] == ["wide"]
    # a short dash: within a wider crack's width (5 cm allowed), not elongated (3:1)
    m2 = labelled_map(rng, half_extent_m=0.5, spacing_m=S, jitter_m=0.2 * S, noise_m=0.002)
    label_shape(m2, kind="rect", size_m=(0.18, 0.06), angle_rad=0.0)
    wider = QuantifyConfig(spacing_m=S, crack_support=CrackSupportConfig(max_width_m=0.05))
    sc2 = screen_cracks(_measure(m2.points, m2.class_id), m2.points, config=wider)
    assert [r for _, r, _ in sc2.rejected] == ["not_elongated"]


def test_crack_amid_texture_labels_is_rejected() -> None:
    pts, cid, _ = _plane_with_crack(5, 0.4)
    rng = np.random.default_rng(5)
    # the detector answering the surface's texture: 6 % of the surface in specks
    specks = rng.random(cid.shape[0]) < 0.06
    far = np.linalg.norm(pts - pts[cid == 1].mean(axis=0), axis=1) > 0.0
    labelled = (cid == 1) | (specks & far)
    ms = _measure(pts, cid)
    sc = screen_cracks(ms, pts, crack_labelled=labelled)
    assert not sc.kept and [r for _, r, _ in sc.rejected] == ["textured"]
    assert sc.rejected[0][2].texture_fraction == pytest.approx(0.06, abs=0.02)
    # the same crack without the specks is kept
    assert len(screen_cracks(ms, pts, crack_labelled=cid == 1).kept) == 1


def test_other_classes_pass_and_the_screen_can_be_disabled() -> None:
    rng = np.random.default_rng(6)
    m = labelled_map(rng, half_extent_m=0.5, spacing_m=S, jitter_m=0.2 * S, noise_m=0.002)
    label_shape(m, kind="ellipse", size_m=(0.3, 0.2), angle_rad=0.0, class_value=2)
    label_crack(m, smooth_crack(rng, 0.08) + 0.3, width_m=0.002, spacing_m=S)
    ms = _measure(m.points, m.class_id)
    assert sorted(x.class_name for x in ms) == ["crack", "spall"]
    sc = screen_cracks(ms, m.points)
    assert [x.class_name for x in sc.kept] == ["spall"] and sc.counts["short"] == 1
    off = QuantifyConfig(spacing_m=S, crack_support=CrackSupportConfig(enabled=False))
    assert len(screen_cracks(ms, m.points, config=off).kept) == 2


def test_band_fill_counts_the_band_cells_the_plane_holds() -> None:
    g = np.arange(-0.5, 0.5, S)
    a, b = np.meshgrid(g, g, indexing="ij")
    plane = np.stack([a.ravel(), b.ravel()], axis=1)
    crack = np.stack([np.linspace(-0.2, 0.2, 41), np.zeros(41)], axis=1)
    assert band_fill(crack, plane, band_m=0.1, cell_m=2 * S) == pytest.approx(1.0, abs=0.01)
    half = plane[plane[:, 1] >= 0]
    assert band_fill(crack, half, band_m=0.1, cell_m=2 * S) == pytest.approx(0.5, abs=0.08)
    assert band_fill(np.zeros((0, 2)), plane, band_m=0.1, cell_m=2 * S) == 0.0


def test_rejection_order_and_metric_width() -> None:
    ok = CrackSupport(1000, 0.9, 0.95, 0.9, 0.002, (0.0, 0.0, 1.0))
    gate = CrackSupportConfig()
    kw = {
        "min_length_m": gate.min_length_m,
        "max_width_m": gate.max_width_m,
        "width_spacings": gate.width_spacings,
        "min_elongation": gate.min_elongation,
        "min_support_points": gate.min_support_points,
        "min_planar_fraction": gate.min_planar_fraction,
        "min_on_plane_fraction": gate.min_on_plane_fraction,
        "min_fill_fraction": gate.min_fill_fraction,
        "max_texture_fraction": gate.max_texture_fraction,
    }
    assert crack_rejection(ok, length_m=0.5, width_m=0.03, spacing_m=0.01, **kw) is None
    # 1 cm + 3 spacings: 4 cm on a 1 cm map, 7 cm on a 2 cm map
    assert crack_rejection(ok, length_m=0.5, width_m=0.05, spacing_m=0.01, **kw) == "wide"
    assert crack_rejection(ok, length_m=0.5, width_m=0.05, spacing_m=0.02, **kw) is None
    assert crack_rejection(ok, length_m=0.1, width_m=0.5, spacing_m=0.01, **kw) == "short"
    bad = CrackSupport(1000, 0.3, 0.2, 0.1, 0.02, (0.0, 0.0, 1.0))
    assert crack_rejection(bad, length_m=0.5, width_m=0.03, spacing_m=0.01, **kw) == "not_planar"
    few = CrackSupport.empty(10)
    assert crack_rejection(few, length_m=0.5, width_m=0.03, spacing_m=0.01, **kw) == "no_support"
    edge = CrackSupport(1000, 0.9, 0.5, 0.9, 0.002, (0.0, 0.0, 1.0))
    assert crack_rejection(edge, length_m=0.5, width_m=0.03, spacing_m=0.01, **kw) == "off_plane"


def test_crack_support_config_refuses_nonsense() -> None:
    with pytest.raises(ValidationError):
        CrackSupportConfig(min_fill_fraction=1.5)
    with pytest.raises(ValidationError):
        CrackSupportConfig(band_m=float("inf"))
    with pytest.raises(ValidationError):
        QuantifyConfig.model_validate({"crack_support": {"min_length": 0.1}})


def test_a_crack_split_by_a_gap_is_joined_and_a_second_crack_is_no_texture() -> None:
    rng = np.random.default_rng(8)
    m = labelled_map(rng, half_extent_m=0.6, spacing_m=S, jitter_m=0.2 * S, noise_m=0.002)
    # one straight crack with an 8 cm gap in its labels: one crack, measured across the gap
    for x0, x1 in ((-0.45, -0.04), (0.04, 0.45)):
        line = np.stack([np.linspace(x0, x1, 50), np.zeros(50)], axis=1)
        label_crack(m, line, width_m=0.002, spacing_m=S)
    # a second crack 0.2 m beside it, parallel: not joined, and no texture to the first
    label_crack(
        m,
        np.stack([np.linspace(-0.3, 0.3, 50), np.full(50, 0.2)], axis=1),
        width_m=0.002,
        spacing_m=S,
    )
    ms = _measure(m.points, m.class_id)
    assert [x.class_name for x in ms] == ["crack", "crack"]
    sc = screen_cracks(ms, m.points, crack_labelled=m.class_id == 1)
    assert len(sc.kept) == 2 and not sc.rejected
    assert [x.id for x in sc.kept] == [1, 2]
    assert sorted(x.length_m or 0.0 for x in sc.kept) == [
        pytest.approx(0.6, rel=0.03),
        pytest.approx(0.9, rel=0.03),
    ]
    # without the joining the long crack is two
    apart = QuantifyConfig(spacing_m=S, crack_link_gap_m=0.0)
    assert len(quantify_defects(m.points, m.class_id, class_names=NAMES, config=apart)) == 3


def test_link_collinear_joins_only_pieces_that_continue_each_other() -> None:
    x = np.arange(0.0, 0.3, S)
    piece = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    ahead = piece + np.array([0.38, 0.0, 0.0])  # 8 cm gap, on the line
    beside = piece + np.array([0.38, 0.15, 0.0])  # 8 cm on, 15 cm aside
    across = np.stack([np.full_like(x, 0.38), x - 0.15, np.zeros_like(x)], axis=1)  # at 90 deg
    for other, joined in ((ahead, True), (beside, False), (across, False)):
        pts = np.concatenate([piece, other])
        groups = [np.arange(x.size), np.arange(x.size, 2 * x.size)]
        out = link_collinear(pts, groups, gap_m=0.15, max_angle_deg=30, end_m=0.2, lateral_m=0.08)
        assert len(out) == (1 if joined else 2)


def test_inputs_are_checked() -> None:
    pts, cid, _ = _plane_with_crack(0, 0.4)
    ms = _measure(pts, cid)
    with pytest.raises(InputError, match="crack_labelled"):
        screen_cracks(ms, pts, crack_labelled=cid[:-1] == 1)
    with pytest.raises(InputError, match="outside the map"):
        screen_cracks(ms, pts[:10])
    with pytest.raises(InputError):
        band_fill(np.zeros((3, 2)), np.zeros((3, 2)), band_m=0.0, cell_m=0.01)
