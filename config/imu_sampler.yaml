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
