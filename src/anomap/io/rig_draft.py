"""Moved to :mod:`anomap.rig.draft`; this re-export shim goes in the next release."""

from anomap.rig.draft import *  # noqa: F403
