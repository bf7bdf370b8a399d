"""The inertial sensor assembly: MotionPak sensor model, error compensation, calibration (ch. 2, §3.2).

Channel order everywhere (as insgps_msgs/RawImuBlock): gyro x, y, z; accelerometer x, y, z;
temperature; thesis body axes (x right, y forward, z up).
"""
