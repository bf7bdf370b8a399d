"""Counts of what a RINEX reader skipped, by reason, with the first line of each."""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field

from insgps_ros.io.errors import DataError

_log = logging.getLogger("insgps_ros.io.rinex")


@dataclass
class ReadStats:
    """Skipped records by reason. ``strict`` turns the first skip into a DataError instead."""

    path: str
    strict: bool = False
    skipped: Counter[str] = field(default_factory=Counter)
    first_line: dict[str, int] = field(default_factory=dict)
    # Records left out by a documented rule, not because they are bad (never raise in strict).
    ignored: Counter[str] = field(default_factory=Counter)
    records_read: int = 0               # epochs yielded / ephemerides kept

    def skip(self, reason: str, line_no: int, detail: str = "", count: int = 1) -> None:
        """Count a skipped record; log the first of each reason (with file and line)."""
        message = f"{self.path}:{line_no}: {reason}" + (f": {detail}" if detail else "")
        if self.strict:
            raise DataError(message)
        if reason not in self.first_line:
            self.first_line[reason] = line_no
            _log.warning("%s (skipped; further cases counted only)", message)
        self.skipped[reason] += count

    def ignore(self, reason: str, count: int = 1) -> None:
        """Count a record left out by rule (e.g. epoch flag 6 records, non-GPS ephemerides)."""
        self.ignored[reason] += count

    @property
    def total_skipped(self) -> int:
        return sum(self.skipped.values())

    def summary(self) -> str:
        """One line: what was read and what was skipped, by reason."""
        text = f"{self.path}: {self.records_read} read"
        if self.skipped:
            text += ", skipped as bad: " + ", ".join(
                f"{n} x {reason} (first at line {self.first_line[reason]})"
                for reason, n in self.skipped.most_common())
        if self.ignored:
            text += ", left out by rule: " + ", ".join(
                f"{n} x {reason}" for reason, n in self.ignored.most_common())
        return text
