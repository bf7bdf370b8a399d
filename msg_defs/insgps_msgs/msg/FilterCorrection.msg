# The integration filter's result at one GPS epoch, for the mechanization node (DESIGN.md, "Feedback
# across processes"): the corrected state of the IMU point at gps_time_ns, after the update and the
# feedback. The mechanization restarts from it at gps_time_ns and re-integrates its stored samples.
# Error state order (17, insgps_ros/nav/filter/states.py): position error e-frame (m), velocity
# error e-frame (m/s), misalignment e-frame (rad), gyro drift body (rad/s), accelerometer bias body
# (m/s^2), receiver clock bias (m), clock drift (m/s). Errors are computed minus true.
# header.stamp: gps_time_ns as ROS time (UTC).

uint32 STATE_DIM = 17

std_msgs/Header header
uint64 sequence
int64 gps_time_ns                   # the epoch the correction refers to
string kind                         # "start", "gnss", "heading", "restart"
string mode                         # "ins-dgps", "ins-spp", "ins-free", "ins-align"
uint32 num_sats
geometry_msgs/Point position_e_m          # corrected IMU point, ECEF
geometry_msgs/Vector3 vel_e_mps
geometry_msgs/Quaternion quat_e_b         # C_b^e (thesis body), x y z w
geometry_msgs/Vector3 delta_position_e_m  # the correction applied at this epoch (prior minus posterior)
geometry_msgs/Vector3 delta_vel_e_mps
geometry_msgs/Vector3 misalignment_e_rad
geometry_msgs/Vector3 gyro_drift_radps    # total estimate (not an increment), body axes
geometry_msgs/Vector3 accel_bias_mps2     # total estimate (not an increment), body axes
float64[] covariance                # row-major STATE_DIM x STATE_DIM, after the update
