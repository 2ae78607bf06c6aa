"""Moved to :mod:`anomap.jobs.demo`; this re-export goes next release."""

from __future__ import annotations

from anomap.jobs.demo import DEMO_DURATION_S, DemoResult, run_demo

__all__ = ["DEMO_DURATION_S", "DemoResult", "run_demo"]
