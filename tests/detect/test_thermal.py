"""Thermal defect segmentation (IR-SfM Sec. 3.2) and ring spots on synthetic thermograms.

The scene: a cold sky (5 °C) above a facade with a temperature gradient (20-26 °C across it)
and NETD-like noise (0.08 °C), a hot rectangle (+4 °C, 60 x 40 px), a hot disc (+2.5 °C,
r = 25 px) and a cold rectangle (-3 °C, 40 x 30 px), all blurred by a 1.2 px optical PSF.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np
import pytest
from pydantic import ValidationError

from anomap.detect.config import ThermalSegmentationConfig, ThermalSpotConfig
from anomap.detect.thermal import (
    ThermalDefect,
    defect_contours,
    defects_mask,
    estimate_ambient_c,
    find_spots,
    hot_cold_spots,
    otsu_foreground,
    overlay_contours,
    parse_homographies,
    segment_thermal_defects,
    sliding_window_segments,
    temperature_windows,
)
from anomap.errors import InputError

H, W = 480, 640


class Scene(NamedTuple):
    temperature_c: np.ndarray
    facade: np.ndarray
    hot_rect: np.ndarray
    hot_disc: np.ndarray
    cold_rect: np.ndarray


def _scene(*, seed: int = 0, defects: bool = True) -> Scene:
    import cv2

    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W]
    t = np.full((H, W), 5.0)
    facade = (yy > 60) & (yy < 440) & (xx > 40) & (xx < 600)
    t[facade] = 20.0 + 4.0 * xx[facade] / W + 2.0 * yy[facade] / H
    hot_rect = (xx >= 100) & (xx < 160) & (yy >= 150) & (yy < 190)
    hot_disc = (xx - 400) ** 2 + (yy - 300) ** 2 <= 25**2
    cold_rect = (xx >= 300) & (xx < 340) & (yy >= 120) & (yy < 150)
    if defects:
        t[hot_rect] += 4.0
        t[hot_disc] += 2.5
        t[cold_rect] -= 3.0
    t = cv2.GaussianBlur(t.astype(np.float32), (0, 0), 1.2).astype(np.float64)
    t += rng.normal(0.0, 0.08, t.shape)
    return Scene(t, facade, hot_rect, hot_disc, cold_rect)


@pytest.fixture(scope="module")
def scene() -> Scene:
    return _scene()


@pytest.fixture(scope="module")
def defects(scene: Scene) -> list[ThermalDefect]:
    return segment_thermal_defects(scene.temperature_c)


@pytest.fixture(scope="module")
def spots(scene: Scene) -> list[ThermalDefect]:
    return hot_cold_spots(scene.temperature_c)


def _match(found: list[ThermalDefect], truth: np.ndarray) -> ThermalDefect:
    ys, xs = np.nonzero(truth)
    cx, cy = xs.mean(), ys.mean()
    near = [d for d in found if np.hypot(d.centroid_px[0] - cx, d.centroid_px[1] - cy) < 10]
    assert len(near) == 1, f"expected one detection at ({cx:.0f}, {cy:.0f}), got {len(near)}"
    return near[0]


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum()) / float((a | b).sum())


def _assert_closed(contour: np.ndarray) -> None:
    assert contour.ndim == 2 and contour.shape[1] == 2 and len(contour) >= 4
    steps = np.abs(np.diff(np.vstack([contour, contour[:1]]), axis=0))
    assert steps.max() <= 1.0, "consecutive contour points (and last-first) must be 8-neighbours"


# ------------------------------------------------------------------------------- IR-SfM steps


def test_otsu_foreground_removes_the_sky(scene: Scene) -> None:
    fg = otsu_foreground(scene.temperature_c)
    assert 5.0 < fg.threshold_c < 20.0
    inner = scene.facade & ~np.roll(scene.facade, 3, axis=0) == 0
    assert fg.mask[scene.facade & inner].mean() > 0.99
    assert not fg.mask[~scene.facade & (np.abs(scene.temperature_c - 5.0) < 1.0)].any()
    cold = otsu_foreground(scene.temperature_c, keep="cold")
    assert not (cold.mask & fg.mask).any()
    assert otsu_foreground(scene.temperature_c, keep="all").mask.all()


def test_windows_span_minus_one_to_plus_two_sigma() -> None:
    rng = np.random.default_rng(1)
    t = rng.normal(30.0, 2.0, (200, 200))
    fg = np.ones_like(t, dtype=bool)
    mu, sd = t.mean(), t.std()
    windows = temperature_windows(t, fg, window_c=2.5)
    assert windows[0][0] == pytest.approx(mu - sd)
    assert all(b - a == pytest.approx(2.5) for a, b in windows)
    assert all(w2[0] - w1[0] == pytest.approx(2.5) for w1, w2 in itertools.pairwise(windows))
    assert windows[-1][1] >= mu + 2 * sd > windows[-1][0]
    # the seed's "82% of the intensity values": a Gaussian between -1 and +2 sigma
    inside = ((t >= mu - sd) & (t <= mu + 2 * sd)).mean()
    assert inside == pytest.approx(0.82, abs=0.01)
    # overlapping windows with a smaller step
    overlapping = temperature_windows(t, fg, window_c=2.5, step_c=1.0)
    assert len(overlapping) > len(windows)
    with pytest.raises(InputError, match="max_windows"):
        temperature_windows(t, fg, window_c=0.01, step_c=0.01)


def test_sliding_windows_find_edges_of_the_defects(scene: Scene) -> None:
    fg = otsu_foreground(scene.temperature_c).mask
    segments = sliding_window_segments(scene.temperature_c, fg)
    assert segments and all(s.edges.shape == (H, W) for s in segments)
    edges = np.logical_or.reduce([s.edges for s in segments])
    # the hot rectangle's outline is an edge in some window; its flat inside is not
    import cv2

    rim = cv2.dilate(scene.hot_rect.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    core = cv2.erode(scene.hot_rect.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    outline = rim & ~core
    assert edges[outline].sum() > 150
    assert not edges[core].any()
    # the facade's 4 °C gradient is below Canny's thresholds: no edges far from anything
    quiet = np.zeros_like(edges)
    quiet[380:420, 450:550] = True
    assert not edges[quiet].any()


def test_defects_are_found_at_their_size(scene: Scene, defects: list[ThermalDefect]) -> None:
    assert len(defects) == 2  # the hot ones: the seed inspects high-temperature ranges
    for truth, contrast in ((scene.hot_rect, 4.0), (scene.hot_disc, 2.5)):
        d = _match(defects, truth)
        assert d.kind == "hot"
        assert d.area_px == pytest.approx(int(truth.sum()), rel=0.03)
        assert _iou(defects_mask([d], (H, W)), truth) > 0.93
        assert d.contrast_c == pytest.approx(contrast, rel=0.15)
        assert d.window_c is not None and d.window_c[1] - d.window_c[0] == pytest.approx(2.5)
        assert d.edge_level_c is not None
        assert d.surroundings_c < d.edge_level_c < d.peak_c
        _assert_closed(d.contour_px)
    # strongest first
    assert abs(defects[0].contrast_c) >= abs(defects[1].contrast_c)


def test_cold_defects_when_asked(scene: Scene) -> None:
    found = segment_thermal_defects(
        scene.temperature_c, config=ThermalSegmentationConfig(kinds="both")
    )
    cold = _match(found, scene.cold_rect)
    assert cold.kind == "cold" and cold.contrast_c < -2.0
    # its mid-level (~20 °C) lies below the windows (mu - 1 sigma ~ 21 °C): Canny sees the
    # step clipped at the window floor, so the outline sits a pixel outside; hot_cold_spots
    # measures it exactly (test_hot_and_cold_spots_by_ring_contrast)
    assert cold.area_px == pytest.approx(int(scene.cold_rect.sum()), rel=0.15)
    only_cold = segment_thermal_defects(
        scene.temperature_c, config=ThermalSegmentationConfig(kinds="cold")
    )
    assert only_cold and all(d.kind == "cold" for d in only_cold)


def test_a_plain_gradient_facade_has_no_defects() -> None:
    plain = _scene(seed=3, defects=False)
    assert segment_thermal_defects(plain.temperature_c) == []
    assert hot_cold_spots(plain.temperature_c) == []


def test_nan_pixels_are_ignored(scene: Scene) -> None:
    t = scene.temperature_c.copy()
    t[400:430, 500:560] = np.nan
    found = segment_thermal_defects(t)
    assert _match(found, scene.hot_rect).area_px == pytest.approx(2400, rel=0.03)


def test_contours_of_a_mask_are_closed_and_round_trip() -> None:
    mask = np.zeros((50, 60), dtype=bool)
    mask[10:30, 5:25] = True
    yy, xx = np.mgrid[0:50, 0:60]
    mask |= (xx - 45) ** 2 + (yy - 35) ** 2 <= 8**2
    contours = defect_contours(mask)
    assert len(contours) == 2
    for c in contours:
        _assert_closed(c)
    with pytest.raises(InputError):
        defect_contours(np.zeros(5, dtype=bool))


# ----------------------------------------------------------------------------- ring spots


def test_hot_and_cold_spots_by_ring_contrast(scene: Scene, spots: list[ThermalDefect]) -> None:
    assert len(spots) == 3
    for truth, kind, contrast in (
        (scene.hot_rect, "hot", 4.0),
        (scene.hot_disc, "hot", 2.5),
        (scene.cold_rect, "cold", -3.0),
    ):
        s = _match(spots, truth)
        assert s.kind == kind
        assert s.area_px == pytest.approx(int(truth.sum()), rel=0.03)
        assert _iou(defects_mask([s], (H, W)), truth) > 0.93
        assert s.contrast_c == pytest.approx(contrast, rel=0.15)
        assert s.window_c is None
        _assert_closed(s.contour_px)
    hot_only = hot_cold_spots(scene.temperature_c, kinds="hot")
    assert sorted(s.kind for s in hot_only) == ["hot", "hot"]


def test_ambient_from_percentile_or_sensor(scene: Scene, spots: list[ThermalDefect]) -> None:
    t = scene.temperature_c
    assert estimate_ambient_c(t) == pytest.approx(float(np.percentile(t, 5)))
    assert estimate_ambient_c(t) == pytest.approx(5.0, abs=0.3)  # the sky
    for s in spots:
        assert s.ambient_c == pytest.approx(estimate_ambient_c(t))
        expected = s.contrast_c / max(abs(s.surroundings_c - s.ambient_c), 1.0)
        assert s.relative_contrast == pytest.approx(expected)
    # an ambient sensor reading replaces the percentile
    given = hot_cold_spots(t, ambient_c=15.0)
    rect = _match(given, scene.hot_rect)
    assert rect.ambient_c == 15.0
    assert rect.relative_contrast == pytest.approx(
        rect.contrast_c / abs(rect.surroundings_c - 15.0)
    )
    assert rect.relative_contrast > _match(spots, scene.hot_rect).relative_contrast


def test_relative_contrast_mode(scene: Scene) -> None:
    t = scene.temperature_c
    # the first pass sees a spot whole when the annulus' hole holds it: the 60 x 40 px
    # rectangle needs an inner radius of ~36 px
    ring = (40, 50)
    # the facade is ~17 °C above the 5 °C sky: the 2.5 °C disc is 0.14 of that, the 4 °C
    # rectangle 0.25 and the cold rectangle 0.18
    strict = hot_cold_spots(t, ring_px=ring, mode="relative", min_relative_contrast=0.2)
    assert len(strict) == 1 and strict[0].kind == "hot"
    assert strict[0].area_px == pytest.approx(2400, rel=0.03)
    # the same spots as in absolute terms with a looser ratio
    loose = hot_cold_spots(t, ring_px=ring, mode="relative", min_relative_contrast=0.1)
    assert len(loose) == 3
    # with the ambient at 19 °C the facade is only ~3-5 °C above it: every spot is strong
    assert len(hot_cold_spots(t, ring_px=ring, mode="relative", ambient_c=19.0)) == 3


def test_find_spots_reads_its_config(scene: Scene) -> None:
    found = find_spots(scene.temperature_c, config=ThermalSpotConfig(kinds="cold"))
    assert [s.kind for s in found] == ["cold"]


# ----------------------------------------------------------------------------- overlay


def test_overlay_maps_contours_through_the_homography(defects: list[ThermalDefect]) -> None:
    visible = np.zeros((1200, 1500, 3), dtype=np.uint8)
    H_vis_th = np.array([[2.0, 0.0, 50.0], [0.0, 2.0, 30.0], [0.0, 0.0, 1.0]])
    out = overlay_contours(visible, defects, H_visible_thermal=H_vis_th, color_rgb=(0, 255, 0))
    assert not visible.any(), "the input image is not modified"
    for d, mapped in zip(defects, out.contours_px, strict=True):
        np.testing.assert_allclose(mapped, d.contour_px * 2.0 + [50.0, 30.0])
        x, y = np.rint(mapped[0]).astype(int)
        assert out.image[y, x, 1] > 0
    assert out.image[..., 1].sum() > 0 and out.image[..., 0].sum() == 0
    # without a homography the grids are the same
    same = overlay_contours(np.zeros((H, W), dtype=np.uint8), [d.contour_px for d in defects])
    np.testing.assert_allclose(same.contours_px[0], defects[0].contour_px)
    assert same.image.shape == (H, W, 3)
    with pytest.raises(InputError, match="homography"):
        overlay_contours(visible, defects, H_visible_thermal=np.zeros((3, 3)))


def test_parse_homographies() -> None:
    text = (
        "Homography transformation matrix from rectified thermal image point to RGB image point:\n"
        "[4.50434\t-0.392672\t442.433\n-0.0252595\t4.68054\t253.382\n"
        "-2.66792e-05\t-0.000193133\t1]\n\nHomography ... RGB image point to thermal:\n"
        "[0.201594\t0.00154281\t-64.2534\n-0.000155454\t0.190959\t-39.2384\n"
        "-2.12844e-06\t-8.73168e-08\t1]"
    )
    h_rgb_th, h_th_rgb = parse_homographies(text)
    assert h_rgb_th[0, 2] == pytest.approx(442.433)
    assert h_rgb_th[2, 0] == pytest.approx(-2.66792e-05)
    assert h_th_rgb[1, 2] == pytest.approx(-39.2384)
    with pytest.raises(InputError, match="9"):
        parse_homographies("[1 2 3]")


# ----------------------------------------------------------------------------- inputs


def test_bad_inputs_say_what_to_do() -> None:
    with pytest.raises(InputError, match="2-D"):
        segment_thermal_defects(np.zeros(10))
    with pytest.raises(InputError, match="finite"):
        segment_thermal_defects(np.full((10, 10), np.nan))
    with pytest.raises(InputError, match="ring_px"):
        hot_cold_spots(np.zeros((10, 10)), ring_px=(5, 5))
    with pytest.raises(ValidationError, match="high_sigma"):
        ThermalSegmentationConfig(low_sigma=1.0, high_sigma=0.5)
    with pytest.raises(ValidationError, match="ring_outer_px"):
        ThermalSpotConfig(ring_inner_px=10, ring_outer_px=10)
    # a uniform frame: everything is foreground, nothing is a defect
    assert segment_thermal_defects(np.full((40, 40), 20.0)) == []


def test_config_defaults_follow_the_seed() -> None:
    cfg = ThermalSegmentationConfig()
    assert (cfg.low_sigma, cfg.high_sigma) == (-1.0, 2.0)
    assert cfg.window_c == 2.5 and cfg.resolved_step_c == 2.5
    assert ThermalSegmentationConfig(step_c=1.0).resolved_step_c == 1.0


def test_a_hotter_core_is_kept_or_folded_into_its_region() -> None:
    import cv2

    t = np.full((200, 200), 5.0)
    t[20:180, 20:180] = 20.0
    t[60:140, 60:140] += 3.0  # a warm zone, 80 x 80 px
    t[90:110, 90:110] += 3.0  # and its hot core, 20 x 20 px
    t = cv2.GaussianBlur(t.astype(np.float32), (0, 0), 1.0).astype(np.float64)
    t += np.random.default_rng(5).normal(0.0, 0.05, t.shape)
    # the core's mid-level (24.5 °C) lies above mu + 2 sigma (24.0 °C), the top of the seed's
    # windows: Canny sees it clipped and the outline sits a pixel out; +3 sigma reaches it
    cfg = ThermalSegmentationConfig(max_area_fraction=0.5)
    both = segment_thermal_defects(t, config=cfg)
    assert sorted(d.area_px for d in both) == [
        pytest.approx(400, rel=0.25),
        pytest.approx(6400, rel=0.03),
    ]
    wider = segment_thermal_defects(t, config=cfg.model_copy(update={"high_sigma": 3.0}))
    assert sorted(d.area_px for d in wider) == [
        pytest.approx(400, rel=0.05),
        pytest.approx(6400, rel=0.03),
    ]
    outer = segment_thermal_defects(t, config=cfg.model_copy(update={"nested": "outer"}))
    assert [d.area_px for d in outer] == [pytest.approx(6400, rel=0.03)]
