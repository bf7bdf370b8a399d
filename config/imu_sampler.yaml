# Node imu_sampler: MotionPak channels through the DAQ (DESIGN.md node graph). ROS 2 params-file
# format, units in the key names; specs and loader: insgps_ros/params/imu_sampler.py.
# Thesis = G. Zhang 1995; "assumed" = the thesis gives no number. Channel order: gyro x y z,
# accel x y z, temperature. The channel calibration belongs to one physical unit (DESIGN.md).
imu_sampler:
  ros__parameters:
    # volts -> units: units = (V - offset_V) / scale
    gyro_scale_V_per_dps: [0.05, 0.05, 0.05]      # assumed: ±2.5 V over the ±50 deg/s range (Table 2.1)
    gyro_offset_V: [0.0, 0.0, 0.0]                # nominal null (the bias is in the error model)
    accel_scale_V_per_g: [1.25, 1.25, 1.25]       # assumed: ±2.5 V over the ±2 g range (Table 2.1)
    accel_offset_V: [0.0, 0.0, 0.0]
    g_mps2: 9.80665                               # the "g" of accel_scale_V_per_g (standard gravity)
    temp_scale_V_per_C: 0.01                      # assumed: 1 uA/K sensor current into 10 kOhm (§2.2:
                                                  # "the current output ... is converted into voltage")
    temp_offset_V: 2.7315                         # volts at 0 °C for that sensor (273.15 K)
    # AT-MIO-16X analogue input (Table 2.3): bipolar ±10 V, 16 bit, gains 1..100 per channel.
    daq_range_V: 10.0
    daq_bits: 16
    daq_gains: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 1.0]  # assumed: largest gain keeping ±2.5 V unclipped (±5 V)
    # The sampler (insgps_ros/io/daq). Shipped for an NI board; `insgps run --simulate` switches to
    # the simulated backend.
    backend: "nidaqmx"                 # simulated | nidaqmx
    sample_rate_hz: 640.0              # §2.2 (must match mechanization.yaml sample_rate_hz)
    block_samples: 10                  # one 64 Hz output per block: 15.6 ms of data, latency below 20 ms
    buffer_s: 10.0                     # DAQ buffer; a reader stalled longer loses samples (flagged)
    timing_mode: "pps_start_trigger"   # local_clock (simulated) | pps_start_trigger | gps_sample_clock | software_start
    read_latency_ms: 2.0               # a block is read about 2 ms after its last sample (poll + USB/PCI)
    read_latency_sigma_ms: 2.0
    rate_error_sigma_ppm: 50.0         # DAQ timebase accuracy (M-series: 50 ppm)
    trigger_latency_sigma_ns: 100.0    # PFI digital edge start trigger
    uniform_tolerance_ns: 1000.0       # per-sample times when the samples are more than 1 us off the grid
    max_pending_blocks: 640            # 10 s at 10 samples per block held until the timebase locks to PPS
    nidaq_device: "Dev1"
    nidaq_channels: "ai0,ai1,ai2,ai3,ai4,ai5,ai6"
    nidaq_terminal_config: "DIFF"      # the MotionPak outputs are referred to its own ground (§2.2)
    nidaq_min_V: [-5.0, -5.0, -5.0, -5.0, -5.0, -5.0, -10.0]   # ±10 V / the gains above
    nidaq_max_V: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 10.0]
    nidaq_start_trigger_source: "/Dev1/PFI0"   # the receiver's 1PPS
    nidaq_sample_clock_source: ""               # gps_sample_clock: e.g. /Dev1/PFI1 (time pulse at 640 Hz)
    nidaq_poll_interval_s: 0.002
    simulation_file: ""                # set by insgps run --simulate
    realtime_priority: 20              # SCHED_FIFO priority of the process (0: normal class; params/realtime.py)
    realtime_max_burst_s: 10.0              # runaway guard (RLIMIT_RTTIME) for the realtime threads, s
    # insgps run --record sets wait_for_recorder: the first messages wait until the recorder's
    # subscriptions are matched, so the bag has the run from its start (nodes/recorder_wait.py)
    wait_for_recorder: false
    recorder_wait_timeout_s: 30.0      # longest wait; then a warning naming the topics, and on
