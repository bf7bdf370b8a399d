"""Dual-antenna heading CSV (../shared/DESIGN.md): ``gps_week,gps_tow_s,heading_deg,sigma_deg``.

Heading of the body forward axis, clockwise from North; epochs without a heading are simply
absent. Comment lines start with ``#`` (anywhere), the first other line is the header, columns are
found by name and extra columns are ignored. A malformed line, a heading outside [0, 360] or a
sigma that is not positive is a DataError naming the file and line; times must increase.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from insgps_ros.io.errors import DataError
from insgps_ros.nav.filter.process import HeadingObservation
from insgps_ros.nav.gpstime import from_week_tow

COLUMNS = ("gps_week", "gps_tow_s", "heading_deg", "sigma_deg")


def read_heading_csv(path: Path) -> list[HeadingObservation]:
    path = Path(path)
    out: list[HeadingObservation] = []
    try:
        fh = open(path, newline="")  # noqa: SIM115 - closed below; open errors named here
    except OSError as err:
        raise DataError(f"{path}: cannot open heading file: {err}") from err
    with fh:
        header: list[str] | None = None
        idx: list[int] = []
        last = None
        for lineno, line in enumerate(fh, start=1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            cells = [c.strip() for c in next(csv.reader([s]))]
            if header is None:
                header = cells
                missing = [c for c in COLUMNS if c not in header]
                if missing:
                    raise DataError(
                        f"{path}:{lineno}: header lacks columns {missing}; need {','.join(COLUMNS)}"
                    )
                idx = [header.index(c) for c in COLUMNS]
                continue
            if len(cells) != len(header):
                raise DataError(f"{path}:{lineno}: {len(cells)} cells, header has {len(header)}")
            try:
                week_f, tow, heading, sigma = (float(cells[i]) for i in idx)
            except ValueError as err:
                raise DataError(f"{path}:{lineno}: not a number in {s!r}") from err
            if not (math.isfinite(week_f) and week_f == int(week_f) and week_f >= 0 and math.isfinite(tow)):
                raise DataError(
                    f"{path}:{lineno}: bad time gps_week={cells[idx[0]]} gps_tow_s={cells[idx[1]]}"
                )
            if not (math.isfinite(heading) and 0.0 <= heading <= 360.0):
                raise DataError(f"{path}:{lineno}: heading_deg {heading} outside [0, 360]")
            if not (math.isfinite(sigma) and sigma > 0.0):
                raise DataError(f"{path}:{lineno}: sigma_deg {sigma} must be a positive number")
            t = from_week_tow(int(week_f), tow)
            if last is not None and t <= last:
                raise DataError(f"{path}:{lineno}: time does not increase")
            last = t
            out.append(HeadingObservation(t, math.radians(heading) % (2 * math.pi), math.radians(sigma)))
        if header is None:
            raise DataError(f"{path}: no header line")
    return out
