"""Wall time per step of a job, for quality.json and inspection.json."""

from __future__ import annotations

import time


class StepClock:
    """``lap(name)`` records the seconds since the previous lap (or the start) under ``name``."""

    def __init__(self) -> None:
        self._last = time.perf_counter()
        self.laps: dict[str, float] = {}

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = round(now - self._last, 3)
        self._last = now
