# All observations of one receiver at one measurement epoch.
# header.stamp: the epoch's receiver time tag converted to ROS time (UTC).

uint8 ROLE_REMOTE = 0               # the vehicle receiver
uint8 ROLE_MASTER = 1               # the base station
uint8 ROLE_HEADING = 2              # second antenna / moving-base receiver

std_msgs/Header header
uint8 role
string receiver_id
int64 gps_time_ns                   # receiver time tag, ns since the GPS epoch
float64 receiver_clock_bias_s       # if the receiver reports one (applied or not, see flags), else 0
bool clock_bias_applied             # true when the receiver has steered its tags/observables
uint8 epoch_flag                    # RINEX epoch flag (0 = OK)
geometry_msgs/Point station_position_e_m   # ECEF position of a master station, zeros when unknown
SatelliteObservation[] observations
