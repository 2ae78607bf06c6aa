"""Moved to :mod:`anomap.jobs.keyframes`; this re-export goes next release."""

from __future__ import annotations

from anomap.jobs.keyframes import KeyframeExport, KeyframeProgress, export_keyframes

__all__ = ["KeyframeExport", "KeyframeProgress", "export_keyframes"]
