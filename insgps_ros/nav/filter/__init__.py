"""The integration filter (thesis §5.2-5.3, chapters 6-7): error-state EKF, alignment, smoother.

Pure numpy/scipy (numba where measured), no rclpy, files or sockets: the ekf node and
``insgps process`` call the same step-wise API.

Frames, names, units (as :mod:`insgps_ros.nav`): e = WGS-84 ECEF, l = ENU, b = thesis body (x right,
y forward, z up); SI units and radians; GPS time in integer ns.

Error state (:mod:`.states`), 17 elements, *computed minus true* (Groves 2013 convention):

    0:3   dr_e    position error of the IMU point, e frame, m
    3:6   dv_e    velocity error, e frame, m/s
    6:9   psi_e   misalignment, e frame, rad: C_b^e(computed) = (I + [psi_e x]) C_b^e(true)
                  (thesis eq. 7.1: the e-frame misalignment errors eps_x, eps_y, eps_z)
    9:12  d_b     residual gyro drift in the rates the mechanization uses, body, rad/s
    12:15 b_b     residual accelerometer bias in the specific force it uses, body, m/s^2
    15    cdt     receiver clock bias as range, m (single-receiver mode only)
    16    cdt_dot receiver clock drift as range rate, m/s (single-receiver mode only)

The first 15 are the thesis's state vector (eq. 5.8) in another order. The clock pair is only
observed by undifferenced measurements; with double differences it stays at its prior.

Feedback (end of §5.3.2): after every update the estimated errors are removed from the
mechanized state (position, velocity, attitude) and the sensor-error estimates are added to the
compensation's drift/bias feedback; the error state is then reset to zero. So the error state is
always zero between updates and the stored covariance describes the errors of the corrected
nominal.

Modules: :mod:`.states` (indices), :mod:`.config` (tunables, units in names), :mod:`.error_model`
(eqs. 5.8-5.13 in the e frame, transition matrix and process noise), :mod:`.kalman` (Joseph
update, innovation gate of eq. 5.20), :mod:`.measurements` (eqs. 5.14-5.19, 7.5, single-receiver
and loosely coupled models), :mod:`.engine` (mechanization + covariance between epochs, partial
steps to the epoch time, feedback, sample history for late corrections), :mod:`.yaw_gsf`
(moving-base heading alignment), :mod:`.smoother` (Rauch-Tung-Striebel), :mod:`.evaluation`
(thesis-style error tables, NEES).
"""
