# A GLONASS FDMA broadcast ephemeris (ICD GLONASS 2008, 4.4): the state vector at tb in PZ-90
# (taken as ITRF/WGS-84 to metre level), integrated by the receiver of the message (nav/gnss/glonass.py).
# header.stamp: when the ephemeris was received/decoded.

std_msgs/Header header
uint8 prn                           # slot number 1-24
int8 frequency_channel              # k, -7..+6: carrier 1602 MHz + k x 562.5 kHz
int64 toe_gps_ns                    # tb as GPS time, ns since 1980-01-06
float64[3] pos_e_m                  # position at tb, m
float64[3] vel_e_mps                # velocity at tb, m/s
float64[3] acc_e_mps2               # luni-solar acceleration, m/s^2
float64 minus_tau_n_s               # -tau_n: satellite clock bias as RINEX writes it, s
float64 gamma_n                     # relative frequency bias
uint8 health                        # Bn, 0 = healthy
int32 age_days                      # En, days since the data were uploaded
int64 transmission_gps_ns           # message frame time as GPS time, ns
float64 ura_m                       # range accuracy the solvers assume, m
float64 fit_interval_h              # validity around tb, h
