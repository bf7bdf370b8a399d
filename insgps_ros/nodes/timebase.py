"""Node ``timebase``: disciplines the local clock to GPS time (thesis §2.2, §5.1; issue 11 item 3).

Threads: one waits for PPS edges (:mod:`insgps_ros.io.timing.pps`), one reads the receiver's time
messages (:mod:`insgps_ros.io.timing.time_messages`); both feed one
:class:`~insgps_ros.nav.timing.Timebase` under a lock. Publishes, per accepted edge, the clock
model (``insgps_msgs/ClockModel``, the full two-state model at the edge) and a
``sensor_msgs/TimeReference`` (header.stamp: the host's system clock at the edge; time_ref: the
edge's GPS time as UTC); without PPS (free run, holdover) the model re-referenced to now, its sigma
grown, at ``publish_rate_hz``. Diagnostics: status, sigma, edges accepted / missed / doubled /
gated, label mismatches.

Local clock: CLOCK_MONOTONIC; with ``pps_source: simulated`` the simulated oscillator of the run's
simulation.yaml (the imu_sampler's simulated DAQ reads the same one).

With ``wait_for_recorder`` (``insgps run --record``) no edge is taken and nothing published until
the recorder's subscriptions to both topics are matched (:mod:`.recorder_wait`).
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

from insgps_ros.io.errors import DataError
from insgps_ros.io.receivers.sources import open_source
from insgps_ros.io.timing.clocks import LocalClock, MonotonicClock, SimulatedLocalClock
from insgps_ros.io.timing.pps import PpsSource, open_pps_source
from insgps_ros.io.timing.time_messages import TimeMessageReader
from insgps_ros.nav.timing import ClockStatus, Timebase
from insgps_ros.nodes import convert, qos, topics
from insgps_ros.nodes.recorder_wait import RecorderWait
from insgps_ros.nodes.skeleton import Diagnostics, NodeContext, publish, run_node
from insgps_ros.params import timebase as spec

NAME = "timebase"


class TimebaseApp:
    def __init__(self, ctx: NodeContext) -> None:
        from insgps_msgs.msg import ClockModel
        from sensor_msgs.msg import TimeReference

        self.ctx = ctx
        s = spec.build(ctx.params)
        self.settings = s
        self.clock: LocalClock = MonotonicClock()
        world = None
        faults = None
        if s.pps_source == "simulated":
            from pathlib import Path

            from insgps_ros.params.simulation import load_simulation

            sim = load_simulation(Path(s.simulation_file))
            world = sim.world()
            faults = sim.pps_faults
            self.clock = SimulatedLocalClock(world)
        self.timebase = Timebase(s.timebase)
        self.lock = threading.Lock()
        self.stop = threading.Event()
        sim_clock = self.clock if isinstance(self.clock, SimulatedLocalClock) else None
        self.pps: PpsSource = open_pps_source(
            s.pps_source,
            world=world,
            clock=sim_clock,
            faults=faults,
            dcd_baud=s.pps_dcd_baud,
            dcd_invert=s.pps_dcd_invert,
            capture_clear=s.pps_capture_clear,
        )
        self.source: Any = None  # a ByteSource, or the DCD port itself
        self.own_source = True
        if s.time_source == "pps_port":
            self.source = self.pps  # DcdPps.read: the same serial port's data
            self.own_source = False
        elif s.time_source:
            self.source = open_source(s.time_source, s.time_source_baud, 0.05, 10.0)
        self.reader = TimeMessageReader(self.clock, name=s.time_source or "time messages")
        self.pub_model = ctx.node.create_publisher(ClockModel, topics.CLOCK_MODEL, qos.EVENTS)
        self.pub_ref = ctx.node.create_publisher(TimeReference, topics.TIME_REFERENCE, qos.EVENTS)
        self.errors: list[str] = []
        self.recorder_wait = RecorderWait(
            ctx, {topics.CLOCK_MODEL: self.pub_model, topics.TIME_REFERENCE: self.pub_ref}
        )
        self.threads = [threading.Thread(target=self._edges, name="pps", daemon=True)]
        if self.source is not None:
            self.threads.append(threading.Thread(target=self._messages, name="time messages", daemon=True))
        for thread in self.threads:
            thread.start()
        ctx.node.create_timer(1.0 / s.publish_rate_hz, self._tick)
        self.diagnostics = Diagnostics(ctx, self._report)
        ctx.log.info(f"PPS {s.pps_source}, time messages {s.time_source or 'none'}")

    # ----------------------------------------------------------------- threads
    def _edges(self) -> None:
        # with insgps run --record: no edge taken (nothing published) before the recorder listens
        if not self.recorder_wait.wait(self.stop):
            return
        while not self.stop.is_set():
            try:
                edge = self.pps.wait_edge(0.5)
            except DataError as err:
                self._error(str(err))
                time.sleep(1.0)
                continue
            if edge is None:
                continue
            system_ns = time.time_ns() - (self.clock.now_ns() - edge.local_ns)
            with self.lock:
                accepted_before = self.timebase.counts["pps_accepted"]
                self.timebase.on_edge(edge.local_ns)
                accepted = self.timebase.counts["pps_accepted"] > accepted_before
                if not accepted:
                    continue
                estimate = self.timebase.estimate()
                status = self.timebase.status(edge.local_ns)
                counts = dict(self.timebase.counts)
            gps = estimate.gps_ns(edge.local_ns)
            leap = convert.leap_seconds(gps)
            publish(self.pub_model, convert.clock_model(estimate, status, counts, leap))
            publish(self.pub_ref, convert.time_reference(gps, system_ns, leap, f"pps:{self.pps.name}"))

    def _messages(self) -> None:
        assert self.source is not None
        while not self.stop.is_set():
            try:
                data = self.source.read(4096)
            except DataError as err:
                self._error(str(err))
                time.sleep(1.0)
                continue
            if not data:
                if self.stop.wait(0.05):
                    break
                continue
            labels = self.reader.feed(data)
            with self.lock:
                for label in labels:
                    if label.kind == "next_edge":
                        self.timebase.on_time_pulse(
                            label.arrival_local_ns, label.gps_ns, label.quantization_error_s
                        )
                    else:
                        self.timebase.on_time_message(label.arrival_local_ns, label.gps_ns)

    def _error(self, message: str) -> None:
        if not self.errors or self.errors[-1] != message:
            self.ctx.log.error(message)
        self.errors = [*self.errors[-9:], message]

    # ----------------------------------------------------------------- timer
    def _tick(self) -> None:
        if not self.recorder_wait.is_open:
            return
        now = self.clock.now_ns()
        with self.lock:
            if not self.timebase.has_time:
                return
            status = self.timebase.status(now)
            if status is ClockStatus.LOCKED:
                return  # published at every edge
            estimate = self.timebase.estimate(now)
            counts = dict(self.timebase.counts)
        publish(
            self.pub_model,
            convert.clock_model(estimate, status, counts, convert.leap_seconds(estimate.gps_ns(now))),
        )

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        now = self.clock.now_ns()
        with self.lock:
            counts = dict(self.timebase.counts)
            status = self.timebase.status(now) if self.timebase.has_time else ClockStatus.FREE_RUN
            sigma = self.timebase.estimate(now).offset_sigma_ns if self.timebase.has_time else float("nan")
        values: dict[str, Any] = {
            "status": status.name,
            "sigma_us": f"{sigma / 1e3:.1f}",
            "pps_source": self.pps.name,
            "pps_lost_by_source": self.pps.lost,
            **counts,
            "recorder_wait": self.recorder_wait.state,
        }
        if self.errors:
            values["last_error"] = self.errors[-1]
        level = Diagnostics.OK if status is ClockStatus.LOCKED else Diagnostics.WARN
        return level, f"clock {status.name.lower()}, sigma {sigma / 1e3:.1f} us", values

    def close(self) -> None:
        self.stop.set()
        self.recorder_wait.close()
        self.pps.close()
        if self.source is not None and self.own_source:
            self.source.close()
        for thread in self.threads:
            thread.join(timeout=2.0)


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, spec.SPECS, TimebaseApp, argv)


if __name__ == "__main__":
    sys.exit(main())
