"""Repeatability of findings over repeated runs of a route (TA-Mapping Sec. 5.4)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anomap.core.findings import Finding, ModalityStats, OrientedBox
from anomap.errors import InputError
from anomap.fusion.repeat import associate_runs, format_repeat_table, repeatability, spread


def finding(
    fid: int, center, peaks: dict[str, tuple[float, tuple[float, float, float]]]
) -> Finding:
    stats = tuple(
        ModalityStats(m, v, v - 1, tuple(pos), tuple(pos), 0, 10, 5, (0,))
        for m, (v, pos) in peaks.items()
    )
    box = OrientedBox(tuple(center), ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)), (0.1, 0.1, 0.1))
    return Finding(fid, "alarm", tuple(peaks), tuple(center), box, stats, 0.01, "hull", 10, False)


BOARD = np.array([3.0, 0.7, 0.6])
RADIATOR = np.array([0.15, 5.3, 0.45])
SUCTION = np.array([7.5, 2.1, 0.9])


def five_runs() -> list[list[Finding]]:
    """The seed's experiment: the thermal maximum always on the board; the acoustic maximum on
    the board in runs 1 and 4 only (2 of 5), else on the louder-that-day manipulator."""
    rng = np.random.default_rng(0)
    runs = []

    def j(s: np.ndarray) -> tuple[float, ...]:
        return tuple(np.asarray(s) + rng.normal(0, 0.02, 3))

    for r in range(5):
        leak_db = 60.0 if r in (0, 3) else 55.0
        fs = [
            finding(
                1,
                j(BOARD),
                {"thermal": (68.0 + r * 0.1, j(BOARD)), "acoustic": (leak_db, j(BOARD))},
            ),
            finding(2, j(SUCTION), {"acoustic": (58.0, j(SUCTION))}),
        ]
        if r != 2:  # the radiator is missed once
            fs.append(finding(3, j(RADIATOR), {"thermal": (62.0, j(RADIATOR))}))
        runs.append(fs[::-1] if r % 2 else fs)  # order within a run does not matter
    return runs


def test_spread_statistics() -> None:
    p = np.array([[0.0, 0, 0], [0.2, 0, 0], [0.1, 0.1, 0]])
    s = spread(p, [1.0, 2.0, 3.0], unit="dB")
    mean = p.mean(axis=0)
    dev = np.linalg.norm(p - mean, axis=1)
    assert s.std_m == pytest.approx(np.sqrt(np.sum(dev**2) / 2))
    assert s.max_deviation_m == pytest.approx(dev.max())
    np.testing.assert_allclose(s.axis_std_m, p.std(axis=0, ddof=1))
    assert (s.value_mean, s.value_std, s.value_min, s.value_max) == (2.0, 1.0, 1.0, 3.0)
    one = spread(p[:1], [5.0])
    assert one.std_m == 0.0 and one.value_std == 0.0
    with pytest.raises(InputError):
        spread(np.zeros((0, 3)))


def test_association_by_nearest_center_within_the_radius() -> None:
    tracks = associate_runs(
        [
            np.array([[0, 0, 0], [5, 0, 0]]),
            np.array([[5.1, 0, 0], [0.1, 0, 0]]),
            np.array([[2.5, 0, 0]]),
        ],
        radius_m=0.5,
    )
    assert tracks == [[(0, 0), (1, 1)], [(0, 1), (1, 0)], [(2, 0)]]


def test_five_runs_of_the_route() -> None:
    runs = five_runs()
    report = repeatability(runs, radius_m=0.5)
    assert len(report.findings) == 3
    board, suction, radiator = report.findings  # most often found first, then first seen
    assert (board.found, suction.found, radiator.found) == (5, 5, 4)
    assert np.linalg.norm(np.asarray(board.center.mean_m) - BOARD) < 0.05
    assert radiator.finding_ids[2] is None and radiator.levels[2] is None
    th = board.peak("thermal")
    assert th is not None and th.runs == 5 and th.std_m < 0.1 and th.max_deviation_m < 0.1
    assert th.value_mean == pytest.approx(68.2) and th.unit == "degC"
    ac = board.peak("acoustic")
    assert ac is not None and ac.value_min == 55.0 and ac.value_max == 60.0
    maxima = dict(report.maxima)
    assert maxima["thermal"] == (board.id,) * 5
    assert [i == board.id for i in maxima["acoustic"]] == [True, False, False, True, False]
    text = format_repeat_table(report)
    assert "repeatability over 5 runs" in text and "thermal maximum per run: 1 1 1 1 1 (5/5" in text
    assert "acoustic maximum per run: 1 2 2 1 2 (3/5 on finding 2)" in text
    data = report.to_json()
    assert data["findings"][0]["peak"]["thermal"]["runs"] == 5 and len(data["runs"]) == 5


def test_a_tight_radius_splits_and_bad_input_is_refused() -> None:
    runs = five_runs()
    shifted = [
        [dataclasses.replace(f, center_m=tuple(np.asarray(f.center_m) + r)) for f in fs]
        for r, fs in enumerate(runs)
    ]
    assert len(repeatability(shifted, radius_m=0.5).findings) > 3
    with pytest.raises(InputError, match="at least 2 runs"):
        repeatability(runs[:1])
    with pytest.raises(InputError, match="names"):
        repeatability(runs, names=["a"])
    with pytest.raises(InputError, match="> 0"):
        repeatability(runs, radius_m=0.0)
