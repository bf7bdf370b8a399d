"""Integrated solutions as trajectory CSV (../shared/DESIGN.md output layout), written in one go.

    gps_week,gps_tow_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,pitch_deg,
    heading_deg,solution,num_sats,sd_north_m,sd_east_m,sd_up_m,sd_vel_e_mps,sd_vel_n_mps,
    sd_vel_u_mps,sd_roll_deg,sd_pitch_deg,sd_heading_deg

``solution`` says what produced the row: ``ins-dgps`` (DD pseudorange update within the last
1.5 s), ``ins-spp`` (undifferenced pseudorange), ``ins-gnss`` (loosely coupled receiver fix),
``ins-free`` (no position update within 1.5 s: coasting on the INS), ``ins-align`` (the heading is
not aligned yet: position and velocity are GNSS-aided, heading and the sigmas are not to be
trusted). ``num_sats``: satellites of the last position update.

Formatting is one C-level ``%`` per row (measured 0.5 s per 115 200 rows, where the per-cell
writer of ``insgps ins`` took 2.9 s). The file is written to a temporary name in the same folder
and renamed when complete, so a failed run never leaves a file that looks like a result.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from insgps_ros.io.errors import DataError
from insgps_ros.nav.filter.output import Solution
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK

COLUMNS = (
    "gps_week",
    "gps_tow_s",
    "lat_deg",
    "lon_deg",
    "height_m",
    "vel_e_mps",
    "vel_n_mps",
    "vel_u_mps",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
    "solution",
    "num_sats",
    "sd_north_m",
    "sd_east_m",
    "sd_up_m",
    "sd_vel_e_mps",
    "sd_vel_n_mps",
    "sd_vel_u_mps",
    "sd_roll_deg",
    "sd_pitch_deg",
    "sd_heading_deg",
)
_FMT = ",".join(
    [
        "%d",
        "%.7f",
        "%.9f",
        "%.9f",
        "%.4f",
        "%.4f",
        "%.4f",
        "%.4f",
        "%.5f",
        "%.5f",
        "%.5f",
        "%s",
        "%d",
        "%.4f",
        "%.4f",
        "%.4f",
        "%.5f",
        "%.5f",
        "%.5f",
        "%.5f",
        "%.5f",
        "%.5f",
    ]
)


def format_rows(sol: Solution) -> str:
    deg = 180.0 / math.pi
    week = sol.gps_ns // NS_PER_WEEK
    tow = (sol.gps_ns - week * NS_PER_WEEK) / NS_PER_S
    heading = np.mod(sol.heading_rad * deg, 360.0)
    heading = np.where(heading >= 360.0 - 5e-6, 0.0, heading)
    cols = [
        week.tolist(),
        tow.tolist(),
        (sol.lat_rad * deg).tolist(),
        (sol.lon_rad * deg).tolist(),
        sol.height_m.tolist(),
        sol.vel_enu[:, 0].tolist(),
        sol.vel_enu[:, 1].tolist(),
        sol.vel_enu[:, 2].tolist(),
        (sol.roll_rad * deg).tolist(),
        (sol.pitch_rad * deg).tolist(),
        heading.tolist(),
        sol.mode.tolist(),
        sol.num_sats.tolist(),
        sol.sd_enu_m[:, 1].tolist(),
        sol.sd_enu_m[:, 0].tolist(),
        sol.sd_enu_m[:, 2].tolist(),
        sol.sd_vel_enu[:, 0].tolist(),
        sol.sd_vel_enu[:, 1].tolist(),
        sol.sd_vel_enu[:, 2].tolist(),
        *[(sol.sd_att_rad[:, i] * deg).tolist() for i in range(3)],
    ]
    fmt = _FMT
    return "\n".join([fmt % r for r in zip(*cols, strict=True)])


def write_solution(path: Path, sol: Solution, comments: Iterable[str] = ()) -> None:
    """Write atomically (temporary file + rename); DataError naming the file on failure."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    text = "".join(f"# {c}\n" for c in comments) + ",".join(COLUMNS) + "\n"
    body = format_rows(sol)
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            if body:
                fh.write(body)
                fh.write("\n")
        os.replace(tmp, path)
    except OSError as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise DataError(f"{path}: cannot write the solution: {err}") from err
