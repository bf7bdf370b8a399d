"""Attitude algebra against eq. 3.3 as printed and against scipy's Rotation (independent code)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from insgps_ros.nav import attitude as att

angles = st.floats(-np.pi, np.pi, allow_nan=False)
pitches = st.floats(-1.5, 1.5, allow_nan=False)


def eq_3_3(phi: float, theta: float, psi: float) -> np.ndarray:
    """Eq. 3.3 typed in from the thesis, term by term."""
    c, s = np.cos, np.sin
    return np.array([
        [c(psi) * c(phi) - s(psi) * s(theta) * s(phi), -s(psi) * c(theta),
         c(psi) * s(phi) + s(psi) * s(theta) * c(phi)],
        [s(psi) * c(phi) + c(psi) * s(theta) * s(phi), c(psi) * c(theta),
         s(psi) * s(phi) - c(psi) * s(theta) * c(phi)],
        [-c(theta) * s(phi), s(theta), c(theta) * c(phi)],
    ])


@given(angles, pitches, angles)
def test_dcm_matches_printed_eq_3_3_and_rz_rx_ry(phi: float, theta: float, psi: float) -> None:
    dcm = att.dcm_l_b_from_euler(phi, theta, psi)
    np.testing.assert_allclose(dcm, eq_3_3(phi, theta, psi), atol=1e-15)
    np.testing.assert_allclose(dcm, att.rot_z(psi) @ att.rot_x(theta) @ att.rot_y(phi), atol=1e-15)
    # scipy: intrinsic z, x', y'' rotations give Rz Rx Ry.
    np.testing.assert_allclose(dcm, Rotation.from_euler("ZXY", [psi, theta, phi]).as_matrix(), atol=1e-14)


@given(angles, pitches, angles)
def test_euler_round_trip(phi: float, theta: float, psi: float) -> None:
    roll, pitch, yaw = att.euler_from_dcm_l_b(att.dcm_l_b_from_euler(phi, theta, psi))
    assert abs(att.wrap_pi(roll - phi)) < 1e-9
    assert abs(pitch - theta) < 1e-9
    assert abs(att.wrap_pi(yaw - psi)) < 1e-9


def test_axis_meanings() -> None:
    # Nose up (positive pitch) lifts the forward axis y_b: its ENU Up component is sin(theta).
    dcm = att.dcm_l_b_from_euler(0.0, np.radians(10.0), 0.0)
    assert dcm[2, 1] == pytest.approx(np.sin(np.radians(10.0)))
    # Positive roll about forward y_b lowers the right wing x_b (Up component -sin(phi)).
    dcm = att.dcm_l_b_from_euler(np.radians(10.0), 0.0, 0.0)
    assert dcm[2, 0] == pytest.approx(-np.sin(np.radians(10.0)))
    # Heading 90 deg (East): forward axis points East, so yaw = -90 deg.
    dcm = att.dcm_l_b_from_euler(0.0, 0.0, att.yaw_from_heading(np.radians(90.0)))
    np.testing.assert_allclose(dcm[:, 1], [1.0, 0.0, 0.0], atol=1e-15)
    assert float(att.heading_from_yaw(-np.pi / 2)) == pytest.approx(np.pi / 2)


@settings(max_examples=200)
@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4))
def test_quaternion_dcm_against_scipy(values: list[float]) -> None:
    q = np.array(values)
    if np.linalg.norm(q) < 1e-3:
        return
    q = att.quat_normalize(q)
    ref = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    np.testing.assert_allclose(att.quat_to_dcm(q), ref, atol=1e-14)
    back = att.dcm_to_quat(ref)
    # q and -q are the same rotation; at w = 0 either sign may come back.
    assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-12


@given(st.lists(st.floats(-3, 3, allow_nan=False), min_size=3, max_size=3),
       st.lists(st.floats(-3, 3, allow_nan=False), min_size=3, max_size=3))
def test_product_composes_like_dcms(a: list[float], b: list[float]) -> None:
    qa, qb = att.rotvec_to_quat(np.array(a)), att.rotvec_to_quat(np.array(b))
    np.testing.assert_allclose(att.quat_to_dcm(att.quat_mult(qa, qb)),
                               att.quat_to_dcm(qa) @ att.quat_to_dcm(qb), atol=1e-13)
    np.testing.assert_allclose(att.quat_to_dcm(qa), Rotation.from_rotvec(a).as_matrix(), atol=1e-13)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 9.99e-5, 1e-4, 0.3, 3.0])
def test_rotvec_round_trip_small_and_large(angle: float) -> None:
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    rv = angle * axis
    q = att.rotvec_to_quat(rv)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    ref = Rotation.from_rotvec(rv).as_quat()
    np.testing.assert_allclose(q, [ref[3], ref[0], ref[1], ref[2]], atol=1e-16 + 1e-15 * angle)
    np.testing.assert_allclose(att.quat_to_rotvec(q), rv, atol=1e-15)


def test_stacks_and_angle_between() -> None:
    rng = np.random.default_rng(1)
    rv = rng.normal(size=(50, 3))
    q = att.rotvec_to_quat(rv)
    dcm = att.quat_to_dcm(q)
    assert dcm.shape == (50, 3, 3)
    np.testing.assert_allclose(dcm, Rotation.from_rotvec(rv).as_matrix(), atol=1e-13)
    small = att.quat_to_dcm(att.rotvec_to_quat(np.array([1e-9, 0.0, 0.0])))
    assert float(att.rotation_angle_between(np.eye(3), small)) == pytest.approx(1e-9, rel=1e-6)
    np.testing.assert_allclose(att.skew(rv) @ rv[0], np.cross(rv, rv[0]), atol=1e-15)


def test_normalize_refuses_zero() -> None:
    with pytest.raises(att.NavError, match="zero or non-finite"):
        att.quat_normalize(np.zeros(4))
