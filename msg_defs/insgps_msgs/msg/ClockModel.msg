# Local clock disciplined to GPS time by the 1PPS edge and the receiver's time message.
# gps_time = local_time + offset_ns + drift_ppb * 1e-9 * (local_time - reference_local_ns)

uint8 STATUS_FREE_RUN = 0           # no PPS yet: offset from the receiver message only
uint8 STATUS_LOCKED = 1             # PPS edges arriving and disciplining the clock
uint8 STATUS_HOLDOVER = 2           # PPS lost: extrapolating with the last drift

std_msgs/Header header
uint8 status
int64 reference_local_ns            # local monotonic clock reading at the last PPS edge
int64 offset_ns                     # GPS time minus local time at reference_local_ns
float64 drift_ppb                   # rate of the local clock relative to GPS time
float64 offset_sigma_ns
uint32 leap_seconds                 # GPS - UTC
uint64 pps_count
uint64 pps_missed
