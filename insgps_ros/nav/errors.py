"""The navigation core's one error type."""


class NavError(Exception):
    """A navigation computation cannot proceed (bad state, singular geometry, no data)."""
