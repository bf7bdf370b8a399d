"""Navigation core: pure numpy/scipy, importable without rclpy, files or sockets.

Conventions are those of the package docstring (:mod:`insgps_ros`): frames e (ECEF), l (ENU),
b (thesis body: x right, y forward, z up); SI units and radians; GPS time in integer ns.
"""

from insgps_ros.nav.errors import NavError

__all__ = ["NavError"]
