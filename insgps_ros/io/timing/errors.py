"""The timing I/O layer's one error type."""

from insgps_ros.io.errors import DataError


class TimingError(DataError):
    """A PPS source or time-message source cannot be opened or read (the message names it)."""
