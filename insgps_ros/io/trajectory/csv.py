"""Trajectory CSV files: the layout of :mod:`insgps_ros.io.trajectory.rows` (DESIGN.md).

Reading: comment lines start with ``#`` (anywhere before the header too); the first other line is
the header; columns are found by name, extra columns are ignored, empty cells read as ``nan``.
Writing: :func:`open_trajectory` streams :class:`~insgps_ros.io.trajectory.rows.TrajectoryRows`
through :func:`insgps_ros.io.atomic.atomic_output`, so a failed run leaves no file.
"""

from __future__ import annotations

import contextlib
import csv
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np
import numpy.typing as npt

from insgps_ros.io.atomic import atomic_output
from insgps_ros.io.errors import DataError
from insgps_ros.io.fixed_format import COMPILED_MIN_ROWS
from insgps_ros.io.trajectory.rows import (
    CHUNK_ROWS,
    COLUMNS,
    OUTPUT_COLUMNS,
    VALUE_COLUMNS,
    RowSource,
    TrajectoryRows,
    format_bytes,
)
from insgps_ros.nav.gpstime import from_week_tow

__all__ = ["COLUMNS", "OUTPUT_COLUMNS", "VALUE_COLUMNS", "Trajectory", "TrajectoryRows", "TrajectoryWriter",
           "iter_rows", "open_trajectory", "read_trajectory", "write_trajectory"]

_NUMERIC = frozenset([*COLUMNS, "num_sats"])


@dataclass
class Trajectory:
    """Columns of a trajectory file as arrays; ``gps_ns`` holds the epoch times."""

    gps_ns: npt.NDArray[np.int64]
    values: dict[str, npt.NDArray[np.float64]]
    sd: dict[str, npt.NDArray[np.float64]] = field(default_factory=dict)
    solution: list[str] = field(default_factory=list)              # per row, "" when absent
    num_sats: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.gps_ns)

    def column(self, name: str) -> npt.NDArray[np.float64]:
        return self.values[name]


class TrajectoryWriter:
    """Writes the header, then :class:`TrajectoryRows` (or any :class:`RowSource`) as they come."""

    def __init__(self, out: TextIO, comments: Iterable[str] = (), output: bool = True) -> None:
        self._out = out
        self._output = output
        self.rows = 0
        for line in comments:
            out.write(f"# {line}\n")
        out.write(",".join(OUTPUT_COLUMNS if output else COLUMNS) + "\n")

    def write(self, rows: RowSource) -> None:
        n = len(rows.gps_ns)
        # the formatter is chosen by the table's size, not the chunk's: the last chunk of a large
        # table (15 200 of 115 200 rows) took the Python path, 0.4 s per 30-minute file
        compiled = True if n >= COMPILED_MIN_ROWS else None
        for start in range(0, n, CHUNK_ROWS):
            part = slice(start, min(start + CHUNK_ROWS, n))
            self._out.write(format_bytes(rows, self._output, part, compiled).decode())
        self.rows += n


@contextlib.contextmanager
def open_trajectory(path: Path, comments: Iterable[str] = (), output: bool = True,
                    allow_empty: bool = False) -> Iterator[TrajectoryWriter]:
    """``with open_trajectory(path, ...) as w: w.write(rows)``: the file appears when the block
    completes with rows written (``allow_empty``: a header-only file is a result too)."""
    with atomic_output(path) as fh:
        writer = TrajectoryWriter(fh, comments, output)
        yield writer
        if writer.rows == 0 and not allow_empty:
            raise DataError(f"{path}: no rows to write")


def write_trajectory(path: Path, rows: RowSource, comments: Iterable[str] = (), output: bool = True) -> None:
    with open_trajectory(path, comments, output) as writer:
        writer.write(rows)


def iter_rows(path: Path) -> Iterator[tuple[int, int, dict[str, float]]]:
    """Yield (line number, gps_ns, {column: value}) for each data row; DataError names file and line."""
    with open(path, newline="") as fh:
        header: list[str] | None = None
        for lineno, line in enumerate(fh, start=1):
            stripped = line.strip()
            if not stripped or stripped.startswith("#"):
                continue
            cells = next(csv.reader([stripped]))
            if header is None:
                header = [c.strip() for c in cells]
                missing = [c for c in COLUMNS if c not in header]
                if missing:
                    raise DataError(f"{path}:{lineno}: header lacks columns {missing}")
                continue
            if len(cells) != len(header):
                raise DataError(f"{path}:{lineno}: {len(cells)} cells, header has {len(header)}")
            row: dict[str, float] = {}
            for name, cell in zip(header, cells, strict=True):
                if name not in _NUMERIC and not name.startswith("sd_"):
                    continue          # extra columns (e.g. the outputs' "solution" label) are ignored
                cell = cell.strip()
                try:
                    row[name] = float(cell) if cell else math.nan
                except ValueError as err:
                    raise DataError(f"{path}:{lineno}: column {name}: not a number: {cell!r}") from err
            week = row["gps_week"]
            if not math.isfinite(week) or week != int(week) or not math.isfinite(row["gps_tow_s"]):
                raise DataError(f"{path}:{lineno}: bad time gps_week={week} gps_tow_s={row['gps_tow_s']}")
            yield lineno, from_week_tow(int(week), row["gps_tow_s"]), row
        if header is None:
            raise DataError(f"{path}: no header line")


def read_trajectory(path: Path) -> Trajectory:
    """Read a whole trajectory CSV (the sd_, solution and num_sats columns that are present too)."""
    times: list[int] = []
    rows: list[dict[str, float]] = []
    for _, gps_ns, row in iter_rows(path):
        times.append(gps_ns)
        rows.append(row)
    values = {c: np.array([r[c] for r in rows], dtype=np.float64) for c in VALUE_COLUMNS}
    sd_names = [k for k in (rows[0] if rows else {}) if k.startswith("sd_")]
    sd = {k[3:]: np.array([r[k] for r in rows], dtype=np.float64) for k in sd_names}
    num_sats = np.array([r.get("num_sats", math.nan) for r in rows], dtype=np.float64)
    return Trajectory(np.array(times, dtype=np.int64), values, sd, _solution_labels(path, len(rows)),
                      num_sats)


def _solution_labels(path: Path, n_rows: int) -> list[str]:
    with open(path, newline="") as fh:
        lines = [line for line in fh if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        return []
    header = [c.strip() for c in next(csv.reader([lines[0].strip()]))]
    if "solution" not in header:
        return [""] * n_rows
    k = header.index("solution")
    return [next(csv.reader([line.strip()]))[k].strip() for line in lines[1:]]
