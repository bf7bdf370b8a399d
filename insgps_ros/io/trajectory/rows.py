"""Trajectory rows in DESIGN.md's layout: one builder, one formatter, for every command.

Reference and output trajectories share the columns

    gps_week,gps_tow_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,pitch_deg,heading_deg

(the IMU point, or the antenna for GNSS-only rows; velocity ENU; attitude thesis eq. 3.3; heading
clockwise from North in [0, 360)). Outputs add, in this order, ``solution`` (what produced the row:
``ins-dgps``, ``ins-spp``, ``ins-free``, ``dgps``, ``spp``, ...), ``num_sats`` (satellites used, 0
when none), then ``sd_north_m,sd_east_m,sd_up_m``, ``sd_vel_e_mps,sd_vel_n_mps,sd_vel_u_mps`` and
``sd_roll_deg,sd_pitch_deg,sd_heading_deg``. A value that is not known (attitude of a GNSS-only
row, the sigmas of free-inertial navigation) is an empty cell.

:class:`TrajectoryRows` holds rows as arrays in SI units and radians (the fields
:class:`insgps_ros.nav.filter.output.Solution` has too, so that passes as it is);
:func:`format_rows` / :func:`format_bytes` turn them into CSV lines with compiled fixed-point
formatting (:mod:`insgps_ros.io.fixed_format`: 0.05 s per 115 200 rows, where one ``%`` per row
took 0.5 s and a per-cell writer 2.9 s); writers format in chunks of ``CHUNK_ROWS``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from insgps_ros.io.fixed_format import format_table
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

COLUMNS = ("gps_week", "gps_tow_s", "lat_deg", "lon_deg", "height_m", "vel_e_mps", "vel_n_mps",
           "vel_u_mps", "roll_deg", "pitch_deg", "heading_deg")
VALUE_COLUMNS = COLUMNS[2:]
SD_COLUMNS = ("sd_north_m", "sd_east_m", "sd_up_m", "sd_vel_e_mps", "sd_vel_n_mps", "sd_vel_u_mps",
              "sd_roll_deg", "sd_pitch_deg", "sd_heading_deg")
OUTPUT_COLUMNS = (*COLUMNS, "solution", "num_sats", *SD_COLUMNS)



class RowSource(Protocol):
    """What :func:`format_rows` reads (SI, radians); east, north, up order in the (n, 3) arrays."""

    gps_ns: IntArray
    lat_rad: FloatArray
    lon_rad: FloatArray
    height_m: FloatArray
    vel_enu: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    heading_rad: FloatArray
    mode: npt.NDArray[np.str_]
    num_sats: IntArray
    sd_enu_m: FloatArray
    sd_vel_enu: FloatArray
    sd_att_rad: FloatArray


@dataclass
class TrajectoryRows:
    """Rows of the layout (SI, radians). Build with :meth:`build`: what is not given is NaN."""

    gps_ns: IntArray
    lat_rad: FloatArray
    lon_rad: FloatArray
    height_m: FloatArray
    vel_enu: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    heading_rad: FloatArray
    mode: npt.NDArray[np.str_]
    num_sats: IntArray
    sd_enu_m: FloatArray
    sd_vel_enu: FloatArray
    sd_att_rad: FloatArray

    def __len__(self) -> int:
        return len(self.gps_ns)

    @classmethod
    def build(cls, gps_ns: Sequence[int] | IntArray, lat_rad: Sequence[float] | FloatArray,
              lon_rad: Sequence[float] | FloatArray, height_m: Sequence[float] | FloatArray, *,
              vel_enu: FloatArray | None = None, roll_rad: FloatArray | None = None,
              pitch_rad: FloatArray | None = None, heading_rad: FloatArray | None = None,
              solution: str | Sequence[str] = "", num_sats: int | Sequence[int] | IntArray = 0,
              sd_enu_m: FloatArray | None = None, sd_vel_enu: FloatArray | None = None,
              sd_att_rad: FloatArray | None = None) -> TrajectoryRows:
        t = np.asarray(gps_ns, dtype=np.int64).reshape(-1)
        n = len(t)

        def col(x: object) -> FloatArray:
            return np.full(n, math.nan) if x is None else np.asarray(x, dtype=np.float64).reshape(n)

        def vec(x: object) -> FloatArray:
            return np.full((n, 3), math.nan) if x is None else np.asarray(x, dtype=np.float64).reshape(n, 3)

        modes = np.full(n, solution) if isinstance(solution, str) else np.asarray(solution, dtype=np.str_)
        sats = np.broadcast_to(np.asarray(num_sats, dtype=np.int64), (n,)).copy()
        return cls(t, col(lat_rad), col(lon_rad), col(height_m), vec(vel_enu), col(roll_rad),
                   col(pitch_rad), col(heading_rad), modes.astype(np.str_), sats, vec(sd_enu_m),
                   vec(sd_vel_enu), vec(sd_att_rad))

    @classmethod
    def concatenate(cls, parts: Sequence[TrajectoryRows]) -> TrajectoryRows:
        if not parts:
            return cls.build([], [], [], [])
        names = cls.__dataclass_fields__
        return cls(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in names})


_REFERENCE_DECIMALS = (0, 7, 9, 9, 4, 4, 4, 4, 5, 5, 5)
# the numeric columns after "solution": num_sats, then the sigmas
_OUTPUT_DECIMALS = (*_REFERENCE_DECIMALS, 0, 4, 4, 4, 5, 5, 5, 5, 5, 5)
CHUNK_ROWS = 20_000


def _numeric(rows: RowSource, output: bool, part: slice) -> FloatArray:
    deg = 180.0 / math.pi
    gps_ns = np.asarray(rows.gps_ns[part], dtype=np.int64)
    week = gps_ns // NS_PER_WEEK
    tow = (gps_ns - week * NS_PER_WEEK) / NS_PER_S
    heading = np.mod(rows.heading_rad[part] * deg, 360.0)
    heading = np.where(heading >= 360.0 - 5e-6, 0.0, heading)    # would print as 360.00000
    cols = [week, tow, rows.lat_rad[part] * deg, rows.lon_rad[part] * deg, rows.height_m[part],
            rows.vel_enu[part], rows.roll_rad[part] * deg, rows.pitch_rad[part] * deg, heading]
    if output:
        sd_enu = rows.sd_enu_m[part]
        cols += [rows.num_sats[part], sd_enu[:, 1], sd_enu[:, 0], sd_enu[:, 2], rows.sd_vel_enu[part],
                 rows.sd_att_rad[part] * deg]
    return np.column_stack(cols)


def format_bytes(rows: RowSource, output: bool = True, part: slice | None = None,
                 compiled: bool | None = None) -> bytes:
    """The CSV lines (with line ends) of ``part`` of the rows, as bytes (compiled fixed-point,
    :mod:`insgps_ros.io.fixed_format`; NaN, an unknown value, is an empty cell). ``compiled``: as
    in :func:`~insgps_ros.io.fixed_format.format_table` (None: chosen by the part's size; a writer
    of a large table in chunks passes True, so its last, shorter chunk is not formatted in Python)."""
    part = slice(0, len(rows.gps_ns)) if part is None else part
    values = _numeric(rows, output, part)
    if not output:
        return format_table(values, _REFERENCE_DECIMALS, compiled=compiled)
    labels, codes = np.unique(np.asarray(rows.mode[part]), return_inverse=True)
    return format_table(values, _OUTPUT_DECIMALS, 10, [str(x) for x in labels], codes.astype(np.int64),
                        compiled=compiled)


def format_rows(rows: RowSource, output: bool = True) -> list[str]:
    """CSV lines (without line ends) of the output layout, or of the reference layout."""
    text = format_bytes(rows, output).decode()
    return text.splitlines()
