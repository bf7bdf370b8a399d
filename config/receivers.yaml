# Receiver streams: framing limits, serial ports, NTRIP, simulated receivers (ROS 2 params-file format).
# Units are in the key names; loaders: insgps_ros/io/receivers/sources.py (receiver_stream, gps_parser),
# insgps_ros/io/receivers/ntrip.py (ntrip_client), insgps_ros/io/receivers/sim.py (receiver_sim).

receiver_stream:
  ros__parameters:
    # A false UBX header makes the decoder wait for its claimed length before it can reject it:
    # this bounds that wait (RXM-RAWX with 255 signals is 8176 bytes).
    max_ubx_payload_bytes: 8192
    # NMEA 0183 allows 82 characters; proprietary sentences run longer.
    max_nmea_bytes: 512
    read_chunk_bytes: 4096
    # GPS - UTC until the receiver reports it (RXM-RAWX leapS)
    leap_seconds: 18
    connect_timeout_s: 10.0     # tcp: sources

gps_parser:
  ros__parameters:
    # Sources: "serial:/dev/ttyACM0", "tcp:host:port", "ntrip" (the ntrip_client section), "file:path"
    remote_source: "serial:/dev/ttyACM0"
    remote_baud: 460800
    master_source: "ntrip"
    master_baud: 115200
    heading_source: ""
    heading_baud: 460800
    serial_timeout_s: 0.05

ntrip_client:
  ros__parameters:
    host: "rtk2go.com"
    port: 2101
    mountpoint: ""
    username: ""
    password: ""
    version: 2
    user_agent: "NTRIP insgps_ros/0.1"
    connect_timeout_s: 10.0
    read_timeout_s: 30.0
    backoff_initial_s: 1.0
    backoff_max_s: 60.0
    backoff_factor: 2.0
    max_attempts: 0             # 0: keep trying
    gga_interval_s: 0.0         # network (VRS) casters need the rover position: e.g. 10.0
    gga_position_deg_deg_m: []  # [lat deg, lon deg, ellipsoidal height m] to upload; []: none
    recv_bytes: 4096

receiver_sim:
  ros__parameters:
    # Simulated receivers for the demo and tests: UBX for the vehicle, RTCM 3 for the base.
    # Epoch interval and observable errors: config/gnss.yaml, gnss_simulation.
    realtime_factor: 1.0        # 1 = real-time pace; larger = faster than real time
    msm_type: 7                 # RTCM MSM4..MSM7 for the base observations
    station_id: 1
    ephemeris_interval_s: 30.0  # how often 1019 / SFRBX subframes are re-sent
    station_interval_s: 10.0    # how often 1005 is sent
    time_pulse: true            # TIM-TP once a second (the next PPS edge)
    nav_pvt: true
    relposned_baseline_m: 1.0   # moving-base heading output: antenna separation (0: none)
    relposned_sigma_deg: 0.3
    relposned_min_speed_mps: 0.5  # no heading source: course over ground above this speed
    output_latency_s: 0.05      # epoch to bytes leaving the receiver
    seed: 5
    tcp_host: "127.0.0.1"
    # insgps receiver-sim scenario: a static base and a vehicle on a straight line
    base_position_deg_deg_m: [35.1347, 136.9776, 105.0]
    vehicle_offset_enu_m: [300.0, 400.0, 15.0]
    vehicle_velocity_enu_mps: [8.0, -3.0, 0.2]
