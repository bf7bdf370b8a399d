"""Node ``imu_sampler``: 640 Hz, seven channels from a DAQ backend, tagged in GPS time (issue 11 item 4).

A reader thread takes blocks from the backend (:mod:`insgps_ros.io.daq`: ``simulated`` or
``nidaqmx``), the :class:`~insgps_ros.io.daq.tagger.SampleTagger` gives them GPS times from the
timebase's latest ``ClockModel`` (subscribed; the model is the local clock's, so this node must run
on the timebase's host), sequence numbers and overrun/unlocked status bits, and each becomes one
``insgps_msgs/RawImuBlock`` (volts, SENSOR QoS). Diagnostics: blocks, samples, lost samples,
overruns, restarts, blocks stamped unlocked, blocks waiting for a clock model, the measured rate.
Blocks wait for the timebase's PPS lock (not its coarse first model) before they are tagged
(:mod:`insgps_ros.io.daq.tagger`).
With ``wait_for_recorder`` (``insgps run --record``) the DAQ starts only once the recorder's
subscription is matched (:mod:`.recorder_wait`: before ``backend.start()``, so the simulated DAQ
counts no gap and a nidaqmx task is not started yet).
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from typing import Any

from insgps_ros.io.daq.backend import DaqBackend
from insgps_ros.io.daq.tagger import SampleTagger
from insgps_ros.io.errors import DataError
from insgps_ros.io.timing.clocks import LocalClock, MonotonicClock, SimulatedLocalClock
from insgps_ros.nav.timing.discipline import ClockEstimate
from insgps_ros.nodes import convert, qos, topics
from insgps_ros.nodes.recorder_wait import RecorderWait
from insgps_ros.nodes.skeleton import Diagnostics, NodeContext, publish, run_node
from insgps_ros.params import imu_sampler as spec

NAME = "imu_sampler"


class SamplerApp:
    def __init__(self, ctx: NodeContext) -> None:
        from insgps_msgs.msg import ClockModel, RawImuBlock

        self.ctx = ctx
        p = ctx.params
        self.settings = spec.build_sampler(p)
        s = self.settings
        self.clock: LocalClock = MonotonicClock()
        self.backend: DaqBackend
        if s.backend == "simulated":
            from insgps_ros.io.daq.simulated import SimulatedDaq, SimulatedDaqSettings
            from insgps_ros.params.simulation import load_drive, load_motionpak, load_simulation

            sim = load_simulation(Path(s.simulation_file))
            world = sim.world()
            sim_clock = SimulatedLocalClock(world)
            self.clock = sim_clock
            self.backend = SimulatedDaq(
                SimulatedDaqSettings(s.rate_hz, s.block_samples, s.buffer_s),
                world,
                sim_clock,
                load_drive(sim).trajectory,
                load_motionpak(sim),
            )
        else:
            from insgps_ros.io.daq.nidaq import NidaqBackend

            assert s.nidaq is not None
            self.backend = NidaqBackend(s.nidaq, self.clock)
        self.tagger = SampleTagger(s.tagger, simulated=self.backend.simulated)
        # rows of 10 samples on the 1/64 s GPS grid: block boundaries placed right after them
        self.align = s.tagger.timing_mode == "local_clock"
        self.sample_period_ns = round(1e9 / s.rate_hz)
        self.row_period_ns = self.sample_period_ns * s.block_samples
        self.units = RawImuBlock.UNITS_VOLTS
        self.lock = threading.Lock()
        self.estimate: ClockEstimate | None = None
        self.locked = False
        self.disciplined = False       # the timebase has locked to PPS (ClockModel not FREE_RUN)
        self.stop = threading.Event()
        self.errors: list[str] = []
        self.rate_window: list[tuple[float, int]] = []
        self.pub = ctx.node.create_publisher(RawImuBlock, topics.RAW_IMU, qos.RAW)
        ctx.node.create_subscription(ClockModel, topics.CLOCK_MODEL, self._on_clock, qos.EVENTS)
        self.recorder_wait = RecorderWait(ctx, {topics.RAW_IMU: self.pub})
        self.thread = threading.Thread(target=self._run, name="daq", daemon=True)
        self.thread.start()
        self.diagnostics = Diagnostics(ctx, self._report)
        ctx.log.info(
            f"DAQ {self.backend.name}, {s.rate_hz:g} Hz, {s.block_samples} samples per block, "
            f"timing {s.tagger.timing_mode}"
        )

    def _on_clock(self, msg: Any) -> None:
        estimate = convert.clock_estimate(msg)
        with self.lock:
            self.estimate = estimate
            self.locked = msg.status == msg.STATUS_LOCKED
            self.disciplined = msg.status != msg.STATUS_FREE_RUN

    def _run(self) -> None:
        # with insgps run --record: the DAQ starts once the recorder listens (nodes/recorder_wait.py),
        # so the wait is no gap (the first block is sequence 0, sample 0) and nothing is buffered
        if not self.recorder_wait.wait(self.stop):
            return
        try:
            self.tagger.on_segment(self.backend.start())
        except DataError as err:
            self._error(f"cannot start the DAQ: {err}")
            return
        while not self.stop.is_set():
            try:
                block = self.backend.read_block(0.5, *self._aligned_size())
            except DataError as err:
                self._error(str(err))
                if self.stop.wait(1.0):
                    break
                continue
            for seg in self.backend.restarts():
                self.tagger.on_segment(seg)
            if block is None:
                continue
            with self.lock:
                estimate, locked, disciplined = self.estimate, self.locked, self.disciplined
            expired = self.tagger.counts["pps_wait_expired"]
            out = self.tagger.tag(block, estimate, locked, disciplined)
            if self.tagger.counts["pps_wait_expired"] > expired:
                self.ctx.log.warning(f"no PPS lock after {self.settings.tagger.max_pending_blocks} blocks "
                                     "(max_pending_blocks): tagging on the coarse clock model from now on "
                                     "(STATUS_TIME_UNLOCKED; the times step when the PPS model comes)")
            for tagged in out:
                if tagged.lost_samples:
                    self.ctx.log.warning(
                        f"{tagged.lost_samples} samples lost before block {tagged.sequence} (DAQ overrun)"
                    )
                msg = convert.raw_imu_block(
                    tagged, self.settings.rate_hz, convert.leap_seconds(tagged.first_gps_ns), units=self.units
                )
                try:
                    publish(self.pub, msg)
                except Exception as err:  # DDS refused (a reader blocked for long): counted, loud
                    self.tagger.counts["publish_failed_blocks"] += 1
                    self.tagger.counts["publish_failed_samples"] += tagged.num_samples
                    self._error(f"block {tagged.sequence} not published: {err}")
            self.rate_window = [*self.rate_window[-99:], (time.monotonic(), self.tagger.counts["samples"])]

    def _aligned_size(self) -> tuple[int, ...]:
        """Block size that ends with the first sample after the next 64 Hz row boundary of GPS time
        (``row_aligned_blocks``), so that each block completes one row of the consumers and nothing
        waits for the next block: () (the backend's fixed size) otherwise, or without a clock yet."""
        backend: Any = self.backend
        if not self.align or self.estimate is None or not hasattr(backend, "next_index"):
            return ()
        with self.lock:
            estimate = self.estimate
        assert estimate is not None
        first = int(backend.next_index)
        t_first = estimate.gps_ns(backend.local_of(first))
        row = self.row_period_ns
        boundary = (t_first // row + 1) * row - self.sample_period_ns  # last grid sample of the row
        # samples up to and including the first one at or after that grid sample (interpolation)
        n = 1
        while (
            estimate.gps_ns(backend.local_of(first + n - 1)) < boundary
            and n < 4 * self.settings.block_samples
        ):
            n += 1
        return (n,)

    def _error(self, message: str) -> None:
        if not self.errors or self.errors[-1] != message:
            self.ctx.log.error(message)
        self.errors = [*self.errors[-9:], message]

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        counts = dict(self.tagger.counts)
        rate = float("nan")
        if len(self.rate_window) >= 2:
            (t0, n0), (t1, n1) = self.rate_window[0], self.rate_window[-1]
            rate = (n1 - n0) / (t1 - t0) if t1 > t0 else rate
        values: dict[str, Any] = {"backend": self.backend.name, "rate_hz": f"{rate:.1f}", **counts,
                                  "pending_blocks": self.tagger.pending_blocks,
                                  "recorder_wait": self.recorder_wait.state}
        if self.errors:
            values["last_error"] = self.errors[-1]
        lost = counts.get("lost_samples", 0) + counts.get("dropped_no_clock_samples", 0)
        level = (
            Diagnostics.ERROR
            if self.errors and not counts.get("blocks")
            else (Diagnostics.WARN if lost or not self.locked else Diagnostics.OK)
        )
        return level, f"{counts.get('samples', 0)} samples, {lost} lost, {rate:.1f} Hz", values

    def close(self) -> None:
        self.stop.set()
        self.recorder_wait.close()
        self.backend.close()
        self.thread.join(timeout=3.0)


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, spec.SPECS, SamplerApp, argv)


if __name__ == "__main__":
    sys.exit(main())
