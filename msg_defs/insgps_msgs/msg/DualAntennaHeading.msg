# Attitude from a GPS dual-antenna (moving-base) baseline.
# header.stamp: time of validity. Angles in the local level frame (ENU):
# heading clockwise from North in [0, 2*pi), pitch of the baseline positive up.

uint8 FLAG_HEADING_VALID = 1
uint8 FLAG_PITCH_VALID = 2
uint8 FLAG_CARRIER_FIXED = 4        # baseline from fixed carrier-phase ambiguities

std_msgs/Header header
string receiver_id
int64 gps_time_ns
float64 heading_rad
float64 pitch_rad
float64 heading_sigma_rad
float64 pitch_sigma_rad
float64 baseline_length_m
geometry_msgs/Vector3 baseline_enu_m
uint8 flags
