# Navigation state of the IMU point after mechanization (and corrections), 64 Hz.
# header.stamp: time of validity. Frames: e = WGS-84 ECEF, b = thesis body (x right, y forward, z up).

uint8 MODE_ALIGNING = 0
uint8 MODE_FREE_INERTIAL = 1
uint8 MODE_AIDED = 2

std_msgs/Header header
int64 gps_time_ns
uint8 mode
geometry_msgs/Point position_e_m
geometry_msgs/Vector3 vel_e_mps
geometry_msgs/Quaternion quat_e_b   # rotation body -> ECEF (C_b^e)
float64 lat_rad
float64 lon_rad
float64 height_m                    # above the WGS-84 ellipsoid
float64 roll_rad
float64 pitch_rad
float64 heading_rad                 # clockwise from North
geometry_msgs/Vector3 gyro_drift_radps    # estimates in use by the compensation, body axes
geometry_msgs/Vector3 accel_bias_mps2
uint32 state_dim                    # n, the dimension of covariance (0 when not available; 17: FilterCorrection order)
float64[] covariance                # row-major n x n, state order as FilterCorrection
