"""Library flows: what a command does, as typed functions the CLI, the nodes and bag replay share.

Each flow takes its inputs (paths or decoded data) and settings, calls :mod:`insgps_ros.io` and
:mod:`insgps_ros.nav`, and returns a typed result (rows in the trajectory layout, statistics, what
it decided); it neither parses arguments nor prints. Errors are the layers' own: DataError for
input files (naming file and line), ConfigError for parameters, NavError for what the
navigation cannot do.

    gnss          GNSS-only SPP/DGPS over observation files       (insgps gnss)
    ins           free-inertial navigation from an IMU file       (insgps ins)
    receiver_sim  simulated receivers' byte streams               (insgps receiver-sim)
"""
