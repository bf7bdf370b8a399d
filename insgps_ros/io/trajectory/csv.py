"""The trajectory CSV layout shared by outputs and references (../shared/DESIGN.md).

    gps_week,gps_tow_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,pitch_deg,heading_deg

for the IMU point. Outputs add, in this order, ``solution`` (what produced the row: ``dgps``,
``spp``, ``ins-dgps`` ...), ``num_sats``, the position sigmas ``sd_north_m,sd_east_m,sd_up_m`` and
``sd_<column>`` for velocity and attitude in that column's units. Comment lines start with ``#``;
the first other line is the header; columns are found by name. Empty cells (e.g. attitude of a GNSS-only
solution) read as ``nan``. Velocities are ENU (local level), angles thesis convention, heading
clockwise from North in [0, 360).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np
import numpy.typing as npt

from insgps_ros.io.errors import DataError
from insgps_ros.nav.gpstime import from_week_tow, to_week_tow

COLUMNS = ("gps_week", "gps_tow_s", "lat_deg", "lon_deg", "height_m", "vel_e_mps", "vel_n_mps",
           "vel_u_mps", "roll_deg", "pitch_deg", "heading_deg")
VALUE_COLUMNS = COLUMNS[2:]
_NUMERIC = frozenset([*COLUMNS, "num_sats"])
LABEL_COLUMNS = ("solution", "num_sats")
POSITION_SD = ("north_m", "east_m", "up_m")       # sd_north_m, sd_east_m, sd_up_m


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


def _fmt(value: float, digits: int) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


_DIGITS = {"lat_deg": 9, "lon_deg": 9, "height_m": 4, "vel_e_mps": 4, "vel_n_mps": 4, "vel_u_mps": 4,
           "roll_deg": 5, "pitch_deg": 5, "heading_deg": 5, "north_m": 3, "east_m": 3, "up_m": 3}


class TrajectoryWriter:
    """Streams rows of the trajectory layout to a text file.

    ``labels``: add the ``solution`` and ``num_sats`` columns of output files. ``sd_columns``:
    value columns and/or ``north_m``, ``east_m``, ``up_m``, written as ``sd_<name>`` in the
    order of DESIGN.md (position sigmas first).
    """

    def __init__(self, out: TextIO, sd_columns: Sequence[str] = (), comments: Iterable[str] = (),
                 labels: bool = False) -> None:
        allowed = (*POSITION_SD, *VALUE_COLUMNS)
        unknown = [c for c in sd_columns if c not in allowed]
        if unknown:
            raise DataError(f"unknown standard-deviation columns {unknown}; allowed: {allowed}")
        self._out = out
        self._sd = tuple(c for c in allowed if c in sd_columns)
        self._labels = labels
        for line in comments:
            out.write(f"# {line}\n")
        out.write(",".join([*COLUMNS, *(LABEL_COLUMNS if labels else ()), *(f"sd_{c}" for c in self._sd)])
                  + "\n")

    def write(self, gps_ns: int, values: dict[str, float], sd: dict[str, float] | None = None,
              solution: str = "", num_sats: int | None = None) -> None:
        week, tow = to_week_tow(gps_ns)
        cells = [str(week), f"{tow:.6f}"]
        cells += [_fmt(values.get(c, math.nan), _DIGITS[c]) for c in VALUE_COLUMNS]
        if self._labels:
            cells += [solution, "" if num_sats is None else str(int(num_sats))]
        sd = sd or {}
        cells += [_fmt(sd.get(c, math.nan), _DIGITS[c] + 1) for c in self._sd]
        self._out.write(",".join(cells) + "\n")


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
