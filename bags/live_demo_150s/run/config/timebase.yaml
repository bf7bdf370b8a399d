# Node timebase: GPS time from the 1PPS edge and the receiver's time message (DESIGN.md node graph;
# thesis §2.2, §5.1). ROS 2 params-file format, units in the key names; specs and loader:
# insgps_ros/params/timebase.py; the estimator and where its tuning comes from:
# insgps_ros/nav/timing/discipline.py. Shipped for real hardware: kernel PPS on /dev/pps0 labelled by
# the receiver's second port; `insgps run --simulate` overrides the sources with the simulated ones.
timebase:
  ros__parameters:
    pps_source: "kernel:/dev/pps0"     # simulated | kernel:/dev/ppsN | dcd:/dev/ttyXX
    pps_dcd_baud: 9600                  # dcd: the serial port's baud rate
    pps_dcd_invert: false               # dcd: pulse is DCD low (inverting RS-232 level shifter)
    pps_capture_clear: false            # kernel: the clear edge is the pulse
    time_source: "serial:/dev/ttyACM1"  # TIM-TP / ZDA / RMC: serial:PORT | tcp:HOST:PORT | file:PATH | pps_port
    time_source_baud: 115200
    # Clock discipline (two-state Kalman filter). Jitter: kernel PPS on a GPIO/serial interrupt is a
    # few us, a user-space DCD thread tens of us: 20 us covers both without over-trusting the kernel.
    pps_jitter_sigma_us: 20.0
    white_frequency_noise_ns2_per_s: 1.0     # PC crystal, sigma_y(1 s) ~ 1e-9 (discipline.py)
    frequency_random_walk_ppb2_per_s: 4.0    # temperature wander of an uncompensated crystal, 2 ppb/sqrt(s)
    initial_drift_sigma_ppm: 200.0           # any crystal oscillator is within 200 ppm
    gate_sigma: 5.0                          # an edge beyond 5 sigma is refused (interference, glitch)
    holdover_after_s: 1.5                    # no edge for 1.5 s: holdover (one missed edge tolerated)
    min_edge_interval_s: 0.5                 # an edge within 0.5 s of the last is a doubled edge
    label_window_s: 1.0                      # TIM-TP precedes its edge, ZDA/RMC follow theirs, within 1 s
    message_latency_sigma_ms: 100.0          # time messages before the first PPS edge (free run)
    max_prediction_sigma_ms: 50.0            # below: the clock itself names each edge's second
    edges_to_lock: 3                         # drift known after 2 edges; LOCKED from the 3rd
    max_consecutive_rejects: 5               # then re-acquire from the receiver's labels
    publish_rate_hz: 1.0                     # ClockModel without PPS (with PPS: at every edge)
    simulation_file: ""                      # set by insgps run --simulate
    # insgps run --record sets wait_for_recorder: the first messages wait until the recorder's
    # subscriptions are matched, so the bag has the run from its start (nodes/recorder_wait.py)
    wait_for_recorder: false
    recorder_wait_timeout_s: 30.0      # longest wait; then a warning naming the topics, and on
