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

    #: what a :func:`warn_once` warning is about; travels with it out of a worker process
    once_key: str = ""


class DamagedRecordingWarning(AnomapWarning):
    """A recording ended early (truncated or corrupt); what was readable has been read."""


class DataQualityWarning(AnomapWarning):
    """Input data had values that were dropped or repaired (NaN/inf points or pixels, ...)."""


_SAID: set[tuple[type[AnomapWarning], str]] = set()


def warn_once(
    message: str, category: type[AnomapWarning], *, key: str, stacklevel: int = 2
) -> None:
    """``warnings.warn(message, category)`` unless a ``category`` warning about ``key`` was
    already said in this process. One damaged file read by several stages is one warning, not
    one per read (Python's own "default" filter dedups by the line that warned, and each
    stage's read warns from another line). A worker's warnings that anomap.core.background
    re-emits in the parent come back through here, so they count too.
    """
    import warnings

    if (category, key) in _SAID:
        return
    _SAID.add((category, key))
    warning = category(message)
    warning.once_key = key
    warnings.warn(warning, stacklevel=stacklevel + 1)


class CatalogError(InputError):
    """The catalog cannot be opened or used as asked: a bad database URL, an unreachable
    server, an ID that is not in it, a folder that is not an output it can add."""


class TransitionError(CatalogError):
    """A finding's status cannot go from where it is to where it was asked to go."""


class ConflictError(CatalogError):
    """Someone else changed the record since it was read (optimistic concurrency): read it
    again and retry."""


class CatalogIntegrityError(AnomapError):
    """The catalog's content-addressed store does not hold what its database says (a blob is
    missing or its bytes no longer hash to its name)."""

    exit_code: int = 3
