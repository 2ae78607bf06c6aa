"""Moved to :mod:`anomap.jobs.thermal`; this re-export goes next release."""

from __future__ import annotations

from anomap.jobs.thermal import thermal_defect_outputs

__all__ = ["thermal_defect_outputs"]
