"""beside(): one call in a spawned worker; its result, its error and its warnings come back."""

from __future__ import annotations

import os
import warnings

import pytest

from anomap.core import background
from anomap.core.background import beside
from anomap.errors import (
    AnomapWarning,
    DamagedRecordingWarning,
    DataQualityWarning,
    InputError,
    warn_once,
)


def _warn_and_add(a: int, b: int) -> int:
    for _ in range(3):
        warnings.warn("3 points were NaN and left out", DataQualityWarning, stacklevel=1)
    warn_once("x.bag is damaged (cut)", DamagedRecordingWarning, key="x.bag: cut")
    return a + b


def _warn_and_fail() -> None:
    warnings.warn("about to fail", DataQualityWarning, stacklevel=1)
    msg = "the worker's own error"
    raise InputError(msg)


@pytest.fixture
def two_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(background, "free_cores", lambda: 2)


@pytest.mark.usefixtures("two_cores")
def test_a_workers_warnings_are_raised_again_in_the_caller() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        later = beside(_warn_and_add, 2, 3)
        assert later() == 5
    said = [(w.category, str(w.message)) for w in caught]
    # the worker's "default" filter: a place's warning once, as in the caller
    assert said == [
        (DataQualityWarning, "3 points were NaN and left out"),
        (DamagedRecordingWarning, "x.bag is damaged (cut)"),
    ]
    assert all(w.filename.endswith("test_background.py") for w in caught[:1])


@pytest.mark.usefixtures("two_cores")
def test_a_damage_the_caller_said_is_not_said_again_by_the_worker() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warn_once("y.bag is damaged (cut)", DamagedRecordingWarning, key="y.bag: cut")
        warn_once("y.bag is damaged (cut), read 5", DamagedRecordingWarning, key="y.bag: cut")
        assert beside(_warn_once_about_y)() is None
    assert [str(w.message) for w in caught] == ["y.bag is damaged (cut)"]


def _warn_once_about_y() -> None:
    warn_once("y.bag is damaged (cut), read 9", DamagedRecordingWarning, key="y.bag: cut")


@pytest.mark.usefixtures("two_cores")
def test_a_failing_worker_raises_its_error_after_its_warnings() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        later = beside(_warn_and_fail)
        with pytest.raises(InputError, match="the worker's own error"):
            later()
    assert [str(w.message) for w in caught] == ["about to fail"]


def test_serial_runs_in_the_caller() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        later = beside(_warn_and_fail, parallel=False)
        assert caught == []  # deferred to the call
        with pytest.raises(InputError):
            later()
    assert [str(w.message) for w in caught] == ["about to fail"]


def _die_in_a_worker(x: int) -> int:
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        os._exit(3)
    return 2 * x


def test_a_worker_that_dies_falls_back_to_this_process(two_cores: None) -> None:
    with background.Worker(parallel=True) as worker:
        later = worker.submit(_die_in_a_worker, 21)
        with pytest.warns(AnomapWarning, match="uses one core"):
            assert later() == 42
