# Corrections from the integration filter to the mechanization, referring to the time of a GPS epoch.
# The mechanization applies them to its stored state at gps_time_ns and re-integrates from there.
# Error state order (15): position error e-frame (m), velocity error e-frame (m/s),
# misalignment e-frame (rad), gyro drift body (rad/s), accelerometer bias body (m/s^2).

uint32 STATE_DIM = 15

std_msgs/Header header
uint64 sequence
int64 gps_time_ns                   # the epoch the correction refers to
geometry_msgs/Vector3 delta_position_e_m
geometry_msgs/Vector3 delta_vel_e_mps
geometry_msgs/Vector3 misalignment_e_rad
geometry_msgs/Vector3 gyro_drift_radps    # total estimate (not an increment), body axes
geometry_msgs/Vector3 accel_bias_mps2     # total estimate (not an increment), body axes
float64[] covariance                # row-major STATE_DIM x STATE_DIM, after the update
