"""Receiver byte streams: UBX, RTCM 3 and NMEA from any ``read(n)`` source into the GNSS types.

    stream        one frame decoder over mixed UBX / RTCM 3 / NMEA (checksums, resync, counters)
    ubx, rtcm3, nmea, gps_lnav   message payloads -> observations, ephemerides, fixes, heading
    decoder       one receiver's stream -> records;  logs: UBX / RTCM 3 log files -> epochs, ...
    sources       serial:, tcp:, ntrip, file: byte sources;  ntrip: the NTRIP client
    ubx_encode, rtcm3_encode, sim   simulated receivers (encoders, pacing to a pty or TCP)
    types         what the decoders produce besides the nav/gnss types (fixes, station position)
"""
