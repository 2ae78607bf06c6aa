"""Moved: the thermal-offset kernels to :mod:`anomap.rig.thermal_offset`, the job to
:mod:`anomap.jobs.calibrate`; this re-export shim goes in the next release."""

from typing import Any

from anomap.rig.thermal_offset import *  # noqa: F403

#: The job's names, served lazily so this module does not import a layer above it at load.
_MOVED = ("TargetPair", "ThermalOffsetCalibration", "calibrate_thermal_offset", "write_offset_yaml")


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        from anomap.jobs import calibrate as job

        return getattr(job, name)
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)
