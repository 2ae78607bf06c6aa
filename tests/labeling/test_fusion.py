"""Multi-view fusion: scalar max/mean/count/frame of max, class log-odds and votes with negative
evidence, finest-view colour, O(points) state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.labeling.fusion import ClassAccumulator, ColorAccumulator, ScalarAccumulator
from anomap.labeling.project import Projection

N = 6


def _proj(
    points: list[int],
    *,
    ranges: list[float] | None = None,
    cos: list[float] | None = None,
    center: tuple[float, float, float] = (0, 0, 0),
) -> Projection:
    """A projection of a 6-point map labelling ``points`` (pixel i for the i-th point)."""
    k = len(points)
    return Projection(
        point_index=np.asarray(points, dtype=np.int64),
        pixel_index=np.arange(k, dtype=np.int64),
        range_m=np.asarray(ranges if ranges is not None else [1.0] * k, dtype=float),
        view_cos=np.asarray(cos if cos is not None else [1.0] * k, dtype=float),
        camera_center_map=np.asarray(center, dtype=float),
        n_points=N,
        width=max(k, 1),
        height=1,
    )


def test_scalar_max_mean_count_and_frame_of_max() -> None:
    acc = ScalarAccumulator(N, name="temperature_c")
    acc.update(_proj([0, 1, 2]), [20.0, 30.0, np.nan], frame_index=0)
    acc.update(_proj([1, 2]), [40.0, 25.0], frame_index=1)
    acc.update(_proj([0, 1]), [22.0, 35.0], frame_index=2)
    f = acc.result()
    assert f.name == "temperature_c"
    np.testing.assert_allclose(f.max[:3], [22.0, 40.0, 25.0])
    np.testing.assert_allclose(f.mean[:3], [21.0, 35.0, 25.0])
    np.testing.assert_array_equal(f.count, [2, 3, 1, 0, 0, 0])
    np.testing.assert_array_equal(f.max_frame, [2, 1, 1, -1, -1, -1])
    assert np.isnan(f.max[3:]).all() and np.isnan(f.mean[3:]).all()
    np.testing.assert_array_equal(f.seen, [True, True, True, False, False, False])


def test_values_must_match_the_projection() -> None:
    acc = ScalarAccumulator(N, name="spl_db")
    with pytest.raises(InputError, match="sample_image"):
        acc.update(_proj([0, 1]), [1.0], frame_index=0)
    other = Projection(np.array([0]), np.array([0]), np.ones(1), np.ones(1), np.zeros(3), 9, 1, 1)
    with pytest.raises(InputError, match="one map"):
        acc.update(other, [1.0], frame_index=0)


def test_log_odds_uses_the_precision_and_negative_evidence() -> None:
    p = 0.7
    step = math.log(p / (1 - p))
    acc = ClassAccumulator(N, fusion="log_odds", detector_precision=p)
    acc.update(_proj([0, 1, 2, 3]), np.array([3, 3, 3, 0]), frame_index=0)
    acc.update(_proj([0, 1, 2]), np.array([3, 0, 5]), frame_index=1)
    acc.update(_proj([0, 1]), np.array([3, 0]), frame_index=2)
    f = acc.result()
    np.testing.assert_array_equal(f.class_ids, [3, 5])
    assert f.log_odds is not None
    # point 0: class 3 three times; point 1: once, then background twice
    assert f.log_odds[0, 0] == pytest.approx(3 * step)
    assert f.log_odds[1, 0] == pytest.approx(-step)
    np.testing.assert_array_equal(f.label, [3, 0, 0, 0, 0, 0])
    assert f.probability[0] == pytest.approx(1 / (1 + math.exp(-3 * step)), rel=1e-6)
    # point 2: 3 then 5 -> no class wins (both at 0 log-odds) -> background at p = 0.5
    assert f.log_odds[2, 0] == pytest.approx(0.0) and f.log_odds[2, 1] == pytest.approx(0.0)
    assert f.label[2] == 0
    # seen counts views; unseen points have no probability
    np.testing.assert_array_equal(f.seen, [3, 3, 2, 1, 0, 0])
    assert np.isnan(f.probability[4:]).all()
    # background seen once: the probability of background is 1 - sigmoid(-step) = p
    assert f.probability[3] == pytest.approx(p, rel=1e-6)


def test_log_odds_with_fixed_classes_and_the_class_limit() -> None:
    acc = ClassAccumulator(N, class_ids=(7,))
    acc.update(_proj([0, 1]), np.array([7, 9]), frame_index=0)
    f = acc.result()
    np.testing.assert_array_equal(f.class_ids, [7])
    np.testing.assert_array_equal(f.label[:2], [7, 0])  # 9 is not tracked: "not 7"
    small = ClassAccumulator(N, max_classes=2)
    with pytest.raises(InputError, match="vote"):
        small.update(_proj([0, 1, 2]), np.array([1, 2, 3]), frame_index=0)
    with pytest.raises(InputError, match="integer"):
        small.update(_proj([0]), np.array([0.5]), frame_index=0)


def test_vote_keeps_the_majority_of_any_ids() -> None:
    acc = ClassAccumulator(N, fusion="vote")
    frames = [[1001, 5, 0], [1001, 0, 0], [2002, 5, 7], [1001, 5, 0]]
    for i, labels in enumerate(frames):
        acc.update(_proj([0, 1, 2]), np.array(labels), frame_index=i)
    f = acc.result()
    assert f.log_odds is None
    # point 0: 1001 x3 of 4; point 1: 5 x3 of 4 (0 once); point 2: background x3 of 4
    np.testing.assert_array_equal(f.label[:3], [1001, 5, 0])
    np.testing.assert_array_equal(f.label[3:], [0, 0, 0])
    assert f.probability[0] > 0.5
    np.testing.assert_array_equal(f.seen, [4, 4, 4, 0, 0, 0])


def test_colour_from_the_nearest_least_oblique_view() -> None:
    acc = ColorAccumulator(N)
    red, green, blue = [255, 0, 0], [0, 255, 0], [0, 0, 255]
    acc.update(_proj([0, 1], ranges=[2.0, 2.0]), np.array([red, red], np.uint8), 0)
    # nearer for point 0; as near but seen far off-axis (cos 0.5) for point 1
    acc.update(
        _proj([0, 1], ranges=[1.0, 1.5], cos=[1.0, 0.5]), np.array([green, green], np.uint8), 1
    )
    acc.update(_proj([2], ranges=[3.0]), np.array([blue], np.uint8), 2)
    f = acc.result()
    np.testing.assert_array_equal(f.rgb[:3], [green, red, blue])
    np.testing.assert_array_equal(f.frame, [1, 0, 2, -1, -1, -1])
    np.testing.assert_array_equal(f.seen, [2, 2, 1, 0, 0, 0])
    assert np.isinf(f.score[3:]).all()


def test_colour_obliquity_from_normals() -> None:
    """A wall point (normal +x) seen head-on from 2 m beats a grazing view from 1.5 m."""
    pts = np.zeros((N, 3))
    normals = np.tile([1.0, 0.0, 0.0], (N, 1))
    acc = ColorAccumulator(N, normals_map=normals)
    grazing = _proj([0], ranges=[1.5], center=(0.15, 1.49, 0.0))
    head_on = _proj([0], ranges=[2.0], center=(2.0, 0.0, 0.0))
    acc.update(grazing, np.array([[1, 1, 1]], np.uint8), 0, points_map=pts)
    acc.update(head_on, np.array([[9, 9, 9]], np.uint8), 1, points_map=pts)
    assert acc.result().rgb[0].tolist() == [9, 9, 9]
    with pytest.raises(InputError, match="points_map"):
        acc.update(head_on, np.array([[9, 9, 9]], np.uint8), 2)


def test_state_is_o_points() -> None:
    """Per-point state only: its size does not grow with the frames added."""
    n = 10_000
    rng = np.random.default_rng(0)
    accs = [
        ScalarAccumulator(n, name="temperature_c"),
        ClassAccumulator(n, class_ids=(1, 2)),
        ClassAccumulator(n, fusion="vote"),
        ColorAccumulator(n),
    ]

    def size(a: object) -> int:
        return sum(v.nbytes for v in vars(a).values() if isinstance(v, np.ndarray))

    before = [size(a) for a in accs]
    for frame in range(20):
        idx = np.unique(rng.integers(0, n, 3000))
        p = Projection(idx, idx, np.ones(idx.size), np.ones(idx.size), np.zeros(3), n, n, 1)
        accs[0].update(p, rng.normal(size=idx.size), frame)
        accs[1].update(p, rng.integers(0, 3, idx.size), frame)
        accs[2].update(p, rng.integers(0, 1000, idx.size), frame)
        accs[3].update(p, rng.integers(0, 255, (idx.size, 3)).astype(np.uint8), frame)
    assert [size(a) for a in accs] == before
    assert max(before) <= 40 * n
