"""The outside world: receiver protocols, RINEX, serial, DAQ backends, CSV, bags.

Parsers read from any byte stream with ``read(n)``, never from a port directly.
"""

from insgps_ros.io.errors import DataError

__all__ = ["DataError"]
