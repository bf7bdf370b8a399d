# Offline file simulation: the simulated world of `insgps run --simulate` (the README's demo).
# ROS 2 params-file format, units in the key names; specs and loader: insgps_ros/params/simulation.py.
# The receivers' output (latency, messages, base position) is config/receiver_sim.yaml, their
# observable errors config/gnss_sim.yaml, the MotionPak config/imu_sim.yaml; the antenna lever arm
# is the ekf's (config/ekf.yaml), so the simulated truth and the filter agree on it.
simulation:
  ros__parameters:
    nav_file: ""                       # "": ../shared/data/static_pair/base.nav (real broadcast orbits)
    start_tow_s: -1.0                  # -1: the nav file's median toe (every satellite valid)
    drive_minutes: 10.0                # the van cycle (stops, turns, hills), 10 minutes per cycle
    vehicle_start_offset_enu_m: [300.0, 400.0, 0.0]   # from the base of receiver_sim.yaml
    vehicle_heading_deg: 45.0
    realtime_factor: 1.0
    # The local clock: a poor crystal (issue 11: 100 ppm) with temperature wander and white FM
    oscillator_frequency_error_ppm: 100.0
    oscillator_frequency_random_walk_ppb_per_rts: 2.0
    oscillator_white_frequency_noise_ns_per_rts: 1.0
    pps_jitter_sigma_us: 20.0          # the timebase's pps_jitter_sigma_us is tuned to this
    oscillator_seed: 11
    pps_outages_s: [120.0, 60.0]       # (start, duration) pairs: 60 s of holdover two minutes in
    pps_doubled_every_s: 0
    imu_power_on_before_start_s: 1800.0   # the thesis warmed the MotionPak up 30 min first
    report_settle_s: 30.0              # s; the error table after the run skips this first span of the
                                       # real-time outputs (initialization, alignment); < the drive
    epoch_gps_ns: 0                    # set by insgps run in the run folder's copy
    start_monotonic_ns: 0              # set by insgps run in the run folder's copy
    config_dir: ""                     # set by insgps run in the run folder's copy
