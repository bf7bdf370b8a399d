# One signal's observation from one satellite at one receiver epoch.

uint8 SYSTEM_GPS = 1
uint8 SYSTEM_SBAS = 2
uint8 SYSTEM_GALILEO = 3
uint8 SYSTEM_BEIDOU = 4
uint8 SYSTEM_QZSS = 5
uint8 SYSTEM_GLONASS = 6
uint8 SYSTEM_IRNSS = 7

# Validity bits of the fields below.
uint8 FLAG_PSEUDORANGE_VALID = 1
uint8 FLAG_CARRIER_VALID = 2
uint8 FLAG_DOPPLER_VALID = 4
uint8 FLAG_HALF_CYCLE_RESOLVED = 8
uint8 FLAG_CYCLE_SLIP = 16          # loss of lock indicated since the previous epoch

uint8 system
uint8 prn                           # satellite number within its system (GPS PRN 1-32)
string signal                       # RINEX 3 observation code of the signal, e.g. "1C" for GPS L1 C/A
float64 frequency_hz                # carrier frequency of the signal
float64 pseudorange_m
float64 carrier_phase_cycles
float64 doppler_hz                  # sign as RINEX: positive when the satellite approaches
float32 cn0_dbhz
float32 lock_time_s
float32 pseudorange_sigma_m         # receiver's own estimate, 0 when unknown
float32 carrier_phase_sigma_cycles
float32 doppler_sigma_hz
uint8 flags
