"""Frame conversions at the ROS boundary.

The thesis body frame b is x right, y forward, z up; ROS REP-103 body axes ("base_link") are
x forward, y left, z up. This module holds the one conversion between them; nothing else juggles
axes at the boundary.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# Columns: thesis body axes expressed in ROS body axes, i.e. v_ros = DCM_ROS_THESIS @ v_thesis.
# thesis x (right) = ROS -y; thesis y (forward) = ROS +x; thesis z (up) = ROS +z.
DCM_ROS_THESIS: FloatArray = np.array([
    [0.0, 1.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
])


def thesis_body_to_ros(vec_b: FloatArray) -> FloatArray:
    """A vector in thesis body axes -> the same vector in ROS body axes."""
    return DCM_ROS_THESIS @ np.asarray(vec_b, dtype=np.float64)


def dcm_l_ros_from_dcm_l_b(dcm_l_b: FloatArray) -> FloatArray:
    """C_b^l (thesis body to ENU) -> C_ros^l (ROS body to ENU), the orientation ROS messages carry."""
    return np.asarray(dcm_l_b, dtype=np.float64) @ DCM_ROS_THESIS.T


def covariance_thesis_to_ros(cov_b: FloatArray) -> FloatArray:
    """A 3x3 covariance of a thesis-body vector -> the same covariance in ROS body axes."""
    out: FloatArray = DCM_ROS_THESIS @ np.asarray(cov_b, dtype=np.float64) @ DCM_ROS_THESIS.T
    return out
