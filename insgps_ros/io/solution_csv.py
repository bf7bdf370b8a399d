"""Integrated solutions (:class:`insgps_ros.nav.filter.output.Solution`) as trajectory CSV.

The layout and its writer are :mod:`insgps_ros.io.trajectory` (DESIGN.md output layout, atomic
write). ``solution`` says what produced the row: ``ins-dgps`` (DD pseudorange update within the
last 1.5 s), ``ins-spp`` (undifferenced pseudorange), ``ins-gnss`` (loosely coupled receiver fix),
``ins-free`` (no position update within 1.5 s: coasting on the INS), ``ins-align`` (the heading is
not aligned yet: position and velocity are GNSS-aided, heading and the sigmas are not to be
trusted). ``num_sats``: satellites of the last position update.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from insgps_ros.io.trajectory.csv import OUTPUT_COLUMNS, write_trajectory
from insgps_ros.nav.filter.output import Solution

COLUMNS = OUTPUT_COLUMNS


def write_solution(path: Path, sol: Solution, comments: Iterable[str] = ()) -> None:
    """Write atomically (temporary file + rename); DataError naming the file on failure."""
    write_trajectory(path, sol, comments)
