"""Moved to :mod:`anomap.jobs.info`; this re-export goes next release."""

from __future__ import annotations

from anomap.jobs.info import PointCloudReport, RecordingReport, describe_path, vars_of

__all__ = ["PointCloudReport", "RecordingReport", "describe_path", "vars_of"]
