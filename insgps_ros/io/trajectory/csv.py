"""The trajectory CSV layout shared by outputs and references (../shared/DESIGN.md).

    gps_week,gps_tow_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,pitch_deg,heading_deg

for the IMU point; outputs may add standard-deviation columns named ``sd_<column>``. Comment lines
start with ``#``; the first other line is the header. Empty cells (e.g. attitude of a GNSS-only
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


@dataclass
class Trajectory:
    """Columns of a trajectory file as arrays; ``gps_ns`` holds the epoch times."""

    gps_ns: npt.NDArray[np.int64]
    values: dict[str, npt.NDArray[np.float64]]
    sd: dict[str, npt.NDArray[np.float64]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.gps_ns)

    def column(self, name: str) -> npt.NDArray[np.float64]:
        return self.values[name]


def _fmt(value: float, digits: int) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


_DIGITS = {"lat_deg": 9, "lon_deg": 9, "height_m": 4, "vel_e_mps": 4, "vel_n_mps": 4, "vel_u_mps": 4,
           "roll_deg": 5, "pitch_deg": 5, "heading_deg": 5}


class TrajectoryWriter:
    """Streams rows of the trajectory layout to a text file."""

    def __init__(self, out: TextIO, sd_columns: Sequence[str] = (), comments: Iterable[str] = ()) -> None:
        unknown = [c for c in sd_columns if c not in VALUE_COLUMNS]
        if unknown:
            raise DataError(f"unknown standard-deviation columns {unknown}; allowed: {VALUE_COLUMNS}")
        self._out = out
        self._sd = tuple(sd_columns)
        for line in comments:
            out.write(f"# {line}\n")
        out.write(",".join([*COLUMNS, *(f"sd_{c}" for c in self._sd)]) + "\n")

    def write(self, gps_ns: int, values: dict[str, float], sd: dict[str, float] | None = None) -> None:
        week, tow = to_week_tow(gps_ns)
        cells = [str(week), f"{tow:.6f}"]
        cells += [_fmt(values.get(c, math.nan), _DIGITS[c]) for c in VALUE_COLUMNS]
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
    """Read a whole trajectory CSV (the sd_ columns that are present too)."""
    times: list[int] = []
    rows: list[dict[str, float]] = []
    for _, gps_ns, row in iter_rows(path):
        times.append(gps_ns)
        rows.append(row)
    values = {c: np.array([r[c] for r in rows], dtype=np.float64) for c in VALUE_COLUMNS}
    sd_names = [k for k in (rows[0] if rows else {}) if k.startswith("sd_")]
    sd = {k[3:]: np.array([r[k] for r in rows], dtype=np.float64) for k in sd_names}
    return Trajectory(np.array(times, dtype=np.int64), values, sd)
