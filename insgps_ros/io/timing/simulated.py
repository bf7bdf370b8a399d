"""Simulated PPS: the edges of the simulated oscillator, delivered when the simulated world reaches them."""

from __future__ import annotations

import threading

from insgps_ros.io.timing.clocks import SimulatedLocalClock, SimWorld
from insgps_ros.io.timing.pps import PpsEdge
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.oscillator import PpsFaults, pps_edges


class SimulatedPps:
    """Edges at whole GPS seconds, stamped on the simulated local clock with jitter (and faults)."""

    def __init__(self, world: SimWorld, faults: PpsFaults | None = None,
                 clock: SimulatedLocalClock | None = None) -> None:
        self.name = "simulated"
        self.lost = 0
        self.world = world
        self.faults = faults or PpsFaults()
        self.clock = clock or SimulatedLocalClock(world)
        self._stop = threading.Event()
        self._pending: list[tuple[int, int]] = []
        self._next_second = world.true_gps_ns() // NS_PER_S + 1
        self._sequence = 0

    def wait_edge(self, timeout_s: float) -> PpsEdge | None:
        deadline_gps = self.world.true_gps_ns() + round(timeout_s * NS_PER_S * self.world.realtime_factor)
        while not self._pending:
            second = self._next_second
            self._next_second += 1
            since = (second * NS_PER_S - self.world.epoch_gps_ns) / NS_PER_S
            with self.clock.lock:
                self._pending = pps_edges(self.clock.oscillator, since, since, self.faults)
        true_gps, local = self._pending[0]
        if true_gps > deadline_gps:
            self.world.sleep_until(deadline_gps, self._stop)
            return None
        if not self.world.sleep_until(true_gps, self._stop):
            return None
        self._pending.pop(0)
        self._sequence += 1
        return PpsEdge(local, self._sequence, self.name)

    def close(self) -> None:
        self._stop.set()
