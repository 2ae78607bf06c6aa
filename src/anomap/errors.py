"""Every exception anomap raises on purpose, in one place.

Library code raises these with a message that says what is wrong *and what to do*; the CLI turns
an :class:`AnomapError` into one line on stderr and exit code 2 (a traceback only with
``--debug``). Build the message first, then raise, and chain the cause with ``from err``.
"""

from __future__ import annotations


class AnomapError(Exception):
    """Base of all anomap errors: bad input or a condition the user can fix."""

    exit_code: int = 2


class InputError(AnomapError):
    """An input path or value is missing, unreadable or malformed."""


class FormatError(InputError):
    """A file is not in a format anomap can read (unknown extension, bad header, corrupt body)."""


class RecordingError(InputError):
    """A recording (bag, mcap, folder) cannot be opened or read."""


class DecodeError(InputError):
    """A message cannot be turned into a typed record (unknown encoding, size mismatch, ...)."""


class RigError(InputError):
    """A rig file is invalid, or names something the recording does not have."""


class CalibrationError(AnomapError):
    """Intrinsics or extrinsics are missing, inconsistent or cannot be resolved."""


class AlignmentError(AnomapError):
    """Two point clouds could not be aligned trustworthily (too little overlap, too low fitness)."""


class MappingError(AnomapError):
    """Mapping cannot go on without writing a wrong map: odometry lost, no usable scans or poses.

    The message says where (scan index and stamp) and why, and what to change.
    """


class AnomapWarning(UserWarning):
    """Base of warnings: the run goes on, but the user should know."""


class DamagedRecordingWarning(AnomapWarning):
    """A recording ended early (truncated or corrupt); what was readable has been read."""


class DataQualityWarning(AnomapWarning):
    """Input data had values that were dropped or repaired (NaN/inf points or pixels, ...)."""
