"""The outside world, one subpackage per thing the system talks to.

    receivers/   receiver byte streams: framing (stream), UBX, RTCM 3, NMEA, GPS LNAV, one
                 receiver's decoder, log files, NTRIP, byte sources (serial, TCP, file), the
                 encoders and the simulated receivers
    rinex/       RINEX 2.11 / 3.x observation and navigation readers, the RINEX 3 writer
    imu/         IMU sample files (CSV) and imports of other IMU logs
    trajectory/  trajectory and reference CSV files (DESIGN.md's output layout)
    bags/        ROS 2 bags through rosbags
    daq/         DAQ backends (simulated, NI-DAQmx)             [daemon engineer]
    timing/      PPS sources and time messages                  [daemon engineer]
    gnss_files   one entry point for any GNSS file a user brings (RINEX or a receiver log)

Parsers read from any byte stream with ``read(n)``, never from a port directly. Parameter
files are not here: see :mod:`insgps_ros.params`. Every failure is a :class:`DataError` naming
the file (or stream), line or key at fault.
"""

from insgps_ros.io.errors import DataError

__all__ = ["DataError"]
