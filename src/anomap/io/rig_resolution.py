"""Moved to :mod:`anomap.rig.resolution`; this re-export shim goes in the next release."""

from anomap.rig.resolution import *  # noqa: F403
