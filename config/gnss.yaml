# Offline tool gnss (insgps gnss): stand-alone solutions (SPP, DGPS, DD-Doppler velocity), double
# differences, ephemeris selection of the GPS core. ROS 2 params-file format; units in the key
# names. Specs and loader: insgps_ros/params/gnss.py, which refuses a missing or out-of-range key
# naming this file, the key and the value. The simulator's magnitudes: config/gnss_sim.yaml.
#
# Thesis Table 4.1 (Schwarz et al. 1994a) gives the 1995 accuracy: point positioning 100 m
# horizontal / 150 m vertical (Selective Availability on), smoothed-pseudorange DGPS 1-3 m
# horizontal / 1-4 m vertical at 10 km. Today's receivers are far better; the sigmas below were
# set from the residuals of the real static pair (../shared/data/static_pair, benchmark
# static_pair: the a-posteriori variance factors are printed there).
gnss:
  ros__parameters:
    # constellations of SPP, DGPS and the filter's double differences (G GPS, E Galileo, C BeiDou,
    # R GLONASS; comma-separated), each with its signal (RINEX 3 code without the type letter): one receiver
    # clock per system in SPP, one reference satellite per system in the double differences
    # Galileo, BeiDou and GLONASS take a preference list: per system and epoch the first signal the
    # receiver (both receivers in the double differences) tracks on some satellite, never a mix
    # within a system. signal_* are SPP's, dd_signal_* those of DGPS and the filter's double
    # differences; GPS uses `signal` in both. BeiDou:
    # - SPP: B1I first. What Klobuchar leaves of the ionosphere grows as 1/f^2: 1.54 x on B3I
    #   (1268.52 MHz) against 1.03 x on B1I; on the static pair SPP with B3I first was 3.8 m 3-D
    #   against 3.4 m. Receivers without B1I (the walk's u-blox) fall back to B3I.
    # - DD: B3I first. The ionosphere cancels over short baselines, and B3I's code (10.23 Mchip/s
    #   against 2.046) has about a fifth of B1I's noise and long-delay multipath and no group delay
    #   to apply; on the static pair (Septentrio) the DD code residuals per satellite scatter
    #   0.06-0.3 m on B3I against 0.2-0.7 m on B1I (DGPS east 0.07 m against 0.19 m).
    systems: "G,E,C"
    signal: "1C"                          # GPS L1 C/A
    signal_galileo: "1C"                  # Galileo E1 (I/NAV ephemerides, BGD(E1,E5b)); also 1X, 1B
    signal_beidou: "2I,6I"                # BeiDou B1I (TGD1), else B3I (no group delay); also 2X
    signal_glonass: "1C"                  # GLONASS L1 C/A (FDMA: the carrier of each satellite's channel)
    dd_signal_galileo: "1C"
    dd_signal_beidou: "6I,2I"
    dd_signal_glonass: "1C"
    elevation_mask_deg: 10.0
    # undifferenced sigma(el)^2 = floor^2 + (elevation_term / sin el)^2, per receiver.
    # Double differences: receiver noise and multipath (a-posteriori variance factor ~1 on the
    # static pair). SPP: the same plus what the broadcast clock/orbit, Klobuchar and troposphere
    # models leave (larger, or the chi-square test would exclude good satellites).
    # DD: 0.1 m fits the DD residuals (a-posteriori variance factor 0.9 with GPS alone) but left
    # 9 % of the static pair's GPS north errors outside 2 sigma, and with GPS+Galileo+BeiDou 15 %
    # of the east errors: those carry a 0.13 m mean (in RTKLIB's solutions too: the reference
    # coordinates, or multipath common to the 1 m baseline). 0.15 m covers 95 %. Scaling both
    # terms changes the covariance, not the DGPS estimate.
    pseudorange_sigma_floor_m: 0.15
    pseudorange_sigma_elevation_m: 0.15
    spp_pseudorange_sigma_floor_m: 0.2
    spp_pseudorange_sigma_elevation_m: 0.2
    # SPP error budget beyond the receiver, per satellite, added in variance (RTKLIB's pntpos
    # builds the same; see nav/gnss/solutions.py spp_variances). These errors persist for minutes,
    # so they do not average out over epochs: leaving them out made the SPP sigmas of the static
    # pair 4-9 times smaller than its errors (issue 9).
    # broadcast orbit + clock: max(spp_broadcast_sigma_m, spp_ura_scale x URA). GPS signal-in-space
    # RMS error today about 0.6 m (Montenbruck et al. 2015); the URA (2.0-2.4 m nominal) is a bound
    # and counts only where it says worse.
    spp_broadcast_sigma_m: 0.6
    spp_broadcast_sigma_galileo_m: 0.3     # Galileo SISRE ~0.3 m (Montenbruck et al. 2015, since improved)
    spp_broadcast_sigma_beidou_m: 1.0      # BeiDou SISRE 0.5-1.5 m (BDS-2 GEO/IGSO worst)
    spp_broadcast_sigma_glonass_m: 1.5     # GLONASS SISRE ~1.5-2 m (Montenbruck et al. 2015)
    spp_ura_scale: 0.25
    # ionosphere: with the day's broadcast Klobuchar coefficients, fraction x the modelled slant
    # delay (Klobuchar removes about half); without them (config defaults) vertical sigma x the
    # obliquity factor (a few metres; RTKLIB uses 5 m without a model). Measured: on the static
    # pair (June 2024, near solar maximum) Klobuchar left 1.6 m RMS of 10.6 m mean slant delay
    # (15 %); IS-GPS-200's nominal is 50 %; 0.3 between the two.
    spp_ionosphere_residual_fraction: 0.3
    spp_ionosphere_vertical_sigma_without_broadcast_m: 4.0
    # the ionosphere error is one smooth field: correlation exp(-d / L) between the pierce points
    # of two satellites d apart on the 350 km shell (scales of the mid-latitude ionosphere:
    # ~1000-2000 km); 0 treats satellites as independent (more satellites, smaller sigma)
    spp_ionosphere_correlation_km: 1000.0
    # troposphere left by Saastamoinen: fraction x the modelled slant delay (~0.1 of 2.3 m zenith)
    spp_troposphere_residual_fraction: 0.1
    # C/N0 weighting (SPP): sigma^2 += cn0_sigma^2 x 10^((C0 - C/N0) / 10), the tracking noise of
    # the receiver type (nav/gnss/solutions.py pseudorange_noise_variances); 0 leaves the elevation
    # weights alone. receiver_type auto: u-blox for UBX logs and RINEX headers naming u-blox,
    # septentrio for headers naming SEPT, generic otherwise. Values: u-blox code noise ~0.5 m at
    # 45 dB-Hz (F9P, open sky); Septentrio ~0.25 m. generic 0: with nothing known of the receiver
    # the elevation model stands (the simulator's noise depends on elevation only).
    receiver_type: "auto"
    cn0_sigma_m_generic: 0.0
    cn0_reference_dbhz_generic: 45.0
    cn0_sigma_m_ublox: 0.5
    cn0_reference_dbhz_ublox: 45.0
    cn0_sigma_m_septentrio: 0.25
    cn0_reference_dbhz_septentrio: 45.0
    # robust estimation (SPP and DGPS; issue 13 item 3): "m_estimator" = MSAC start over minimal subsets,
    # Tukey biweight IRLS, then the chi-square FDE below on what is left; "fde" = the FDE alone.
    # Tukey c = 4.685 is 95 % efficiency under Gaussian errors; negative residuals (a reflection
    # is always a longer path) truncated at 3 c in the MSAC cost.
    robust_estimator: "m_estimator"
    robust_tukey_c: 4.685
    robust_subsets: 200
    robust_negative_truncation: 3.0
    robust_max_iterations: 20
    # Hatch carrier smoothing of every pseudorange with a continuous carrier (insgps gnss, SPP and
    # DGPS, both receivers; nav/gnss/smoothing.py): time constant (100 s, RTCA DO-229's), reset
    # after a gap, on loss of lock, lock-time reset, or code off the carrier prediction by more
    # than the divergence limit (an undetected slip, a clock jump seen by the code alone)
    carrier_smoothing: true
    hatch_window_s: 100.0
    hatch_max_gap_s: 5.0
    hatch_max_divergence_m: 15.0
    # DGPS and SPP velocity from the time-differenced carrier (over the neighbouring epochs with
    # Simpson's rule, nav/gnss/tdcp.py) where the carrier is continuous (at both receivers in
    # DGPS; in SPP the receiver's own, on at least 6 satellites) and the result agrees with the
    # epoch's own (DD) Doppler velocity (chi-square at false_alarm_probability); elsewhere the
    # (DD) Doppler. Carrier sigma per receiver a + b / sin el (noise + multipath, millimetres); a
    # carrier unseen for longer than carrier_max_gap_s counts as a new lock.
    tdcp_velocity: true
    phase_sigma_floor_m: 0.003
    phase_sigma_elevation_m: 0.003
    carrier_max_gap_s: 5.0
    # GNSS-only filter of `insgps process` without --imu (nav/gnss/kinematic.py): constant
    # velocity driven by white acceleration of these PSDs (a car: ~1 m/s^2 over a few seconds,
    # q = a^2 / tau ~ 0.5 m^2/s^3 horizontal; vertical motion much smaller), the receiver clock as
    # a TCXO (bias PSD c^2 h0 / 2 ~ 0.01 m^2/s, drift PSD c^2 2 pi^2 h-2 ~ 0.04 m^2/s^3 with
    # h0 = 2e-19, h-2 = 2e-20: the simulator's), the velocity sigma when the first epoch has no
    # Doppler, and a gap after which the filter starts again from an epoch solution
    kinematic_accel_psd_horizontal_m2ps3: 0.5
    kinematic_accel_psd_vertical_m2ps3: 0.05
    kinematic_clock_bias_psd_m2ps: 0.01
    kinematic_clock_drift_psd_m2ps3: 0.04
    kinematic_initial_velocity_sigma_mps: 10.0
    kinematic_max_gap_s: 10.0
    range_rate_sigma_floor_mps: 0.005
    range_rate_sigma_elevation_mps: 0.005
    max_iterations: 10
    convergence_m: 1.0e-4
    # chi-square global test of the weighted residuals (RAIM); probability of a false alarm
    false_alarm_probability: 1.0e-3
    max_exclusions: 2
    apply_ionosphere: true                # Klobuchar for SPP (DGPS differences it away)
    apply_troposphere: true               # Saastamoinen + mapping for SPP
    troposphere_mapping: "niell"          # niell | cosecant
    dd_apply_troposphere: true            # model the tropospheric difference master/remote (heights differ)
    # C/N0 weighting of the double differences: each receiver's single-difference variance gets the
    # SPP's C/N0 term of its receiver type (master: the type its file names) on top of the elevation
    # model above. Off: measured on the open-sky static pair (Septentrio, G+E+C, code only) it
    # worsened DGPS RMS E/N/U from 0.17/0.11/0.31 to 0.19/0.11/0.32 m and halved the variance factor
    # (the elevation floors were fitted to these residuals without it; refitted floors 0.1/0.1 did
    # not recover it); on reflections the robust estimator decides (benchmarks/run.py urban,
    # dgps_* rows show both)
    dd_cn0_weighting: false
    # standard atmosphere of the tropospheric model
    pressure_sea_level_hpa: 1013.25
    temperature_sea_level_degc: 15.0
    relative_humidity: 0.5
    lapse_rate_k_per_m: 0.0065
    # Klobuchar coefficients when the navigation file has none (IS-GPS-200 units:
    # s, s/sc, s/sc^2, s/sc^3; RTKLIB's default set of 2004-01-01)
    klobuchar_default_alpha: [1.118e-08, -7.451e-09, -5.961e-08, 1.192e-07]
    klobuchar_default_beta: [1.167e+05, -2.294e+05, -1.311e+05, 1.049e+06]
    # ephemeris selection
    use_unhealthy: false
    fit_margin_s: 0.0                     # accepted beyond half the fit interval
    realtime_ephemeris: false             # true: only data sets already broadcast at the epoch
    # double differences
    reference_min_elevation_deg: 15.0     # keep the reference satellite while above this
    reference_switch_margin_deg: 30.0     # ... unless another is higher by more than this
    # largest master/remote time-tag difference paired (s). Each receiver's geometry is computed
    # for its own reception time, so this may be up to half the master interval (a remote faster
    # than the master); what the age leaves is the atmosphere's change over it (mm/s).
    max_pair_dt_s: 0.5
