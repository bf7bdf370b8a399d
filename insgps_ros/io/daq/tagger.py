"""DAQ blocks -> blocks tagged in GPS time, with sequence numbers, gap and overrun bookkeeping.

What the imu_sampler node publishes as ``insgps_msgs/RawImuBlock``; pure Python so it is tested
without ROS. Per ``timing_mode`` (:mod:`insgps_ros.nav.timing.sample_timer`):

- ``local_clock``: each sample's local time comes with the block; its GPS time is the clock model's.
- ``pps_start_trigger`` / ``gps_sample_clock`` / ``software_start``: a :class:`SampleTimer` per
  segment. The segment's first sample is at a whole GPS second (the PPS edge that triggered it;
  ``software_start``: the start time itself); which second is found from the first block's read
  time (the read latency is milliseconds, the seconds one apart), so the arming time does not
  matter. Samples lost between segments follow from the segments' start seconds.

The global ``first_sample_index`` counts every sample the DAQ took since the sampler started, so a
jump in it *is* the number of samples lost; such a block carries ``STATUS_DAQ_OVERRUN`` and the
counters say how many. Until the timebase has locked to PPS (a ``ClockModel`` not FREE_RUN: LOCKED,
or HOLDOVER after a lock), blocks wait, up to ``max_pending_blocks``, and are then tagged on that
model: it holds each sample's local time, so samples taken before the lock get their times from the
disciplined model (extrapolated back a few seconds on a drift from three edges: tens of
microseconds), not from the coarse first model (the receiver's time message alone, ~0.5 s off), and
the stream does not step back when the PPS model replaces the coarse one (DESIGN.md: never stamp
with a rough time when a better one is known; README "Bags"). Beyond ``max_pending_blocks``: with a
coarse model, the waiting blocks and all later ones are tagged on it (a timebase without PPS keeps
working; no sample lost; flagged ``STATUS_TIME_UNLOCKED``, their time sigma the coarse one; counted
as ``coarse_time_blocks``); once a disciplined model was seen, a coarse one that follows (a
restarted timebase, before it locks again) is not used: the blocks keep the last disciplined model,
its sigma grown, flagged unlocked (``blocks_on_an_earlier_pps_model``); without any model, the
oldest are dropped and counted, loudly, rather than stamped with a made-up time.
``STATUS_TIME_UNLOCKED`` marks blocks stamped while the clock was not locked to PPS. Per-sample
times are sent when the samples are not uniform at the nominal rate to within
``uniform_tolerance_ns`` (a 100 ppm clock drifts 10 µs over a 64-sample block).
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.io.daq.backend import DaqBlock, SegmentStart
from insgps_ros.io.daq.errors import DaqError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.discipline import ClockEstimate
from insgps_ros.nav.timing.sample_timer import (
    SampleTimer,
    SampleTimerSettings,
    TimingMode,
    sample_period_ns,
)

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

STATUS_OK = 0
STATUS_DAQ_OVERRUN = 1
STATUS_TIME_UNLOCKED = 2
STATUS_SIMULATED = 4


@dataclass(frozen=True)
class TaggerSettings:
    rate_hz: float = 640.0
    timing_mode: TimingMode = "local_clock"
    uniform_tolerance_ns: float = 1000.0
    max_pending_blocks: int = 100
    timer: SampleTimerSettings | None = None       # for the non-local modes

    def __post_init__(self) -> None:
        sample_period_ns(self.rate_hz)
        if self.max_pending_blocks < 1 or self.uniform_tolerance_ns < 0:
            raise DaqError(f"sample tagger: max_pending_blocks {self.max_pending_blocks} must be >= 1, "
                           f"uniform_tolerance_ns {self.uniform_tolerance_ns} >= 0")


@dataclass(frozen=True, slots=True)
class TaggedBlock:
    sequence: int
    first_sample_index: int
    first_gps_ns: int
    sample_gps_ns: IntArray | None     # one per sample when not uniform at the nominal rate
    samples: FloatArray
    status: int
    lost_samples: int                  # samples lost right before this block
    time_sigma_ns: float

    @property
    def num_samples(self) -> int:
        return int(self.samples.shape[0])


class SampleTagger:
    def __init__(self, settings: TaggerSettings, simulated: bool = False) -> None:
        self.settings = settings
        self.simulated = simulated
        self.period_ns = sample_period_ns(settings.rate_hz)
        self.counts: Counter[str] = Counter()
        self._sequence = 0
        self._expected_index: int | None = None
        self._pending: deque[DaqBlock] = deque()
        self._segments: dict[int, SegmentStart] = {}
        self._timers: dict[int, SampleTimer] = {}
        self._segment_base: dict[int, int] = {}        # global index of each segment's sample 0
        self._first_anchor_gps: int | None = None
        self._stopped_waiting = False      # waited max_pending_blocks for a lock: coarse time from then on
        self._disciplined_clock: ClockEstimate | None = None     # the latest PPS-disciplined model

    def on_segment(self, start: SegmentStart) -> None:
        self._segments[start.segment] = start
        if start.segment > 0:
            self.counts["daq_restarts"] += 1

    @property
    def pending_blocks(self) -> int:
        """Blocks waiting for a clock model (module docstring)."""
        return len(self._pending)

    def tag(self, block: DaqBlock, clock: ClockEstimate | None, locked: bool,
            disciplined: bool) -> list[TaggedBlock]:
        """Tag ``block`` (and any that waited for a clock); ``clock``: the latest clock model or None;
        ``locked``: it is locked to PPS now; ``disciplined``: it has been (status not FREE_RUN)."""
        self._pending.append(block)
        if clock is None:
            while len(self._pending) > self.settings.max_pending_blocks:
                dropped = self._pending.popleft()
                self.counts["dropped_no_clock_blocks"] += 1
                self.counts["dropped_no_clock_samples"] += dropped.num_samples
            return []
        if disciplined:
            self._disciplined_clock = clock
        elif self._disciplined_clock is not None:
            # a coarse model after a disciplined one (a restarted timebase before its lock): the
            # earlier PPS model, extrapolated (its sigma grows), is the better time (module docstring)
            clock, locked, disciplined = self._disciplined_clock, False, True
            self.counts["blocks_on_an_earlier_pps_model"] += len(self._pending)
        if not disciplined and not self._stopped_waiting:
            if len(self._pending) <= self.settings.max_pending_blocks:
                return []          # wait for the PPS-disciplined model (module docstring)
            self._stopped_waiting = True
            self.counts["pps_wait_expired"] += 1
        out = []
        while self._pending:
            tagged = self._tag_one(self._pending.popleft(), clock, locked)
            if tagged is not None:
                out.append(tagged)
                if not disciplined:
                    self.counts["coarse_time_blocks"] += 1
                    self.counts["coarse_time_samples"] += tagged.num_samples
        return out

    # ----------------------------------------------------------------- internals
    def _timer(self, block: DaqBlock, clock: ClockEstimate) -> SampleTimer:
        timer = self._timers.get(block.segment)
        if timer is not None:
            return timer
        timer_settings = self.settings.timer or SampleTimerSettings(rate_hz=self.settings.rate_hz,
                                                                   mode=self.settings.timing_mode)
        timer = SampleTimer(timer_settings)
        end_gps = clock.gps_ns(block.read_local_ns) - round(timer_settings.read_latency_ns)
        first_gps = end_gps - (block.index + block.num_samples - 1) * self.period_ns
        if self.settings.timing_mode == "software_start":
            anchor = first_gps
            timer.anchor(0, anchor, timer_settings.read_latency_sigma_ns)
        else:
            anchor = (first_gps + NS_PER_S // 2) // NS_PER_S * NS_PER_S     # the triggering PPS second
            timer.anchor(0, anchor)
        if self._first_anchor_gps is None:
            self._first_anchor_gps = anchor
        self._segment_base[block.segment] = round((anchor - self._first_anchor_gps) / self.period_ns)
        self._timers[block.segment] = timer
        return timer

    def _tag_one(self, block: DaqBlock, clock: ClockEstimate, locked: bool) -> TaggedBlock | None:
        n = block.num_samples
        if n == 0:
            return None
        k = np.arange(n, dtype=np.int64)
        if self.settings.timing_mode == "local_clock":
            if block.first_local_ns is None:
                raise DaqError("sample tagger: a local_clock backend must give each block's first local time")
            local = block.first_local_ns + k * self.period_ns
            gps = clock.gps_ns_array(local)
            sigma = clock.sigma_ns(int(local[-1]))
            global_index = block.index
        else:
            timer = self._timer(block, clock)
            timer.observe_read(block.index + n - 1, clock.gps_ns(block.read_local_ns))
            gps = timer.gps_ns(block.index + k)
            sigma = float(np.hypot(clock.sigma_ns(block.read_local_ns), timer.estimate().offset_sigma_ns))
            global_index = self._segment_base[block.segment] + block.index
        lost = block.lost_samples
        if self._expected_index is not None and global_index != self._expected_index + lost:
            lost = global_index - self._expected_index
        if self._expected_index is not None and global_index < self._expected_index:
            self.counts["overlapping_blocks"] += 1          # would repeat samples: refuse, loudly
            return None
        status = STATUS_OK
        if lost > 0:
            status |= STATUS_DAQ_OVERRUN
            self.counts["overrun_blocks"] += 1
            self.counts["lost_samples"] += lost
        if not locked:
            status |= STATUS_TIME_UNLOCKED
            self.counts["unlocked_blocks"] += 1
        if self.simulated:
            status |= STATUS_SIMULATED
        uniform = gps[0] + k * self.period_ns
        per_sample = None
        if np.max(np.abs(gps - uniform)) > self.settings.uniform_tolerance_ns:
            per_sample = gps
        self._expected_index = global_index + n
        self.counts["blocks"] += 1
        self.counts["samples"] += n
        tagged = TaggedBlock(self._sequence, global_index, int(gps[0]), per_sample, block.samples, status,
                             max(lost, 0), float(sigma))
        self._sequence += 1
        return tagged
