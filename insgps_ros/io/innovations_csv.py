"""Filter innovations as CSV: what ``insgps replay`` writes beside its solution, what ``insgps report`` plots.

    gps_week,gps_tow_s,kind,label,innovation,sigma,normalized,unit

One row per accepted measurement row of an update (filterpy style: innovation z, sigma = sqrt(S_ii)
of its covariance H P H^T + R, normalized = z / sigma); ``kind`` is the measurement type
(``dd_pseudorange``, ``dd_range_rate``, ``heading``, ``pseudorange``, ``range_rate``, ``position``,
``velocity``), ``label`` the row (``G05-G12`` for a double difference). Units: metres, m/s, and
degrees for heading (converted from the filter's radians). Comment lines start with ``#``; the
first other line is the header; columns are found by name.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from insgps_ros.io.atomic import atomic_output
from insgps_ros.io.errors import DataError
from insgps_ros.nav.filter.kalman import UpdateResult, UpdateSummary
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK, from_week_tow

COLUMNS = ("gps_week", "gps_tow_s", "kind", "label", "innovation", "sigma", "normalized", "unit")
UNITS = {"dd_pseudorange": "m", "dd_range_rate": "m/s", "pseudorange": "m", "range_rate": "m/s",
         "position": "m", "velocity": "m/s", "heading": "deg"}


@dataclass
class Innovations:
    gps_ns: npt.NDArray[np.int64]
    kind: list[str]
    label: list[str]
    innovation: npt.NDArray[np.float64]
    sigma: npt.NDArray[np.float64]
    normalized: npt.NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.gps_ns)


def write_innovations(path: Path, results: Iterable[UpdateResult | UpdateSummary],
                      comments: Iterable[str] = ()) -> int:
    """Write atomically; returns the rows written."""
    n = 0
    with atomic_output(path) as fh:
        for line in comments:
            fh.write(f"# {line}\n")
        fh.write(",".join(COLUMNS) + "\n")
        for r in results:
            if not len(r.z):
                continue
            scale = 180.0 / math.pi if r.kind == "heading" else 1.0
            week, rem = divmod(int(r.gps_ns), NS_PER_WEEK)
            for lab, z, s, nz in zip(r.labels, r.z, r.sigma, r.normalized, strict=True):
                fh.write(f"{week},{rem / NS_PER_S:.7f},{r.kind},{lab},{z * scale:.6g},{s * scale:.6g},"
                         f"{nz:.4f},{UNITS.get(r.kind, '')}\n")
                n += 1
    return n


def read_innovations(path: Path) -> Innovations:
    t: list[int] = []
    kind: list[str] = []
    label: list[str] = []
    z: list[float] = []
    s: list[float] = []
    nz: list[float] = []
    try:
        fh = open(path, newline="")  # noqa: SIM115 -- closed below
    except OSError as err:
        raise DataError(f"{path}: cannot read: {err.strerror or err}") from err
    with fh:
        header: list[str] | None = None
        for lineno, line in enumerate(fh, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            cells = [c.strip() for c in next(csv.reader([text]))]
            if header is None:
                header = cells
                missing = [c for c in COLUMNS[:7] if c not in header]
                if missing:
                    raise DataError(f"{path}:{lineno}: header lacks columns {missing}")
                col = {c: header.index(c) for c in COLUMNS[:7]}
                continue
            if len(cells) != len(header):
                raise DataError(f"{path}:{lineno}: {len(cells)} cells, header has {len(header)}")
            try:
                t.append(from_week_tow(int(cells[col["gps_week"]]), float(cells[col["gps_tow_s"]])))
                z.append(float(cells[col["innovation"]]))
                s.append(float(cells[col["sigma"]]))
                nz.append(float(cells[col["normalized"]]))
            except ValueError as err:
                raise DataError(f"{path}:{lineno}: not a number: {err}") from err
            kind.append(cells[col["kind"]])
            label.append(cells[col["label"]])
        if header is None:
            raise DataError(f"{path}: no header line")
    return Innovations(np.array(t, dtype=np.int64), kind, label, np.array(z), np.array(s), np.array(nz))
