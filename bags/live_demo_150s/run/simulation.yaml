simulation:
  ros__parameters:
    nav_file: ''
    start_tow_s: -1.0
    drive_minutes: 10.0
    vehicle_start_offset_enu_m:
    - 300.0
    - 400.0
    - 0.0
    vehicle_heading_deg: 45.0
    realtime_factor: 1.0
    oscillator_frequency_error_ppm: 100.0
    oscillator_frequency_random_walk_ppb_per_rts: 2.0
    oscillator_white_frequency_noise_ns_per_rts: 1.0
    pps_jitter_sigma_us: 20.0
    oscillator_seed: 11
    pps_outages_s:
    - 120.0
    - 60.0
    pps_doubled_every_s: 0
    imu_power_on_before_start_s: 1800.0
    epoch_gps_ns: 1403258400000000000
    start_monotonic_ns: 24648456213507
    config_dir: build/live_demo/config
