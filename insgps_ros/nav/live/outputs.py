"""The navigation outputs in the frames users' tools expect (REP-103, REP-105, REP-145).

From the IMU point's e-frame state and the filter's error covariance (state order of
:mod:`insgps_ros.nav.filter.states`):

- position geodetic (WGS-84) and its covariance in ENU, m² (NavSatFix);
- velocity ENU and in ROS body axes, with covariances;
- orientation of the ROS body (x forward, y left, z up) in ENU as a quaternion (x, y, z, w), through
  the one conversion of :mod:`insgps_ros.nav.frames`, and its covariance: the misalignment psi of
  the error state rotated from e into ENU, i.e. small rotations about the fixed East, North, Up
  axes, rad² (the convention robot_localization applies to sensor_msgs/Imu);
- angular rate and specific force in ROS body axes with the covariances of the filter's residual
  gyro drift and accelerometer bias;
- roll, pitch, heading of the thesis convention (eq. 3.3; heading clockwise from North) for
  InsState and the reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth, frames
from insgps_ros.nav.attitude import dcm_to_quat, euler_from_dcm_l_b, heading_from_yaw, quat_to_dcm
from insgps_ros.nav.filter import states as ix

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class NavOutput:
    lat_rad: float
    lon_rad: float
    height_m: float
    pos_cov_enu_m2: FloatArray  # 3x3
    vel_enu_mps: FloatArray
    vel_cov_enu: FloatArray
    vel_ros_b_mps: FloatArray  # velocity in ROS body axes (Odometry twist)
    vel_cov_ros_b: FloatArray
    quat_enu_ros_xyzw: FloatArray  # ROS body -> ENU
    att_cov_enu_rad2: FloatArray  # about East, North, Up
    omega_ros_b: FloatArray  # compensated angular rate (rad/s), ROS body axes
    omega_cov_ros_b: FloatArray
    f_ros_b: FloatArray  # specific force (m/s^2), ROS body axes
    f_cov_ros_b: FloatArray
    roll_rad: float
    pitch_rad: float
    heading_rad: float  # clockwise from North
    dcm_l_b: FloatArray  # thesis body -> ENU


def nav_output(
    pos_e: FloatArray,
    vel_e: FloatArray,
    q_e_b: FloatArray,
    covariance: FloatArray,
    omega_ib_b: FloatArray,
    f_b: FloatArray,
) -> NavOutput:
    lat, lon, h = earth.ecef_to_geodetic(np.asarray(pos_e, dtype=np.float64))
    c_e_l = earth.dcm_e_l(lat, lon)  # ENU -> e
    c_l_e = c_e_l.T
    dcm_e_b = quat_to_dcm(np.asarray(q_e_b, dtype=np.float64))
    dcm_l_b = c_l_e @ dcm_e_b
    p = np.asarray(covariance, dtype=np.float64)
    dcm_l_ros = frames.dcm_l_ros_from_dcm_l_b(dcm_l_b)
    q = dcm_to_quat(dcm_l_ros)  # w, x, y, z
    roll, pitch, yaw = euler_from_dcm_l_b(dcm_l_b)
    vel_l = c_l_e @ np.asarray(vel_e, dtype=np.float64)
    vel_cov_l = c_l_e @ p[ix.VEL, ix.VEL] @ c_e_l
    c_ros_l = dcm_l_ros.T
    return NavOutput(
        lat_rad=float(lat),
        lon_rad=float(lon),
        height_m=float(h),
        pos_cov_enu_m2=c_l_e @ p[ix.POS, ix.POS] @ c_e_l,
        vel_enu_mps=vel_l,
        vel_cov_enu=vel_cov_l,
        vel_ros_b_mps=c_ros_l @ vel_l,
        vel_cov_ros_b=c_ros_l @ vel_cov_l @ c_ros_l.T,
        quat_enu_ros_xyzw=np.array([q[1], q[2], q[3], q[0]]),
        att_cov_enu_rad2=c_l_e @ p[ix.ATT, ix.ATT] @ c_e_l,
        omega_ros_b=frames.thesis_body_to_ros(omega_ib_b),
        omega_cov_ros_b=frames.covariance_thesis_to_ros(p[ix.GYRO, ix.GYRO]),
        f_ros_b=frames.thesis_body_to_ros(f_b),
        f_cov_ros_b=frames.covariance_thesis_to_ros(p[ix.ACCEL, ix.ACCEL]),
        roll_rad=float(roll),
        pitch_rad=float(pitch),
        heading_rad=float(heading_from_yaw(yaw)),
        dcm_l_b=dcm_l_b,
    )


def local_enu(pos_e: FloatArray, origin_e: FloatArray) -> FloatArray:
    """Position in the ENU tangent plane at ``origin_e`` (the Odometry frame of REP-105's 'map')."""
    lat, lon, _ = earth.ecef_to_geodetic(np.asarray(origin_e, dtype=np.float64))
    out: FloatArray = earth.dcm_e_l(lat, lon).T @ (np.asarray(pos_e, dtype=np.float64) - origin_e)
    return out
