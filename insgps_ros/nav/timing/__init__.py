"""Clock discipline: the local clock against GPS time from 1PPS edges (thesis §2.2, §5.1).

The thesis synchronizes the MotionPak samples to GPS by "interrupting the computer time chip upon
receiving the GPS PPS signal"; the computer time tick then solves "the variable time offset between
the GPS time and the computer time" (§5.1), to about one millisecond. This package is that solution
as an estimator, live and with holdover:

- :mod:`.discipline` — a two-state Kalman filter of the local clock: offset (GPS minus local, ns) and
  drift (ns/s = ppb), from PPS edges whose GPS second is known; the covariance grows with the
  oscillator's noise between edges, so the reported sigma is honest in holdover too.
- :mod:`.timebase` — edges plus the receiver's time messages: pairs each edge with its GPS second
  (UBX TIM-TP announces the next edge; NMEA ZDA/RMC name the edge just before them), detects
  doubled and missed edges, gates outliers, tracks the status (free run / locked / holdover).
- :mod:`.sample_timer` — the GPS time of DAQ sample indices (start trigger on PPS, a GPS-locked
  sample clock, or a sample clock that is the disciplined local oscillator itself).

Names and units: ``local_ns`` is a reading of the local monotonic clock (integer ns); ``gps_ns`` is
GPS time as integer ns since 1980-01-06 (:mod:`insgps_ros.nav.gpstime`); the model is

    gps_ns = local_ns + offset_ns + drift_ppb * 1e-9 * (local_ns - reference_local_ns)

which is what ``insgps_msgs/ClockModel`` carries. Offsets are kept as an integer base plus a float
residual: a float64 of 1.4e18 ns would only resolve 256 ns.
"""

from insgps_ros.nav.timing.discipline import ClockDiscipline, ClockEstimate, DisciplineSettings
from insgps_ros.nav.timing.timebase import ClockStatus, Timebase, TimebaseSettings

__all__ = ["ClockDiscipline", "ClockEstimate", "ClockStatus", "DisciplineSettings", "Timebase",
           "TimebaseSettings"]
