"""The fusion settings: TA-Mapping's defaults and ranges, unknown keys refused."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from anomap.fusion import FusionConfig, RepeatConfig


def test_defaults_are_the_seeds() -> None:
    c = FusionConfig()
    assert c.alarms.thermal_alarm_c == 50.0 and c.alarms.acoustic_alarm_db == 50.0
    assert c.coding.voxel_size_m == 0.01
    assert c.warnings.min_temperature_c == 35.0
    assert RepeatConfig().association_radius_m == 0.5
    assert FusionConfig.model_validate(c.model_dump(mode="json")) == c


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [
        ("alarms", "thermal_alarm_c", 251.0),
        ("alarms", "thermal_alarm_c", -1.0),
        ("alarms", "acoustic_alarm_db", 121.0),
        ("alarms", "acoustic_alarm_db", -0.5),
        ("coding", "voxel_size_m", 0.0),
        ("coding", "mode", "rainbow"),
        ("alarms", "thermal_alarm", 50.0),  # a misspelt key
    ],
)
def test_out_of_range_and_unknown_values_are_refused(section: str, key: str, value: object) -> None:
    with pytest.raises(ValidationError):
        FusionConfig.model_validate({section: {key: value}})


def test_the_ranges_ends_are_allowed() -> None:
    c = FusionConfig.model_validate({"alarms": {"thermal_alarm_c": 250, "acoustic_alarm_db": 0}})
    assert c.alarms.thermal_alarm_c == 250 and c.alarms.acoustic_alarm_db == 0


def test_the_ring_must_be_a_ring() -> None:
    with pytest.raises(ValidationError, match="ring_outer_m"):
        FusionConfig.model_validate({"warnings": {"ring_inner_m": 0.5, "ring_outer_m": 0.4}})
