"""PPS sources and receiver time messages for the timebase (DESIGN.md: io layer).

- :mod:`.clocks` — the local clock (``CLOCK_MONOTONIC``) and, for simulation, a shared simulated
  world time and oscillator that every process computes alike.
- :mod:`.pps` — one :class:`~.pps.PpsSource` protocol and :func:`~.pps.open_pps_source` for the
  specs ``simulated``, ``kernel:/dev/ppsN`` (the Linux PPS API, :mod:`.linux_pps`) and
  ``dcd:/dev/ttyXX`` (the DCD line of a serial port via pyserial, :mod:`.dcd`).
- :mod:`.time_messages` — UBX TIM-TP and NMEA ZDA/RMC from a receiver byte stream, as edge labels.

Every edge is a reading of the local monotonic clock (ns); :mod:`insgps_ros.nav.timing` turns edges
and labels into the clock model.
"""

from insgps_ros.io.timing.errors import TimingError

__all__ = ["TimingError"]
