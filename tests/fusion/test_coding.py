"""The red/blue/green code of TA-Mapping and the shared-voxel test of both alarms."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.errors import InputError
from anomap.fusion.coding import anomaly_rgb, common_alarm_mask, voxel_keys


def test_voxel_keys_group_points_of_one_voxel() -> None:
    p = np.array([[0.001, 0.001, 0.001], [0.009, 0.002, 0.005], [0.011, 0.0, 0.0], [-0.001, 0, 0]])
    k = voxel_keys(p, voxel_size_m=0.01)
    assert k[0] == k[1] and len({k[0], k[2], k[3]}) == 3
    huge = np.array([[0.0, 0, 0], [1e5, 0, 0], [1e5, 0, 0]])  # 1e7 voxels: no packing
    kh = voxel_keys(huge, voxel_size_m=0.01)
    assert kh[1] == kh[2] != kh[0]
    with pytest.raises(InputError, match="finite"):
        voxel_keys(np.array([[np.nan, 0, 0]]), voxel_size_m=0.01)
    with pytest.raises(InputError, match="> 0"):
        voxel_keys(p, voxel_size_m=0.0)


def test_both_alarms_meet_in_one_voxel_both_ways() -> None:
    p = np.array([[0.002, 0, 0], [0.008, 0, 0], [0.5, 0, 0], [0.512, 0, 0]])
    thermal = np.array([True, False, True, False])
    acoustic = np.array([False, True, False, True])
    # points 0 and 1 share a voxel: both green; 2 and 3 are 12 mm apart, in two voxels
    assert common_alarm_mask(p, thermal, acoustic, voxel_size_m=0.01).tolist() == [
        True,
        True,
        False,
        False,
    ]
    assert common_alarm_mask(p, thermal, acoustic, voxel_size_m=0.05).all()
    with pytest.raises(InputError, match="values for"):
        common_alarm_mask(p, thermal[:2], acoustic, voxel_size_m=0.01)


def test_channels_are_linear_up_to_the_alarm_levels() -> None:
    t = np.array([0.0, 25.0, 50.0, 100.0, np.nan])
    s = np.array([50.0, np.nan, 25.0, 0.0, 120.0])
    th = t > 50
    ac = s > 50
    common = np.array([False, False, False, False, True])
    rgb = anomaly_rgb(
        t,
        s,
        thermal_alarm_c=50,
        acoustic_alarm_db=50,
        thermal_alarm=th,
        acoustic_alarm=ac,
        common=common,
    )
    assert rgb.dtype == np.uint8 and rgb.shape == (5, 3)
    assert rgb[:, 0].tolist() == [0, 128, 255, 255, 0]
    assert rgb[:, 2].tolist() == [255, 0, 128, 0, 255]
    assert rgb[:, 1].tolist() == [0, 0, 0, 0, 255]


def test_exclusive_mode_shows_alarms_only() -> None:
    th = np.array([True, False, True, False])
    ac = np.array([False, True, True, False])
    rgb = anomaly_rgb(
        np.full(4, 60.0),
        np.full(4, 60.0),
        thermal_alarm_c=50,
        acoustic_alarm_db=50,
        thermal_alarm=th,
        acoustic_alarm=ac,
        common=th & ac,
        mode="exclusive",
    )
    assert rgb.tolist() == [[255, 0, 0], [0, 0, 255], [0, 255, 0], [0, 0, 0]]
    with pytest.raises(InputError, match="colour mode"):
        anomaly_rgb(
            np.zeros(1),
            np.zeros(1),
            thermal_alarm_c=50,
            acoustic_alarm_db=50,
            thermal_alarm=[False],
            acoustic_alarm=[False],
            common=[False],
            mode="rainbow",  # type: ignore[arg-type]
        )
