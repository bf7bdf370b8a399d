# The shipped calibration of the simulated MotionPak (config/motionpak.yaml): regenerate with
#   insgps imu-sim --scenario static --minutes 60 --imu static60.csv --truth static60_truth.csv --seed 7 --truth-rate-hz 1
#   insgps imu-calibrate --imu static60.csv --lat-deg 51.08 --height-m 1100 --heading-deg 30 --config config/compensation.yaml --out config/compensation.yaml
# (scale factor / misalignment: the simulated unit's values, as from a lab calibration)
# Inertial sensor compensation (insgps_ros/nav/imu/compensation.py), ROS 2 params-file format.
# Temperature polynomials fitted by: insgps imu-calibrate --imu /tmp/static60.csv --lat-deg 51.08
#   --height-m 1100.0 --roll-deg 0.0 --pitch-deg 0.0 --heading-deg 30.0 --degree 2 --config config/compensation.yaml
# 230400 samples at 64 Hz, temperature 19.99..32.99 °C; fit residual rms gyro 175.3, 175.9, 175.5 deg/h, accel 0.604, 0.919, 0.620 mg.
# Keys: lowpass_* and average_samples (§3.2.1; cut-off chosen in compensation.py's docstring);
# gyro_drift_poly_<axis>_dps / accel_bias_poly_<axis>_mg: coefficients of (T - temp_ref_C)^k,
# k = 0.., in deg/s (mg) per °C^k; *_scale_error_percent and *_misalignment_deg (theta_xy, theta_xz,
# theta_yx, theta_yz, theta_zx, theta_zy) of eqs. 3.4/3.5, from a lab calibration;
# sample_time_tolerance_us: a sample further than this from the 640 Hz grid is a gap.
mechanization:
  ros__parameters:
    sample_rate_hz: 640.0
    lowpass_order: 3
    lowpass_cutoff_hz: 25.0
    average_samples: 10
    sample_time_tolerance_us: 100.0
    temp_ref_C: 25.0
    gyro_drift_poly_x_dps: [0.897511, 0.01205004, -0.0001685143]
    gyro_drift_poly_y_dps: [-0.5988389, -0.007682927, 0.0001508744]
    gyro_drift_poly_z_dps: [1.206053, 0.01506105, 0.0002539842]
    accel_bias_poly_x_mg: [7.601145, 0.1398616, -0.00928709]
    accel_bias_poly_y_mg: [-3.599803, 0.01161845, 0.01424076]
    accel_bias_poly_z_mg: [9.568003, 0.1424042, 0.01120929]
    gyro_scale_error_percent: [0.5, -0.3, 0.4]
    gyro_misalignment_deg: [0.3, -0.2, 0.25, 0.15, -0.3, 0.2]
    accel_scale_error_percent: [0.2, -0.15, 0.1]
    accel_misalignment_deg: [0.2, 0.1, -0.15, 0.25, 0.1, -0.2]
