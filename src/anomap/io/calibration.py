"""Moved to :mod:`anomap.rig.intrinsics`; this re-export shim goes in the next release."""

from anomap.rig.intrinsics import *  # noqa: F403
