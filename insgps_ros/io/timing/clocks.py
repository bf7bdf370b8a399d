"""Local clocks: the host's monotonic clock, and the simulated world shared by the simulated processes.

The real local clock is ``CLOCK_MONOTONIC`` (never stepped; NTP may slew it, which the discipline
sees as drift). In simulation every process (timebase, imu_sampler, the simulated receivers) derives
the same two times from the host's monotonic clock and shared parameters:

    true GPS time  T = epoch_gps_ns + (monotonic - start_monotonic_ns) * realtime_factor
    local reading  L = oscillator(T)    (:class:`~insgps_ros.nav.timing.oscillator.SimulatedOscillator`)

so the simulated DAQ's samples, the simulated PPS edges and the simulated receivers' messages are
consistent with one truth, whatever process computes them (CLOCK_MONOTONIC is system-wide).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from insgps_ros.io.timing.errors import TimingError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.oscillator import OscillatorSettings, SimulatedOscillator


class LocalClock(Protocol):
    def now_ns(self) -> int: ...


class MonotonicClock:
    """The host's CLOCK_MONOTONIC in ns."""

    def now_ns(self) -> int:
        return time.monotonic_ns()


def monotonic_from_realtime_ns(realtime_ns: int) -> int:
    """A CLOCK_REALTIME reading (kernel PPS timestamps) as CLOCK_MONOTONIC, via the clocks' current
    difference (read back to back: a few hundred ns of uncertainty)."""
    before = time.monotonic_ns()
    real = time.clock_gettime_ns(time.CLOCK_REALTIME)
    after = time.monotonic_ns()
    return int(realtime_ns) - real + (before + after) // 2


@dataclass(frozen=True)
class SimWorld:
    """The shared simulated time base (the same parameters in every simulated process)."""

    epoch_gps_ns: int
    start_monotonic_ns: int
    realtime_factor: float = 1.0
    oscillator: OscillatorSettings = field(default_factory=OscillatorSettings)

    def __post_init__(self) -> None:
        if not self.realtime_factor > 0:
            raise TimingError(f"simulation: realtime_factor {self.realtime_factor} must be > 0")

    def true_gps_ns(self, monotonic_ns: int | None = None) -> int:
        mono = time.monotonic_ns() if monotonic_ns is None else monotonic_ns
        return self.epoch_gps_ns + round((mono - self.start_monotonic_ns) * self.realtime_factor)

    def monotonic_at(self, true_gps_ns: int) -> int:
        return self.start_monotonic_ns + round((true_gps_ns - self.epoch_gps_ns) / self.realtime_factor)

    def sleep_until(self, true_gps_ns: int, stop: threading.Event | None = None) -> bool:
        """Wait until the simulated time reaches ``true_gps_ns``; False when ``stop`` was set."""
        delay = (self.monotonic_at(true_gps_ns) - time.monotonic_ns()) / NS_PER_S
        if delay <= 0:
            return not (stop is not None and stop.is_set())
        if stop is None:
            time.sleep(delay)
            return True
        return not stop.wait(delay)

    def make_oscillator(self) -> SimulatedOscillator:
        # The local clock reads like a monotonic clock started with the simulation.
        return SimulatedOscillator(self.oscillator, self.epoch_gps_ns, self.start_monotonic_ns)


class SimulatedLocalClock:
    """The simulated oscillator's reading now (what the simulated hardware timestamps with)."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.oscillator = world.make_oscillator()
        self.lock = threading.Lock()

    def now_ns(self) -> int:
        return self.local_at(self.world.true_gps_ns())

    def local_at(self, true_gps_ns: int) -> int:
        with self.lock:                           # the oscillator extends its tables lazily
            return int(self.oscillator.local_ns(true_gps_ns)[()])

    def true_at(self, local_ns: int) -> int:
        with self.lock:
            return int(self.oscillator.gps_ns(local_ns)[()])

    def true_at_array(self, local_ns: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        with self.lock:
            return self.oscillator.gps_ns(local_ns)
