"""Free-inertial navigation from an IMU file (what ``insgps ins`` runs).

:func:`initial_state` takes the initial position, velocity and attitude from a reference
trajectory (its first row, or the row at a time of week: between rows it is interpolated, outside
them refused); :func:`free_inertial` streams the IMU file through the compensation chain (low-pass,
10:1 average, calibration) and the e-frame strapdown without aiding and yields the 64 Hz rows in
the trajectory layout (``solution`` ``ins-free``, no sigmas: free inertial navigation has no
covariance here). Rows are stamped at the ends of the compensation intervals (GPS time,
delay-corrected). The IMU data must start at or before the initial epoch; a bad line is a
DataError naming file and line. A gap in the samples ends the navigation there (free-inertial
navigation cannot bridge missing rates): the rows up to it are kept and ``InsProgress.gap`` says
where and how long.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from insgps_ros.io.errors import DataError
from insgps_ros.io.imu.csv import read_imu_csv
from insgps_ros.io.trajectory.csv import Trajectory
from insgps_ros.io.trajectory.rows import TrajectoryRows
from insgps_ros.nav import strapdown as sd
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss.types import FloatArray
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK, to_week_tow
from insgps_ros.nav.imu.compensation import ChannelCalibration, ImuCompensator
from insgps_ros.params.mechanization import MechanizationConfig

SOLUTION = "ins-free"
_ANGLES = ("roll_deg", "pitch_deg", "heading_deg")


def initial_state(reference: Trajectory, source: Path, start_tow_s: float | None = None) -> sd.StrapdownState:
    """The strapdown state at the reference's first row, or at ``start_tow_s`` (interpolated)."""
    if len(reference) == 0:
        raise DataError(f"{source}: no data rows")
    values = reference.values
    if start_tow_s is None:
        t_ns = int(reference.gps_ns[0])
        row = {c: float(v[0]) for c, v in values.items()}
        where = "row 1"
    else:
        tow = (reference.gps_ns % NS_PER_WEEK) / NS_PER_S
        if not tow.min() - 1e-3 <= start_tow_s <= tow.max() + 1e-3:
            raise DataError(f"{source}: --start-tow {start_tow_s:g} s is outside the rows "
                            f"({tow.min():.3f}..{tow.max():.3f} s of week)")
        week = int(reference.gps_ns[int(np.argmin(np.abs(tow - start_tow_s)))] // NS_PER_WEEK)
        t_ns = week * NS_PER_WEEK + round(start_tow_s * NS_PER_S)
        t = (reference.gps_ns - reference.gps_ns[0]).astype(np.float64)
        tq = float(t_ns - reference.gps_ns[0])
        row = {}
        for c, v in values.items():
            if c in _ANGLES:      # interpolate angles on the circle
                rad = np.unwrap(np.radians(v))
                row[c] = math.degrees(float(np.interp(tq, t, rad)))
            else:
                row[c] = float(np.interp(tq, t, v))
        where = f"tow {start_tow_s:g} s"
    bad = [c for c, v in row.items() if not math.isfinite(v)]
    if bad:
        raise DataError(f"{source}: initial state ({where}) has no value in {', '.join(bad)}")
    if not -90.0 <= row["lat_deg"] <= 90.0:
        raise DataError(f"{source}: initial state ({where}): lat_deg {row['lat_deg']:g} not allowed; -90..90")
    if not -180.0 <= row["lon_deg"] <= 360.0:
        raise DataError(f"{source}: initial state ({where}): lon_deg {row['lon_deg']:g} not allowed; "
                        "-180..360")
    if not -1.0e4 <= row["height_m"] <= 1.0e5:
        raise DataError(f"{source}: initial state ({where}): height_m {row['height_m']:g} not allowed; "
                        "-10000..100000 m")
    if abs(row["pitch_deg"]) > 90.0 or abs(row["roll_deg"]) > 180.0:
        raise DataError(f"{source}: initial state ({where}): roll/pitch {row['roll_deg']:g}/"
                        f"{row['pitch_deg']:g} deg not allowed; roll -180..180, pitch -90..90")
    d2r = math.pi / 180.0
    return sd.state_from_geodetic(
        t_ns, row["lat_deg"] * d2r, row["lon_deg"] * d2r, row["height_m"],
        np.array([row["vel_e_mps"], row["vel_n_mps"], row["vel_u_mps"]]), row["roll_deg"] * d2r,
        row["pitch_deg"] * d2r, row["heading_deg"] * d2r)


@dataclass
class InsProgress:
    """What :func:`free_inertial` has done so far (complete when its iterator is exhausted)."""

    rows: int = 0
    first_imu_ns: int | None = None
    last_ns: int | None = None
    last_pos_e: FloatArray | None = None
    gap: str | None = None          # where a gap in the IMU data ended the navigation


def free_inertial(imu: Path, state: sd.StrapdownState, mech: MechanizationConfig,
                  channels: ChannelCalibration, end_ns: int | None = None,
                  progress: InsProgress | None = None) -> Iterator[TrajectoryRows]:
    """Blocks of 64 Hz rows from ``state`` on, to ``end_ns`` or the end of the IMU file."""
    progress = progress if progress is not None else InsProgress()
    t0 = state.gps_ns
    chain: ImuCompensator | None = None
    mechanizer = sd.Mechanizer(state, mech.strapdown)
    period = mech.design.sample_period_ns
    for block in read_imu_csv(imu):
        if chain is None:
            chain = ImuCompensator(mech.design, mech.compensation,
                                   channels if block.units == "volts" else None, mech.tolerance_ns)
            progress.first_imu_ns = int(block.gps_ns[0])
            if progress.first_imu_ns > t0:
                raise DataError(f"{imu}: IMU data start at {to_week_tow(progress.first_imu_ns)}, after the "
                                f"initial epoch {to_week_tow(t0)} (week, tow s)")
        off = np.abs(np.diff(block.gps_ns) - period) > mech.tolerance_ns
        samples, times = block.samples, block.gps_ns
        if np.any(off):
            i = int(np.argmax(off)) + 1
            steps = (block.gps_ns[i] - block.gps_ns[i - 1]) / period
            problem = (f"{imu}:{block.lines[i]}: gap or jitter in the {1e9 / period:g} Hz samples "
                       f"({steps:.3f} periods)")
            if progress.rows == 0 and i <= mech.design.average:
                raise DataError(problem)
            # free-inertial navigation cannot bridge missing data: navigate to the gap, say so
            progress.gap = (f"{problem}; navigation ends at the last sample before it "
                            f"(line {block.lines[i - 1]})")
            samples, times = block.samples[:i], block.gps_ns[:i]
        try:
            comp = chain.process(int(times[0]), samples)
        except NavError as err:
            raise DataError(f"{imu}:{block.lines[0]}: {err}") from err
        hist = mechanizer.process(comp.gps_ns_end, comp.omega_ib_b, comp.f_b, comp.dt_ns)
        keep = np.ones(len(hist), bool) if end_ns is None else hist.gps_ns <= end_ns
        if np.any(keep):
            geo = sd.to_geodetic(hist.pos_e[keep], hist.vel_e[keep], hist.q_e_b[keep])
            yield TrajectoryRows.build(hist.gps_ns[keep], geo.lat_rad, geo.lon_rad, geo.height_m,
                                       vel_enu=geo.vel_l, roll_rad=geo.roll_rad, pitch_rad=geo.pitch_rad,
                                       heading_rad=geo.heading_rad, solution=SOLUTION, num_sats=0)
            progress.rows += int(np.count_nonzero(keep))
            j = int(np.flatnonzero(keep)[-1])
            progress.last_ns = int(hist.gps_ns[j])
            progress.last_pos_e = hist.pos_e[j].copy()
        if (end_ns is not None and len(hist) and hist.gps_ns[-1] > end_ns) or progress.gap is not None:
            break
    if progress.first_imu_ns is None:
        raise DataError(f"{imu}: no IMU samples")
    if progress.rows == 0:
        raise DataError(f"{imu}: no IMU data after the initial epoch {to_week_tow(t0)} (week, tow s)")
