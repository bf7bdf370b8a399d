# Local clock disciplined to GPS time by the 1PPS edge and the receiver's time message.
# gps_time = local_time + offset_ns + drift_ppb * 1e-9 * (local_time - reference_local_ns)

uint8 STATUS_FREE_RUN = 0           # no PPS yet: offset from the receiver message only
uint8 STATUS_LOCKED = 1             # PPS edges arriving and disciplining the clock
uint8 STATUS_HOLDOVER = 2           # PPS lost: extrapolating with the last drift

std_msgs/Header header
uint8 status
int64 reference_local_ns            # local monotonic clock reading where the model refers (the last PPS
                                    # edge; in holdover the publication time, sigma grown to it)
# header.stamp: the GPS time at reference_local_ns, as ROS time (UTC)
int64 offset_ns                     # GPS time minus local time at reference_local_ns
float64 drift_ppb                   # rate of the local clock relative to GPS time
float64 offset_sigma_ns
# Full model, so that a consumer can grow the sigma to any local time (two-state clock model):
# var(t) = P_oo + 2 P_od dt + P_dd dt^2 + q_wf dt + q_rwf dt^3 / 3, dt in seconds from the reference.
float64 drift_sigma_ppb
float64 offset_drift_covariance_ns_ppb    # P_od
float64 white_frequency_noise_ns2_per_s   # q_wf
float64 frequency_random_walk_ppb2_per_s  # q_rwf
uint32 leap_seconds                 # GPS - UTC
uint64 pps_count
uint64 pps_missed
