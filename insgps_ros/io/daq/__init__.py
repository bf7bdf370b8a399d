"""DAQ backends for the 640 Hz IMU sampler: one protocol, a simulated and an NI-DAQmx backend.

- :mod:`.backend` — :class:`~.backend.DaqBackend` (start, read blocks, close) and the
  :class:`~.backend.DaqBlock` it returns: raw samples with their index, how they were timed, and
  whether samples were lost before them (overrun), never silently.
- :mod:`.simulated` — the MotionPak model (:mod:`insgps_ros.nav.imu.motionpak`) driven along a
  simulated trajectory, sampled on the simulated local oscillator and paced by it.
- :mod:`.nidaq` — NI-DAQmx through the official ``nidaqmx`` package: continuous hardware-timed
  acquisition, differential inputs, ranges from config, start trigger or sample clock from PFI
  lines wired to the receiver's PPS / time pulse. Tested against nidaqmx's real Task / stream
  reader / C-library interpreter with only the driver library faked (tests/io/daq/fake_daqmx.py);
  not tried on hardware.
- :mod:`.tagger` — blocks -> GPS-time-tagged blocks (what ``RawImuBlock`` carries), with gap and
  overrun bookkeeping, on the timebase's clock model.
"""

from insgps_ros.io.daq.errors import DaqError

__all__ = ["DaqError"]
