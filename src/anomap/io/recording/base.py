"""Moved to :mod:`anomap.core.recording`; this re-export shim goes in the next release."""

from anomap.core.recording import *  # noqa: F403
