# Integration filter (insgps_ros/nav/filter/, thesis §5.2-5.3, chapters 6-7). ROS 2 params-file format;
# units in the key names. Read by insgps_ros/params/ekf.py (every key required; a missing or
# out-of-range key is refused naming this file, the key and the value).
# Where the defaults come from: insgps_ros/nav/filter/config.py.
ekf:
  ros__parameters:
    # process noise: white noise of the 64 Hz rates (config/imu_sim.yaml, from the §2.3 static scatter)
    gyro_noise_dps_per_rthz: 0.0075
    accel_noise_ug_per_rthz: 60.0
    # residual sensor errors after compensation (§3.2.3: 10 deg/h, 1 mg) as first-order Gauss-Markov
    gyro_drift_sigma_dph: 10.0
    # Correlation time, s. The residual drift is a run-to-run constant plus the bias instability, whose
    # short-term change Table 2.2 bounds (< 0.005 deg/s over 100 s); the MotionPak's bias instability
    # (7 deg/h, correlation ~300 s, config/imu_sim.yaml) sets how fast the drift moves. One first-order
    # Gauss-Markov state with the full 10 deg/h sigma has the same driving noise q = 2 sigma^2 / tau
    # when tau = 300 s * (10 / 7)^2 = 612 s -> 600 s (drift change over 100 s: 5.5 deg/h). 1800 s made
    # the filter believe the drift 3x steadier than it is (van #2 NEES 83 % inside the 95 % band).
    gyro_drift_time_constant_s: 600.0
    accel_bias_sigma_mg: 2.0                 # the shipped calibration leaves 1.2-2.3 mg (bench_filter tilt_floor)
    accel_bias_time_constant_s: 1800.0
    # Gyro scale factor left after calibration: the calibration's scale factors hold at one temperature;
    # Table 2.2's temperature coefficient < 0.03 %/°C read as 2 sigma, over the ~15 °C warm-up (fig. 2.6):
    # 0.2 %. Not a state: attitude process noise proportional to the rotation rate, sigma^2 * theta_c * |omega|
    # per body axis, i.e. over a turn of theta_c (a street corner) the variance of a constant scale error
    # (nav/filter/config.py). Without it the smoother carried the heading across turns too confidently.
    gyro_scale_factor_sigma_percent: 0.2
    gyro_scale_factor_correlation_deg: 90.0
    # receiver clock (single-receiver mode), TCXO: white frequency h0 and random-walk frequency h-2
    clock_h0_s: 2.0e-19
    clock_h_minus2_per_s: 2.0e-20
    # initial uncertainty
    initial_position_sigma_m: 3.0
    initial_velocity_sigma_mps: 0.3
    initial_tilt_sigma_deg: 1.0
    initial_heading_sigma_deg: 30.0          # heading not known yet (the GSF aligns it)
    heading_from_track_sigma_deg: 5.0        # heading from the GPS track (sideslip, crab)
    moving_tilt_sigma_deg: 2.0               # levelling while moving (acceleration / g)
    levelling_max_s: 60.0                    # eq. 3.6 over at most this much of the first static period
    initial_clock_sigma_m: 1.0e+5
    initial_clock_drift_sigma_mps: 100.0
    # measurements
    lever_arm_m: [0.0, 0.0, 0.0]             # GPS antenna from the IMU, body x right, y forward, z up
    dd_pseudorange_sigma_scale: 6.0          # times the DD covariance sigmas of config/gnss.yaml (correlated multipath)
    dd_range_rate_sigma_scale: 1.0
    pseudorange_sigma_m: 3.0                 # undifferenced: broadcast orbit/clock/atmosphere left
    range_rate_sigma_mps: 0.05
    heading_sigma_floor_deg: 0.05            # dual antenna
    heading_merge_s: 0.02                    # a heading this close to a GPS epoch is applied at it (rate-corrected)
    position_sigma_floor_m: 0.02             # loosely coupled receiver fixes
    velocity_sigma_floor_mps: 0.01
    # eq. 5.20 innovation gate per measurement type, sigmas
    gate_dd_pseudorange_sigma: 3.0
    gate_dd_range_rate_sigma: 3.0
    gate_pseudorange_sigma: 3.0
    gate_range_rate_sigma: 3.0
    gate_heading_sigma: 3.0
    gate_position_sigma: 3.0
    gate_velocity_sigma: 3.0
    gate_max_rejected_satellites: 2          # more bad satellites than this in one epoch: the state is suspect
    max_propagation_interval_s: 1.0          # covariance stored at least this often (smoother)
    rejected_epochs_before_reset: 5          # all rows rejected this often in a row: reset from GNSS
    # moving-base heading alignment: Gaussian-sum bank of heading hypotheses (yaw_gsf.py)
    gsf_enabled: true
    gsf_models: 8
    gsf_converged_sigma_deg: 3.0
    gsf_reset_margin_sigma: 3.0
    gsf_min_reset_difference_deg: 10.0
    gsf_velocity_sigma_floor_mps: 0.1
    gsf_tilt_sigma_deg: 0.5
    gsf_min_speed_mps: 2.0
    # post-mission
    second_pass: true                        # re-run from the start once the heading is aligned ...
    splice_min_s: 60.0                       # ... and join the first pass where both agree: no earlier than
    splice_epochs: 10                        # this after the alignment, for this many epochs in a row,
    splice_max_mahalanobis: 0.5              # within this 9-state Mahalanobis distance
    second_pass_cache_s: 600.0               # the first pass keeps the prepared GNSS epochs this long after its
                                             # alignment for the second pass (one that has not joined by then
                                             # prepares the later ones again); memory ~0.45 MB per minute kept
    smoother: true                           # Rauch-Tung-Striebel over the whole run
    # Initial alignment (§3.4, insgps_ros/nav/alignment.py)
    static_window_s: 1.0              # window of the static detector, s
    static_gyro_std_dps: 0.2          # static if every gyro axis std in the window is below, deg/s
                                      # (64 Hz MotionPak noise after the low-pass: ~0.04 deg/s)
    static_accel_std_mps2: 0.02       # static if every accel axis std is below, m/s^2 (noise ~0.3 mg)
    static_min_duration_s: 10.0       # shortest static period used for levelling, s
    static_max_gps_speed_mps: 0.2     # when GPS velocity is known: static only below this, m/s
    heading_min_speed_mps: 2.0        # eq. 3.6 heading from GPS velocity only above this speed, m/s
    gps_velocity_sigma_mps: 0.1       # GPS velocity sigma per horizontal axis, m/s (heading sigma = this / speed)
    # The ekf node (live): the forward filter of `insgps process` fed as data arrive
    # (initialization: the post-mission rule above, levelling_max_s and static_*, decided as the rows arrive)
    live_max_master_wait_s: 2.0       # base-data latency allowed before an epoch goes single-receiver, s
    live_hold_s: 0.2                  # an epoch's messages arrive together: process it 0.2 s after, s
    live_history_s: 120.0             # 64 Hz rows kept for (re-)initialization, s
    live_block_wait_max_s: 0.1        # raw blocks taken in when a step is due or a GNSS message comes, at the latest after this, s
    live_reinit_wait_s: 5.0           # a restarted ekf takes the running INS's state if one arrives in this after its first raw block (an aligning INS ends the wait), s
    live_config_dir: ""               # gnss.yaml, mechanization.yaml, imu_sampler.yaml from here ('': shipped)
    fix_frame_id: "base_link"         # NavSatFix of the IMU point
    # SCHED_FIFO below imu_sampler's and mechanization's 20 (insgps_ros/params/realtime.py): in the normal
    # class a loaded machine (load 7-20 on 2 cores) let the ekf lag 50 s, past the mechanization's history_s
    realtime_priority: 10
    realtime_max_burst_s: 30.0        # runaway guard (RLIMIT_RTTIME); the initialization's catch-up batch is one burst, s
