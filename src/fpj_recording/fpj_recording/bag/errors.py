"""Errors of the weld bag tooling (``fpj_recording.bag``).

One base error, :class:`BagError` (a ``ValueError``, so parameter validation can turn it into a
rejected change), with one subclass per thing that can go wrong. Every message is one line that
says what is wrong and with which bag, so the CLI can print it as is.
"""

from __future__ import annotations


class BagError(ValueError):
    """Base error of the weld bag tooling."""


class BagConfigError(BagError):
    """A bag writer or analysis configuration is invalid."""


class BagExistsError(BagError):
    """The bag to be written exists already (a bag is never overwritten)."""


class BagWriteError(BagError):
    """The bag cannot be written: unwritable folder, disk full, file size limit, closed bag."""


class NotABagError(BagError):
    """The path is not a rosbag2 bag (no bag folder, no MCAP / sqlite3 storage file)."""


class TruncatedBagError(BagError):
    """The bag was not closed (recorder crashed or was killed); readable only with recovery."""


class UnknownTypeError(BagError):
    """A message type of the bag is unknown or its definition differs from the expected one."""


class MissingTopicError(BagError):
    """A topic the analysis needs is not in the bag (or has no messages)."""


class EmptyWindowError(BagError):
    """The stationary window (seam from the run-in to the run-out) contains no samples."""
