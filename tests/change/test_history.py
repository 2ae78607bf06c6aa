"""A site's history, the kernels: findings matched by position, sparklines (the job that reads
inspect outputs and renders the sparklines' SVG: tests/jobs/test_history.py)."""

from __future__ import annotations

import numpy as np

from anomap.change.history import match_by_position
from anomap.jobs.history import sparkline_svg


def test_match_by_position_follows_places_and_starts_new_ones() -> None:
    ids = match_by_position(
        [
            np.array([[0.0, 0, 0], [5.0, 0, 0]]),
            np.array([[5.1, 0, 0], [0.05, 0, 0], [9.0, 0, 0]]),
            np.array([[0.1, 0, 0]]),
        ],
        tolerance_m=0.25,
    )
    assert [i.tolist() for i in ids] == [[0, 1], [1, 0, 2], [0]]
    # two findings near one place in one inspection: one joins it, the other starts a track
    two = match_by_position([np.zeros((1, 3)), np.array([[0.1, 0, 0], [0.2, 0, 0]])], tolerance_m=1)
    assert sorted(two[1].tolist()) == [0, 1]


def test_sparkline_leaves_gaps_for_missing_values() -> None:
    svg = sparkline_svg([1.0, float("nan"), 3.0, 4.0])
    assert svg.count("<polyline") == 2 and svg.count("<circle") == 3
    assert sparkline_svg([float("nan")]) == ""
