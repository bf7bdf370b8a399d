# Simulated van tests of the integration filter (insgps_ros/nav/scenarios.py, benchmarks/bench_filter.py,
# benchmarks/bench_process.py).
# ROS 2 params-file format, one section per scenario; units in the key names. Read by
# insgps_ros/params/scenarios.py (every key required).
#
# GPS error budget. Table 4.1 (1995): smoothed-pseudorange DGPS 1-3 m horizontal, 1-4 m vertical at
# 10 km. The thesis's receivers (Ashtech Z-XII, C/A code) are modelled here by per-receiver code noise
# 0.25 m + 0.25 m / sin(el) and code multipath 0.6 m / sin(el) correlated over 60 s, which gives DD
# pseudorange errors of about 1 m and a DGPS position of about 1 m horizontal and 1.5-2 m vertical with
# 6-8 satellites (measured in the benchmark, "dgps_only"), the Table 4.1 / Table 6.2 level; Doppler
# noise 2 cm/s + 2 cm/s / sin(el) per receiver. Atmosphere: the gnss_simulation node of
# config/gnss.yaml (1.2 x Klobuchar, a humid true troposphere against the standard model) over a
# 3-4 km baseline. Dual-antenna heading (Table 7.1, Ashtech 3DF): 0.2 deg RMS, white, at 1 Hz.
# The IMU is the simulated MotionPak of config/imu_sim.yaml (volts, 640 Hz) compensated with the
# shipped config/mechanization.yaml; it was switched on power_on_before_start_min before the start
# (the thesis collected 30 min of static data first), so the residual errors are its run-to-run and
# Gauss-Markov biases (7 + 7 deg/h, 0.7 + 0.7 mg) and what the temperature fit leaves.
van1:
  ros__parameters:
    description: "van test #1: open sky, 6-8 satellites, one hour with turns, stops and hills (§6.4)"
    minutes: 60.0
    static_minutes: 5.0                 # at the start, as the thesis's static data
    start_week: 1590                    # 2010-07-01 (the nav file of ../shared/data/format_sample)
    start_tow_s: 414000.0               # 19:00 GPST
    lat_deg: 51.08
    lon_deg: -114.13
    height_m: 1100.0
    heading_deg: 45.0
    master_north_m: -2500.0             # master on a control point 3-4 km away
    master_east_m: 2000.0
    master_up_m: -25.0
    lever_arm_m: [0.3, 1.2, 1.4]        # GPS antenna from the IMU, body x right, y forward, z up
    elevation_mask_deg: 15.0            # remote tracking mask (6-8 satellites)
    code_sigma_floor_m: 0.25
    code_sigma_elevation_m: 0.25
    code_multipath_sigma_m: 0.6
    multipath_correlation_s: 60.0
    doppler_sigma_floor_mps: 0.02
    doppler_sigma_elevation_mps: 0.02
    building_mask_deg: []               # (azimuth from, to, minimum elevation) triples
    outages_s: []                       # (start, end) pairs from the first epoch
    nlos_rate_per_min: 0.0              # reflected-signal bursts per minute
    nlos_delay_m: [10.0, 40.0]          # extra delay of a reflected pseudorange, uniform
    nlos_duration_s: [2.0, 10.0]
    blunders_s_m: [900.0, 50.0]         # (time from start, size) pairs: one satellite's pseudorange
    heading_sigma_deg: 0.2
    imu_seed: 1995
    gnss_seed: 4
    power_on_before_start_min: 30.0

van2:
  ros__parameters:
    description: "van test #2: urban research park, 3-5 satellites, PDOP often above 3, outages, reflections (§6.7)"
    minutes: 60.0
    static_minutes: 5.0
    start_week: 1590
    start_tow_s: 421200.0               # 21:00 GPST
    lat_deg: 51.08
    lon_deg: -114.13
    height_m: 1100.0
    heading_deg: 45.0
    master_north_m: -1000.0             # master on the roof of the Engineering Building
    master_east_m: 800.0
    master_up_m: 20.0
    lever_arm_m: [0.3, 1.2, 1.4]
    elevation_mask_deg: 15.0
    code_sigma_floor_m: 0.25
    code_sigma_elevation_m: 0.25
    code_multipath_sigma_m: 1.0         # buildings: more multipath
    multipath_correlation_s: 60.0
    doppler_sigma_floor_mps: 0.03
    doppler_sigma_elevation_mps: 0.03
    # buildings and trees: sectors where only high satellites are seen (4-5 left, sometimes 3)
    building_mask_deg: [30.0, 100.0, 40.0, 140.0, 250.0, 30.0, 250.0, 330.0, 35.0]
    outages_s: [700.0, 712.0, 1500.0, 1530.0, 2400.0, 2460.0, 3000.0, 3010.0]
    nlos_rate_per_min: 2.0
    nlos_delay_m: [10.0, 50.0]
    nlos_duration_s: [2.0, 15.0]
    blunders_s_m: [900.0, 50.0, 2000.0, 50.0]
    heading_sigma_deg: 0.2
    imu_seed: 1996
    gnss_seed: 5
    power_on_before_start_min: 30.0
