# Node gps_parser: receiver byte streams of the remote (vehicle), master (base) and heading
# receivers (DESIGN.md node graph). ROS 2 params-file format, units in the key names; specs and
# loader: insgps_ros/params/gps_parser.py. Framing limits are protocol facts, not parameters
# (insgps_ros/io/receivers/stream.py); GPS - UTC comes from the receiver or the leap-second
# table of insgps_ros/nav/gpstime.py.
gps_parser:
  ros__parameters:
    # Sources: "serial:/dev/ttyACM0", "tcp:host:port", "ntrip" (the ntrip_* keys), "file:path"
    remote_source: "serial:/dev/ttyACM0"
    remote_baud: 460800
    master_source: "ntrip"
    master_baud: 115200
    heading_source: ""          # moving-base heading receiver; "": none
    heading_baud: 460800
    serial_timeout_s: 0.05      # serial read timeout: the latency added to a frame
    read_chunk_bytes: 4096      # bytes asked from a source per read
    connect_timeout_s: 10.0     # tcp: sources
    reconnect_delay_s: 1.0      # the node reopens a source that failed (unplugged, caster down) after this
    # NTRIP client (master_source "ntrip")
    ntrip_host: "rtk2go.com"
    ntrip_port: 2101
    ntrip_mountpoint: ""
    ntrip_username: ""          # "": no authorisation header
    ntrip_password: ""
    ntrip_version: 2            # NTRIP revision 1 or 2
    ntrip_user_agent: "NTRIP insgps_ros/0.1"
    ntrip_connect_timeout_s: 10.0
    ntrip_read_timeout_s: 30.0  # reconnect when no data arrives for this long
    ntrip_backoff_initial_s: 1.0
    ntrip_backoff_max_s: 60.0
    ntrip_backoff_factor: 2.0
    ntrip_max_attempts: 0       # failed attempts in a row before giving up; 0: keep trying
    ntrip_gga_interval_s: 0.0   # network (VRS) casters need the rover position: e.g. 10.0; 0: never
    ntrip_gga_fixed_position: false   # true: upload the position below; false: the rover's own fixes
    ntrip_gga_position_deg_deg_m: [0.0, 0.0, 0.0]  # [lat deg, lon deg, ellipsoidal height m]
    ntrip_recv_bytes: 4096      # socket read size
    # insgps run --record sets wait_for_recorder: the first messages wait until the recorder's
    # subscriptions are matched, so the bag has the run from its start (nodes/recorder_wait.py)
    wait_for_recorder: false
    recorder_wait_timeout_s: 30.0      # longest wait; then a warning naming the topics, and on
