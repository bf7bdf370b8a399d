"""The DAQ layer's one error type."""

from insgps_ros.io.errors import DataError


class DaqError(DataError):
    """A DAQ backend cannot be configured, started or read (the message names device and setting)."""
