"""The simulated drive of ``insgps run --simulate``: the truth every simulated part shares.

A van along :func:`insgps_ros.nav.trajectory.van_segments` (stops, turns, hills; §6.4's kind of
test) starting ``vehicle_start_offset_enu_m`` from the base station, at the simulation epoch. The
trajectory is the IMU point's (the MotionPak is sampled along it); the GPS antenna follows it at the
lever arm (eqs. 5.16, 5.17, the filter's own :func:`~insgps_ros.nav.filter.measurements.antenna`),
so the simulated receivers observe the antenna the filter expects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.strapdown import StrapdownState
from insgps_ros.nav.trajectory import Trajectory, van_segments

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimulatedDrive:
    trajectory: Trajectory
    base_pos_e: FloatArray
    lever_arm_b_m: FloatArray

    @property
    def start_gps_ns(self) -> int:
        return self.trajectory.start_gps_ns

    @property
    def end_gps_ns(self) -> int:
        return self.trajectory.start_gps_ns + round(self.trajectory.duration_s * 1e9)

    def antenna(self, gps_ns: int) -> tuple[FloatArray, FloatArray]:
        """Antenna position and velocity (e-frame) at a GPS time."""
        t = self.trajectory.sample_gps(np.array([int(gps_ns)], dtype=np.int64))
        state = StrapdownState(int(gps_ns), t.pos_e[0], t.vel_e[0], t.q_e_b[0])
        a = meas.antenna(state, self.lever_arm_b_m, t.omega_ib_b[0])
        return a.pos_e, a.vel_e


def build_drive(epoch_gps_ns: int, base_lat_deg: float, base_lon_deg: float, base_height_m: float,
                offset_enu_m: tuple[float, float, float], heading_deg: float, minutes: float,
                lever_arm_b_m: FloatArray) -> SimulatedDrive:
    lat0, lon0 = math.radians(base_lat_deg), math.radians(base_lon_deg)
    base = earth.geodetic_to_ecef(lat0, lon0, base_height_m)
    start = base + earth.dcm_e_l(lat0, lon0) @ np.asarray(offset_enu_m, dtype=np.float64)
    lat, lon, h = earth.ecef_to_geodetic(start)
    traj = Trajectory(van_segments(minutes), math.degrees(lat), math.degrees(lon), float(h),
                      heading_deg=heading_deg, start_gps_ns=int(epoch_gps_ns))
    arm = np.asarray(lever_arm_b_m, dtype=np.float64)
    return SimulatedDrive(traj, np.asarray(base, dtype=np.float64), arm)
