"""Every topic of the graph, its type and its QoS: who owns which topic is read here.

| topic | type | publisher | QoS |
|---|---|---|---|
| /insgps/time/clock_model | insgps_msgs/ClockModel | timebase | EVENTS |
| /insgps/time/reference | sensor_msgs/TimeReference | timebase | EVENTS |
| /insgps/imu/raw | insgps_msgs/RawImuBlock | imu_sampler | SENSOR |
| /insgps/gps/remote/observations | insgps_msgs/ObservationEpoch | gps_parser | EVENTS |
| /insgps/gps/master/observations | insgps_msgs/ObservationEpoch | gps_parser | EVENTS |
| /insgps/gps/ephemeris | insgps_msgs/GpsEphemeris | gps_parser | LATCHED |
| /insgps/gps/ephemeris/kepler | insgps_msgs/KeplerEphemeris (Galileo, BeiDou) | gps_parser | LATCHED |
| /insgps/gps/ephemeris/glonass | insgps_msgs/GlonassEphemeris | gps_parser | LATCHED |
| /insgps/gps/heading | insgps_msgs/DualAntennaHeading | gps_parser | EVENTS |
| /insgps/gps/remote/fix | sensor_msgs/NavSatFix (the receiver's own) | gps_parser | EVENTS |
| /insgps/ins/state | insgps_msgs/InsState (64 Hz) | mechanization | SENSOR |
| /insgps/imu | sensor_msgs/Imu (64 Hz, orientation, REP-103) | mechanization | SENSOR |
| /insgps/odometry | nav_msgs/Odometry (64 Hz) | mechanization | SENSOR |
| /insgps/ekf/correction | insgps_msgs/FilterCorrection | ekf | EVENTS |
| /insgps/fix | sensor_msgs/NavSatFix (filter, IMU point, per GNSS epoch) | ekf | EVENTS |
| /diagnostics | diagnostic_msgs/DiagnosticArray | every node | 10 |
"""

from __future__ import annotations

CLOCK_MODEL = "/insgps/time/clock_model"
TIME_REFERENCE = "/insgps/time/reference"
RAW_IMU = "/insgps/imu/raw"
REMOTE_OBS = "/insgps/gps/remote/observations"
MASTER_OBS = "/insgps/gps/master/observations"
EPHEMERIS = "/insgps/gps/ephemeris"
KEPLER_EPHEMERIS = "/insgps/gps/ephemeris/kepler"
GLONASS_EPHEMERIS = "/insgps/gps/ephemeris/glonass"
HEADING = "/insgps/gps/heading"
RECEIVER_FIX = "/insgps/gps/remote/fix"
INS_STATE = "/insgps/ins/state"
IMU = "/insgps/imu"
ODOMETRY = "/insgps/odometry"
CORRECTION = "/insgps/ekf/correction"
FIX = "/insgps/fix"
DIAGNOSTICS = "/diagnostics"

# topic -> ROS type name (the recorder and the bag reader use this table)
TYPES = {
    CLOCK_MODEL: "insgps_msgs/msg/ClockModel",
    TIME_REFERENCE: "sensor_msgs/msg/TimeReference",
    RAW_IMU: "insgps_msgs/msg/RawImuBlock",
    REMOTE_OBS: "insgps_msgs/msg/ObservationEpoch",
    MASTER_OBS: "insgps_msgs/msg/ObservationEpoch",
    EPHEMERIS: "insgps_msgs/msg/GpsEphemeris",
    KEPLER_EPHEMERIS: "insgps_msgs/msg/KeplerEphemeris",
    GLONASS_EPHEMERIS: "insgps_msgs/msg/GlonassEphemeris",
    HEADING: "insgps_msgs/msg/DualAntennaHeading",
    RECEIVER_FIX: "sensor_msgs/msg/NavSatFix",
    INS_STATE: "insgps_msgs/msg/InsState",
    IMU: "sensor_msgs/msg/Imu",
    ODOMETRY: "nav_msgs/msg/Odometry",
    CORRECTION: "insgps_msgs/msg/FilterCorrection",
    FIX: "sensor_msgs/msg/NavSatFix",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}
