# A block of consecutive raw samples from the 640 Hz analogue IMU sampler (MotionPak, 7 channels).
# header.stamp: time of validity of the first sample on the disciplined clock (ROS time, UTC).
# Samples are uniform in time: sample k is valid at first_sample_gps_time_ns + k * 1e9 / sample_rate_hz,
# unless sample_gps_time_ns is non-empty, in which case it gives each sample's time (hardware-timed DAQs
# with a PPS-tied clock may still report per-sample times after a resync).

# Channel order inside each row of samples[].
uint8 CHANNEL_GYRO_X = 0
uint8 CHANNEL_GYRO_Y = 1
uint8 CHANNEL_GYRO_Z = 2
uint8 CHANNEL_ACCEL_X = 3
uint8 CHANNEL_ACCEL_Y = 4
uint8 CHANNEL_ACCEL_Z = 5
uint8 CHANNEL_TEMPERATURE = 6
uint8 NUM_CHANNELS = 7

# Units of samples[]: raw DAQ volts (calibration from config) or engineering units
# (rad/s for gyros, m/s^2 for accelerometers, degrees Celsius for temperature).
uint8 UNITS_VOLTS = 0
uint8 UNITS_ENGINEERING = 1

# Status bits.
uint32 STATUS_OK = 0
uint32 STATUS_DAQ_OVERRUN = 1       # the DAQ buffer overflowed before this block; samples were lost
uint32 STATUS_TIME_UNLOCKED = 2     # the timebase was not locked to PPS when this block was stamped
uint32 STATUS_SIMULATED = 4         # samples come from the simulated DAQ backend

std_msgs/Header header
uint64 sequence                     # block counter, +1 per block; a jump means lost blocks
uint64 first_sample_index           # running sample count since the sampler started
int64 first_sample_gps_time_ns      # GPS time of the first sample, ns since 1980-01-06T00:00:00
float64 sample_rate_hz              # nominal sample rate (640 Hz for the MotionPak)
uint8 units
uint32 status
uint32 num_samples
uint64 lost_samples                 # samples lost right before this block (first_sample_index jumped)
float64 time_sigma_ns               # 1-sigma of the sample times (the clock model's, at this block)
float64[] samples                   # row-major, num_samples x NUM_CHANNELS
int64[] sample_gps_time_ns          # empty, or one GPS time (ns) per sample
