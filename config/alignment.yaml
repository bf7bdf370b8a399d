# Initial alignment (§3.4, insgps_ros/nav/alignment.py). ROS 2 params-file format.
alignment:
  ros__parameters:
    static_window_s: 1.0              # window of the static detector, s
    static_gyro_std_dps: 0.2          # static if every gyro axis std in the window is below, deg/s
                                      # (64 Hz MotionPak noise after the low-pass: ~0.04 deg/s)
    static_accel_std_mps2: 0.02       # static if every accel axis std is below, m/s^2 (noise ~0.3 mg)
    static_min_duration_s: 10.0       # shortest static period used for levelling, s
    static_max_gps_speed_mps: 0.2     # when GPS velocity is known: static only below this, m/s
    heading_min_speed_mps: 2.0        # eq. 3.6 heading from GPS velocity only above this speed, m/s
    gps_velocity_sigma_mps: 0.1       # GPS velocity sigma per horizontal axis, m/s (heading sigma = this / speed)
