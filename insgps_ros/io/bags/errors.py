"""The bag layer's one error type."""

from insgps_ros.io.errors import DataError


class BagError(DataError):
    """A bag cannot be written or read: the message names the bag, file, topic or message type."""
