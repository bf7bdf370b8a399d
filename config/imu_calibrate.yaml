# Offline tool imu_calibrate (insgps imu-calibrate): what a static warm-up record must show before
# its fit is written. ROS 2 params-file format, units in the key names; specs and loader:
# insgps_ros/params/imu_calibrate.py. The fit itself writes config/mechanization.yaml's section.
imu_calibrate:
  ros__parameters:
    # Residual of the polynomial fit: the shipped simulated MotionPak leaves ~175 deg/h and ~0.9 mg
    # (its white noise after the low-pass and 10:1 average); a record that moved leaves thousands.
    max_gyro_residual_dph: 1000.0
    max_accel_residual_mg: 10.0
    # The record's mean specific force must point where --roll-deg/--pitch-deg say gravity is: the
    # MotionPak's bias bounds (12.5 mg, Table 2.2) tilt it by < 1 deg.
    max_gravity_direction_error_deg: 5.0
    # Fitted bias at temp_ref_C beyond the sensor's specification (Table 2.2: gyro < 1.8 deg/s,
    # accelerometer < 12.5 mg) with a margin: a wrong attitude or site, or another sensor.
    max_gyro_bias_dps: 5.0
    max_accel_bias_mg: 50.0
