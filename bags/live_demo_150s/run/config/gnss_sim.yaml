# Offline tool gnss_sim: the GPS observable simulator (insgps_ros/nav/gnss/simulate.py) behind
# insgps receiver-sim, the demo and the tests. ROS 2 params-file format, units in the key names;
# specs and loader: insgps_ros/params/gnss_sim.py.
gnss_sim:
  ros__parameters:
    seed: 4
    interval_s: 1.0
    elevation_mask_deg: 5.0
    remote_clock_initial_bias_s: 2.0e-4
    remote_clock_initial_drift_sps: 1.0e-7
    remote_clock_bias_psd_s2ps: 1.0e-19        # TCXO, h0 = 2e-19
    remote_clock_drift_psd_s2ps3: 4.0e-19      # TCXO, 2 pi^2 h-2 with h-2 = 2e-20
    remote_clock_ms_steering: true
    master_clock_initial_bias_s: -3.0e-4
    master_clock_initial_drift_sps: -5.0e-8
    master_clock_bias_psd_s2ps: 1.0e-19
    master_clock_drift_psd_s2ps3: 4.0e-19
    master_clock_ms_steering: false
    master_tag_offset_s: 0.002                 # master time tags 2 ms after the remote's
    iono_scale: 1.2                            # truth = 1.2 x broadcast Klobuchar
    # the true atmosphere (the solvers assume the gnss node's)
    true_pressure_sea_level_hpa: 1008.0
    true_temperature_sea_level_degc: 25.0
    true_relative_humidity: 0.8
    true_lapse_rate_k_per_m: 0.0065
    # code noise + multipath together about the "gnss" node's DD pseudorange sigma, so that
    # simulated runs look like the real static pair (DD residual RMS ~0.3 m)
    code_sigma_floor_m: 0.07
    code_sigma_elevation_m: 0.07
    phase_sigma_floor_m: 0.002
    phase_sigma_elevation_m: 0.002
    doppler_sigma_floor_mps: 0.005
    doppler_sigma_elevation_mps: 0.005
    code_multipath_sigma_m: 0.1                # at the zenith, scaled by 1 / sin el
    phase_multipath_sigma_m: 0.003
    multipath_correlation_s: 30.0
    cn0_zenith_dbhz: 48.0
    cn0_horizon_dbhz: 35.0
    # urban runs (remote only): building mask as triples (azimuth from, azimuth to, minimum
    # elevation), degrees, azimuth clockwise from North, sector may wrap through North;
    # outages as pairs (start, end) in seconds from the first epoch. Empty lists: open sky.
    building_mask_deg: []
    remote_outages_s: []
    # Faults of the simulated receivers of `insgps run --simulate` (nav/gnss/faults.py; the live
    # fault tests, tests/faults/test_graph_gnss_faults.py). Seconds from the first epoch; satellites
    # by rank at that time (1 = the strongest the remote receives: the highest, the DD reference).
    master_outages_s: []                # the base stream lost: (start, end) pairs
    satellite_limit_s_s_n: []           # the remote tracks only its n strongest: (start, end, n)
    pseudorange_blunders_s_rank_m: []   # a remote pseudorange blunder: (time, rank, metres)
    satellite_sets_s_rank: []           # gone from both receivers from then on: (time, rank)
    bad_clocks_s_rank_m: []             # broadcast clock off, flagged healthy: (time, rank, metres)
    # reflections (urban canyons, remote only; nav/gnss/simulate.py): share of the time a satellite
    # is received by a reflection alone, at the zenith and at the horizon (linear in cos el), the
    # mean episode length, the extra path (always positive) and the C/N0 loss (a few dB: the C/N0
    # stays plausible). 0, 0: open sky. An urban run (benchmarks/bench_urban.py) uses 0.1 / 0.6,
    # i.e. 20-40 % of the satellites reflected.
    nlos_probability_zenith: 0.0
    nlos_probability_horizon: 0.0
    nlos_mean_duration_s: 30.0
    nlos_delay_m: [10.0, 60.0]
    nlos_cn0_loss_dbhz: [0.0, 6.0]
