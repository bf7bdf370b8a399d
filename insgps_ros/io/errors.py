"""The I/O layer's one error type."""


class DataError(Exception):
    """Input data cannot be read: the message names the file (or stream), line or key at fault."""
