"""A line stream with line numbers and one line of push-back."""

from __future__ import annotations

from collections.abc import Iterator


class LineCursor:
    def __init__(self, lines: Iterator[str], line_no: int) -> None:
        self._lines = lines
        self.line_no = line_no           # number of the line last returned
        self._pushed: str | None = None

    def next(self) -> str | None:
        """The next line (without its ending), or None at end of file."""
        line: str | None
        if self._pushed is not None:
            line, self._pushed = self._pushed, None
            self.line_no += 1
            return line
        line = next(self._lines, None)
        if line is not None:
            self.line_no += 1
        return line

    def push_back(self, line: str) -> None:
        """Return the line just read; the next call of :meth:`next` gives it again."""
        self._pushed = line
        self.line_no -= 1
