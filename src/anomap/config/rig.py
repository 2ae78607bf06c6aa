"""Moved to :mod:`anomap.rig.model`; this re-export shim goes in the next release."""

from anomap.rig.model import *  # noqa: F403
