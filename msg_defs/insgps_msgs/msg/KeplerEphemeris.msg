# A Keplerian broadcast ephemeris of a system other than GPS: Galileo I/NAV or F/NAV, BeiDou D1/D2
# (also QZSS-like systems later). GPS LNAV travels as GpsEphemeris (kept unchanged so that bags
# recorded before this message still replay). Same orbit and clock model as GpsEphemeris
# (IS-GPS-200 20.3.3.4.3, Galileo OS SIS ICD 5.1, BDS-SIS-ICD 5.2.4), units in the field names;
# times in the system's own scale (Galileo GST week/seconds = GPS; BeiDou BDT week/seconds).
# header.stamp: when the ephemeris was received/decoded.

uint8 SYSTEM_GALILEO = 3
uint8 SYSTEM_BEIDOU = 4

std_msgs/Header header
uint8 system                        # SYSTEM_* (= SatelliteObservation SYSTEM_*, GnssSystem values)
string nav_message                  # Galileo: "" I/NAV (clock E1/E5b), "F/NAV" (clock E1/E5a)
uint8 prn
uint16 week                         # full week number of toe in the system's time scale
float64 toe_s                       # time of ephemeris, seconds of week
float64 toc_s                       # time of clock, seconds of week
float64 sqrt_a_sqrtm
float64 eccentricity
float64 i0_rad
float64 omega0_rad
float64 omega_rad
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
float64 tgd_s                       # Galileo I/NAV BGD(E1,E5b); F/NAV (f_E1/f_E5a)^2 BGD(E1,E5a); BeiDou TGD1
int32 iode                          # IODnav (Galileo), AODE (BeiDou)
int32 iodc                          # AODC (BeiDou), -1 when not given
uint16 health                       # health bits of the message's signal, 0 = healthy
float64 ura_m                       # SISA (Galileo), URA (BeiDou)
float64 fit_interval_h
float64 transmission_time_s         # seconds of week of transmission, -1 if unknown
