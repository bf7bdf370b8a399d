"""Live operation over the filter's step-wise API: what the mechanization and ekf nodes run.

Pure (no rclpy): the nodes only move messages in and out.

- :mod:`.resample` — raw samples with their own GPS times (a DAQ clock 100 ppm off samples at
  640.064 Hz) onto the exact 640 Hz GPS grid the compensation expects.
- :mod:`.realtime` — the real-time INS of the mechanization node: compensation, e-frame strapdown
  and covariance propagation on :class:`~insgps_ros.nav.filter.engine.InsEngine`, a history of
  rows, and the late corrections of the filter applied at their epoch with re-integration
  (DESIGN.md, "Feedback across processes").
- :mod:`.filter` — the ekf node's filter: :class:`~insgps_ros.nav.filter.process.ForwardPass`
  (the forward filter of ``insgps process``) fed as data arrive, lagging the IMU stream by the
  GNSS latency, producing one correction per epoch.
"""
