# A GPS LNAV broadcast ephemeris (IS-GPS-200 subframes 1-3) with units in the field names.
# header.stamp: when the ephemeris was received/decoded.

std_msgs/Header header
uint8 prn
uint16 week                         # full GPS week number of toe (rollover resolved)
float64 toe_s                       # time of ephemeris, seconds of week
float64 toc_s                       # time of clock, seconds of week
float64 sqrt_a_sqrtm                # square root of the semi-major axis, m^0.5
float64 eccentricity
float64 i0_rad
float64 omega0_rad                  # longitude of ascending node at weekly epoch
float64 omega_rad                   # argument of perigee
float64 m0_rad
float64 delta_n_radps
float64 idot_radps
float64 omega_dot_radps
float64 cuc_rad
float64 cus_rad
float64 crc_m
float64 crs_m
float64 cic_rad
float64 cis_rad
float64 af0_s
float64 af1_sps
float64 af2_sps2
float64 tgd_s
uint16 iode
uint16 iodc
uint8 health                        # SV health bits, 0 = healthy
float64 ura_m                       # user range accuracy
float64 fit_interval_h
float64 transmission_time_s         # seconds of week of transmission (how of subframe 1), -1 if unknown
