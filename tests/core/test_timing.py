from __future__ import annotations

import time

from anomap.core.timing import StepClock


def test_laps_are_the_time_between_steps() -> None:
    clock = StepClock()
    time.sleep(0.01)
    clock.lap("a")
    clock.lap("b")
    assert list(clock.laps) == ["a", "b"]
    assert clock.laps["a"] >= 0.01
    assert clock.laps["b"] >= 0
