"""The one conversion from thesis body axes (x right, y forward, z up) to ROS body axes (x forward,
y left, z up, REP-103)."""

from __future__ import annotations

import numpy as np

from insgps_ros.nav import attitude, frames


def test_axes_map_as_rep103_says() -> None:
    right, forward, up = np.eye(3)
    np.testing.assert_array_equal(frames.thesis_body_to_ros(forward), [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(frames.thesis_body_to_ros(right), [0.0, -1.0, 0.0])  # right = -left
    np.testing.assert_array_equal(frames.thesis_body_to_ros(up), [0.0, 0.0, 1.0])


def test_conversion_is_a_proper_rotation() -> None:
    dcm = frames.DCM_ROS_THESIS
    np.testing.assert_allclose(dcm @ dcm.T, np.eye(3), atol=0)
    assert np.linalg.det(dcm) == 1.0


def test_orientation_of_a_vehicle_heading_east() -> None:
    """Level, heading 90 deg (clockwise from North): the ROS body x axis (forward) points East in ENU,
    and ROS body y (left) points North, whatever the thesis Euler convention does inside."""
    dcm_l_b = attitude.dcm_l_b_from_euler(0.0, 0.0, attitude.yaw_from_heading(np.pi / 2))
    dcm_l_ros = frames.dcm_l_ros_from_dcm_l_b(dcm_l_b)
    np.testing.assert_allclose(dcm_l_ros @ [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(dcm_l_ros @ [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    # a vector measured in thesis axes and in ROS axes maps to the same ENU vector
    v_b = np.array([0.3, -1.2, 0.5])
    np.testing.assert_allclose(dcm_l_ros @ frames.thesis_body_to_ros(v_b), dcm_l_b @ v_b, atol=1e-15)
