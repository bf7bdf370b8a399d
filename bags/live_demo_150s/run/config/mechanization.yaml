# Node mechanization: compensation (insgps_ros/nav/imu/compensation.py) and strapdown
# (insgps_ros/nav/strapdown.py). ROS 2 params-file format; specs: insgps_ros/params/mechanization.py.
# The shipped calibration of the simulated MotionPak (config/imu_sim.yaml): regenerate with
#   insgps imu-sim --scenario static --minutes 60 --imu static60.csv --truth static60_truth.csv --seed 7 --truth-rate-hz 1
#   insgps imu-calibrate --imu static60.csv --lat-deg 51.08 --height-m 1100 --heading-deg 30 --config config/mechanization.yaml --out config/mechanization.yaml
# (scale factor / misalignment: the simulated unit's values, as from a lab calibration).
# Temperature polynomials fitted by: insgps imu-calibrate --imu /tmp/static60.csv --lat-deg 51.08
#   --height-m 1100.0 --roll-deg 0.0 --pitch-deg 0.0 --heading-deg 30.0 --degree 2 --config config/compensation.yaml
# 230400 samples at 64 Hz, temperature 19.99..32.99 °C; fit residual rms gyro 175.3, 175.9, 175.5 deg/h, accel 0.604, 0.919, 0.620 mg.
# Low-pass cut-off: chosen in compensation.py's docstring. coning_sculling: negligible for vehicles at
# 64 Hz (benchmarks/results/ins.json), it matters under vibration.
mechanization:
  ros__parameters:
    sample_rate_hz: 640.0  # raw sampling rate (§2.2) [Hz]
    lowpass_order: 3  # Butterworth order (§3.2.1: third order)
    lowpass_cutoff_hz: 25.0  # Butterworth cut-off [Hz]
    average_samples: 10  # filtered samples averaged per output (§3.2.1: 10 -> 64 Hz)
    sample_time_tolerance_us: 100.0  # a sample further than this from the nominal grid is a gap [us]
    temp_ref_C: 25.0  # reference temperature of the polynomials [°C]
    gyro_drift_poly_x_dps: [0.897511, 0.01205004, -0.0001685143]  # gyro x drift, coefficients of (T - temp_ref_C)^k [deg/s per °C^k]
    gyro_drift_poly_y_dps: [-0.5988389, -0.007682927, 0.0001508744]  # gyro y drift, coefficients of (T - temp_ref_C)^k [deg/s per °C^k]
    gyro_drift_poly_z_dps: [1.206053, 0.01506105, 0.0002539842]  # gyro z drift, coefficients of (T - temp_ref_C)^k [deg/s per °C^k]
    accel_bias_poly_x_mg: [7.601145, 0.1398616, -0.00928709]  # accelerometer x bias, coefficients of (T - temp_ref_C)^k [mg per °C^k]
    accel_bias_poly_y_mg: [-3.599803, 0.01161845, 0.01424076]  # accelerometer y bias, coefficients of (T - temp_ref_C)^k [mg per °C^k]
    accel_bias_poly_z_mg: [9.568003, 0.1424042, 0.01120929]  # accelerometer z bias, coefficients of (T - temp_ref_C)^k [mg per °C^k]
    gyro_scale_error_percent: [0.5, -0.3, 0.4]  # gyro scale factor errors to remove [%]
    gyro_misalignment_deg: [0.3, -0.2, 0.25, 0.15, -0.3, 0.2]  # gyro misalignments of eq. 3.5 to remove (xy, xz, yx, yz, zx, zy) [deg]
    accel_scale_error_percent: [0.2, -0.15, 0.1]  # accelerometer scale factor errors to remove [%]
    accel_misalignment_deg: [0.2, 0.1, -0.15, 0.25, 0.1, -0.2]  # accelerometer misalignments of eq. 3.4 to remove (xy, xz, yx, yz, zx, zy) [deg]
    coning_sculling: true  # apply the two-interval coning and sculling corrections (§3.3)
    history_s: 30.0  # node: rows kept for re-integration (GNSS and base latency, ekf hold, with margin) [s]
    aided_timeout_s: 3.0  # node: no correction for this long: free-inertial [s]
    filter_config_file: ""  # node: ekf.yaml for the covariance's process noise ('': the shipped one)
    imu_frame_id: "base_link"  # node: sensor_msgs/Imu frame (ROS body axes of the IMU point)
    odom_frame_id: "insgps_enu"  # node: Odometry frame: ENU tangent plane at the first corrected position
    odom_child_frame_id: "base_link"  # node: Odometry child frame
    realtime_priority: 20  # node process: SCHED_FIFO priority of its threads (0: normal class; insgps_ros/params/realtime.py)
    realtime_max_burst_s: 10.0  # runaway guard (RLIMIT_RTTIME) for the realtime threads, s
