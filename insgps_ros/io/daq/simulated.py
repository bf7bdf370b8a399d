"""The simulated DAQ: MotionPak volts along a simulated trajectory, on the simulated local oscillator.

Its sample clock *is* the local oscillator the timebase disciplines (``timing_mode = local_clock``,
as in the thesis: samples and PPS both on the computer's time tick), so sample k is taken at local
reading L0 + k T and at true GPS time ``oscillator.gps_ns(L0 + k T)``; the MotionPak model is
evaluated at those true times along the trajectory, which is what the timing error of a real system
would do to the data. Reads are paced by the simulated world: a block is returned once its last
sample's time has come. A reader that falls behind by more than ``buffer_s`` loses the oldest
samples, as a DAQ FIFO would: the block after the gap says how many (``lost_samples``).

The trajectory and the MotionPak model are evaluated for ``SIMULATE_AHEAD_S`` of samples in one
vectorized call, right after a block was handed out, and the blocks are cut from that stream: the
model's per-call cost (trajectory splines, seven noise generators, the Gauss-Markov filters) is paid
four times a second instead of at 64 Hz (measured offline, 100 s of samples: 6.2 % of a core in
blocks of 10 samples, 0.7 % in 0.25 s, 0.2 % in 1 s; 0.25 s keeps each evaluation ~1 ms, well inside
the 15.6 ms until the next block is due).
Each noise generator is its own stream, so a longer call draws the same numbers: the blocks equal
the model evaluated block by block, to the bit (tests/io/daq/test_simulated_daq.py), as long as no
sample is lost; after a loss the samples simulated ahead and lost have drawn their noise (another
realization of the same model from there on). A reader that is behind is not delayed by it: a
block already due is evaluated alone.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from insgps_ros.io.daq.backend import DaqBlock, SegmentStart
from insgps_ros.io.daq.errors import DaqError
from insgps_ros.io.timing.clocks import SimulatedLocalClock, SimWorld
from insgps_ros.nav.imu.motionpak import MotionPakSimulator
from insgps_ros.nav.timing.sample_timer import TimingMode, sample_period_ns
from insgps_ros.nav.trajectory import Trajectory

# how far ahead the simulation is evaluated (a batch size, module docstring; not a model parameter)
SIMULATE_AHEAD_S = 0.25


@dataclass(frozen=True)
class SimulatedDaqSettings:
    rate_hz: float = 640.0
    block_samples: int = 64
    buffer_s: float = 2.0

    def __post_init__(self) -> None:
        sample_period_ns(self.rate_hz)
        if self.block_samples < 1 or self.buffer_s * self.rate_hz < self.block_samples:
            raise DaqError(
                f"simulated DAQ: block_samples {self.block_samples} must be >= 1 and fit in "
                f"buffer_s {self.buffer_s} s"
            )


class SimulatedDaq:
    name = "simulated"
    simulated = True
    timing_mode: TimingMode = "local_clock"

    def __init__(
        self,
        settings: SimulatedDaqSettings,
        world: SimWorld,
        clock: SimulatedLocalClock,
        trajectory: Trajectory,
        imu: MotionPakSimulator,
    ) -> None:
        if abs(imu.model.sample_rate_hz - settings.rate_hz) > 1e-9:
            raise DaqError(
                f"simulated DAQ: rate {settings.rate_hz} Hz differs from the MotionPak model's "
                f"{imu.model.sample_rate_hz} Hz"
            )
        self.settings = settings
        self.rate_hz = settings.rate_hz
        self.world = world
        self.clock = clock
        self.trajectory = trajectory
        self.imu = imu
        self.period_ns = sample_period_ns(settings.rate_hz)
        self._start_local: int | None = None
        self._next = 0
        self._stop = threading.Event()
        self._restarts: list[SegmentStart] = []
        # the simulated stream ahead of the reader: samples [_sim_first, _sim_first + len) (module doc)
        self._sim_first = 0
        self._sim_volts = np.empty((0, 7))
        self._ahead = max(1, round(SIMULATE_AHEAD_S * settings.rate_hz))

    def start(self) -> SegmentStart:
        # the drive (and the MotionPak's truth) begins at the simulation epoch
        self.world.sleep_until(self.trajectory.start_gps_ns + 1, self._stop)
        self._start_local = self.clock.now_ns()
        self._next = 0
        self._sim_first, self._sim_volts = 0, np.empty((0, 7))
        return SegmentStart(0, self._start_local)

    def restarts(self) -> list[SegmentStart]:
        out, self._restarts = self._restarts, []
        return out

    def _local(self, index: int) -> int:
        assert self._start_local is not None
        return self._start_local + index * self.period_ns

    @property
    def next_index(self) -> int:
        """Index of the next sample to be read."""
        return self._next

    def local_of(self, index: int) -> int:
        """Local-clock time of sample ``index`` (the sample clock is the local oscillator)."""
        return self._local(index)

    def read_block(self, timeout_s: float, num_samples: int | None = None) -> DaqBlock | None:
        """The next ``num_samples`` (default ``block_samples``) once the last of them is taken."""
        if self._start_local is None:
            raise DaqError("simulated DAQ: read_block before start")
        n = self.settings.block_samples if num_samples is None else max(1, int(num_samples))
        last_true = self.clock.true_at(self._local(self._next + n - 1))
        if last_true > self.world.true_gps_ns():  # not due yet: simulate ahead while waiting for it
            self._simulate(self._next, n, ahead=True)
        deadline = self.world.true_gps_ns() + round(timeout_s * 1e9 * self.world.realtime_factor)
        if last_true > deadline:
            self.world.sleep_until(deadline, self._stop)
            return None
        if not self.world.sleep_until(last_true, self._stop):
            return None
        now_local = self.clock.now_ns()
        newest = (now_local - self._start_local) // self.period_ns  # last sample taken by now
        capacity = round(self.settings.buffer_s * self.rate_hz)
        lost = max(0, int(newest - capacity + 1 - self._next))
        first = self._next + lost
        volts = self._simulate(first, n, ahead=False)  # a reader catching up: only this block
        self._next = first + n
        return DaqBlock(0, first, volts, now_local, self._local(first), lost)

    def _simulate(self, first: int, n: int, ahead: bool) -> np.ndarray:
        """Volts of samples [first, first + n), from the stream simulated ahead: extended, when it
        does not reach first + n, by SIMULATE_AHEAD_S (``ahead``: the block is not due yet) or to
        first + n (a reader behind, near the buffer's end, must not spend the time); restarted at
        ``first`` after a loss longer than what was simulated (lost samples are never sampled)."""
        assert self._start_local is not None
        cached_end = self._sim_first + len(self._sim_volts)
        if first >= cached_end:
            self._sim_first, self._sim_volts = first, np.empty((0, 7))
        elif first > self._sim_first:
            k = first - self._sim_first
            self._sim_first, self._sim_volts = first, self._sim_volts[k:]
        have = len(self._sim_volts)
        if have < n:
            begin = self._sim_first + have
            end = self._sim_first + (max(n, have + self._ahead) if ahead else n)
            idx = np.arange(begin, end, dtype=np.int64)
            true_ns = self.clock.true_at_array(self._start_local + idx * self.period_ns)
            end_ns = self.trajectory.start_gps_ns + round(self.trajectory.duration_s * 1e9)
            true_ns = true_ns[: int(np.searchsorted(true_ns, end_ns, side="right"))]  # the drive's end
            if have + len(true_ns) < n:
                raise DaqError(
                    f"simulated DAQ: the simulated trajectory ended at GPS {end_ns} ns "
                    f"({self.trajectory.duration_s:.0f} s); run shorter or simulate longer"
                )
            truth = self.trajectory.sample_gps(true_ns)
            volts = self.imu.sample_volts(true_ns, truth.omega_ib_b, truth.f_b)
            self._sim_volts = np.vstack([self._sim_volts, volts])
        out: np.ndarray = self._sim_volts[:n]
        return out

    def close(self) -> None:
        self._stop.set()
