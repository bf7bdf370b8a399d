"""insgps_ros: a low-cost integrated INS/GPS acquisition and navigation daemon on ROS 2 Jazzy.

Implements and extends G. Zhang, "A Low-Cost Integrated INS/GPS System", University of Calgary,
1995 (the thesis). Equation, table and figure numbers in docstrings refer to it.

Layers (one-way dependencies, ../shared/DESIGN.md):
    nav    pure numpy/scipy navigation core: no rclpy, no files, no sockets
    io     the outside world: receiver protocols, RINEX, serial, DAQ backends, CSV, bags
    nodes  thin rclpy nodes, the launcher

Frames (thesis Notation B):
    e   WGS-84 Earth-centred Earth-fixed (ECEF)
    l   local level: x East, y North, z Up (ENU)
    b   body: x to the right, y forward, z up. C_b^l = Rz(psi) Rx(theta) Ry(phi) (eq. 3.3):
        roll phi about body y, pitch theta about body x, yaw psi about z; heading = -psi
        (clockwise from North, 0..360 deg).
    ROS outputs use REP-103 body axes (x forward, y left, z up); the single conversion lives in
    insgps_ros.nav.frames.

Names carry frames: ``dcm_e_b`` rotates b-frame vectors into e (C_b^e), ``vel_e`` is velocity in e,
``f_b`` is specific force in b, ``omega_ib_b`` is the b-frame angular rate relative to inertial space
resolved in b.

Units: SI and radians inside; degrees only in config files, CSV files and printed reports.
Time: GPS time as integer nanoseconds since 1980-01-06T00:00:00 (``gps_ns``) inside the core.
"""

__version__ = "0.1.0"
