"""NI-DAQmx backend, written against the official ``nidaqmx`` Python package (NI's API, PyPI).

One task, seven analogue voltage channels (gyro x y z, accel x y z, temperature) in the configured
terminal configuration (differential by default: the MotionPak's outputs are referred to its own
ground, §2.2) with per-channel ranges from config, continuous hardware-timed sampling at
``rate_hz`` into a buffer of ``buffer_s``, read in blocks of ``block_samples`` with
``nidaqmx.stream_readers.AnalogMultiChannelReader`` (no per-sample Python objects).

Timing (``timing_mode``, see :mod:`insgps_ros.nav.timing.sample_timer` and :mod:`.tagger`):

- ``pps_start_trigger``: ``start_trigger_source`` (e.g. ``/Dev1/PFI0``) wired to the receiver's 1PPS;
  the onboard sample clock runs from that edge (``cfg_dig_edge_start_trig``, rising edge).
- ``gps_sample_clock``: ``sample_clock_source`` (e.g. ``/Dev1/PFI1``) carries a GPS-locked pulse train
  at ``rate_hz`` (a receiver time pulse programmed to it) and ``start_trigger_source`` the 1PPS.
- ``software_start``: onboard clock, started by software (no PFI line).

Overruns: when the driver reports that samples were overwritten or the FIFO overflowed (DAQmx errors
-200279, -200010), the task is stopped and started again: a new *segment*; the tagger works out how
many samples fell in between from the segments' trigger seconds and flags the next block. Other
driver errors are raised as :class:`DaqError` naming the device and the call.

Tested with nidaqmx's real ``Task``, channel, timing, trigger and stream-reader classes and its
C-library interpreter, with only the driver library (``nicaiu`` / ``libnidaqmx.so``) replaced by a
fake device (``tests/io/daq/fake_daqmx.py``). **Not tried on NI hardware.** Install NI-DAQmx on the
target (``python -m nidaqmx installdriver``) and check the trigger wiring with NI MAX first.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from insgps_ros.io.daq.backend import NUM_CHANNELS, DaqBlock, SegmentStart
from insgps_ros.io.daq.errors import DaqError
from insgps_ros.io.timing.clocks import LocalClock, MonotonicClock
from insgps_ros.nav.timing.sample_timer import TimingMode, sample_period_ns

TERMINAL_CONFIGS = ("DIFF", "RSE", "NRSE", "PSEUDO_DIFF", "DEFAULT")
NIDAQ_MODES: tuple[TimingMode, ...] = ("pps_start_trigger", "gps_sample_clock", "software_start")
OVERRUN_ERRORS = (-200279, -200010)   # SamplesNoLongerAvailable, InputFIFOOverflow (NIDAQmx.h)


@dataclass(frozen=True)
class NidaqSettings:
    device: str = "Dev1"
    channels: tuple[str, ...] = ("ai0", "ai1", "ai2", "ai3", "ai4", "ai5", "ai6")
    terminal_config: str = "DIFF"
    min_V: tuple[float, ...] = (-5.0,) * 6 + (-10.0,)
    max_V: tuple[float, ...] = (5.0,) * 6 + (10.0,)
    rate_hz: float = 640.0
    block_samples: int = 64
    buffer_s: float = 10.0
    timing_mode: TimingMode = "pps_start_trigger"
    start_trigger_source: str = "/Dev1/PFI0"
    sample_clock_source: str = ""
    poll_interval_s: float = 0.005
    task_name: str = "insgps_imu"

    def __post_init__(self) -> None:
        sample_period_ns(self.rate_hz)
        where = f"nidaqmx backend ({self.device})"
        if len(self.channels) != NUM_CHANNELS or len(self.min_V) != NUM_CHANNELS \
                or len(self.max_V) != NUM_CHANNELS:
            raise DaqError(f"{where}: channels, min_V and max_V need {NUM_CHANNELS} entries each "
                           f"(gyro x y z, accel x y z, temperature), got {len(self.channels)}, "
                           f"{len(self.min_V)}, {len(self.max_V)}")
        bad = [i for i in range(NUM_CHANNELS) if not self.min_V[i] < self.max_V[i]]
        if bad:
            raise DaqError(f"{where}: min_V must be below max_V on channel(s) {bad}")
        if self.terminal_config not in TERMINAL_CONFIGS:
            raise DaqError(f"{where}: terminal_config {self.terminal_config!r} not allowed; allowed: "
                           f"{', '.join(TERMINAL_CONFIGS)}")
        if self.timing_mode not in NIDAQ_MODES:
            raise DaqError(f"{where}: timing_mode {self.timing_mode!r} not allowed; allowed: "
                           f"{', '.join(NIDAQ_MODES)}")
        if self.timing_mode != "software_start" and not self.start_trigger_source:
            raise DaqError(f"{where}: timing_mode {self.timing_mode} needs start_trigger_source (the PFI "
                           "line wired to the receiver's 1PPS)")
        if self.timing_mode == "gps_sample_clock" and not self.sample_clock_source:
            raise DaqError(f"{where}: timing_mode gps_sample_clock needs sample_clock_source")
        if self.block_samples < 1 or self.buffer_s * self.rate_hz < 4 * self.block_samples:
            raise DaqError(f"{where}: buffer_s {self.buffer_s} s must hold at least 4 blocks of "
                           f"{self.block_samples} samples")


class NidaqBackend:
    simulated = False

    def __init__(self, settings: NidaqSettings, clock: LocalClock | None = None) -> None:
        try:
            import nidaqmx  # noqa: F401  -- fail early with a clear message
        except ImportError as err:
            raise DaqError("nidaqmx backend: the nidaqmx package is not installed "
                           "(pip install 'insgps_ros[nidaq]')") from err
        self.settings = settings
        self.name = f"nidaqmx:{settings.device}"
        self.rate_hz = settings.rate_hz
        self.timing_mode: TimingMode = settings.timing_mode
        self.clock = clock or MonotonicClock()
        self._task: Any = None
        self._reader: Any = None
        self._segment = -1
        self._index = 0
        self._restarts: list[SegmentStart] = []
        self.counts = {"overruns": 0, "restarts": 0}

    # ----------------------------------------------------------------- task
    def _call(self, what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
        from nidaqmx.errors import DaqError as NiDaqError

        try:
            return fn(*args, **kwargs)
        except NiDaqError as err:
            raise DaqError(f"{self.name}: {what} failed: DAQmx error {err.error_code}: {err}") from err

    def _configure(self) -> None:
        import nidaqmx
        from nidaqmx.constants import AcquisitionType, Edge, TerminalConfiguration
        from nidaqmx.stream_readers import AnalogMultiChannelReader

        s = self.settings
        task = self._call("creating the task", nidaqmx.Task, s.task_name)
        self._task = task
        terminal = getattr(TerminalConfiguration, s.terminal_config)
        for channel, lo, hi in zip(s.channels, s.min_V, s.max_V, strict=True):
            self._call(f"adding channel {s.device}/{channel}", task.ai_channels.add_ai_voltage_chan,
                       f"{s.device}/{channel}", terminal_config=terminal, min_val=lo, max_val=hi)
        buffer_samples = round(s.buffer_s * s.rate_hz)
        self._call("configuring the sample clock", task.timing.cfg_samp_clk_timing, s.rate_hz,
                   source=s.sample_clock_source if s.timing_mode == "gps_sample_clock" else "",
                   active_edge=Edge.RISING, sample_mode=AcquisitionType.CONTINUOUS,
                   samps_per_chan=buffer_samples)
        if s.timing_mode != "software_start":
            self._call(f"configuring the start trigger on {s.start_trigger_source}",
                       task.triggers.start_trigger.cfg_dig_edge_start_trig, s.start_trigger_source,
                       trigger_edge=Edge.RISING)
        self._call("setting the input buffer", setattr, task.in_stream, "input_buf_size", buffer_samples)
        self._reader = AnalogMultiChannelReader(task.in_stream)

    def start(self) -> SegmentStart:
        if self._task is None:
            self._configure()
        self._call("starting the task", self._task.start)
        self._segment += 1
        self._index = 0
        return SegmentStart(self._segment, self.clock.now_ns())

    def _restart(self) -> None:
        self.counts["overruns"] += 1
        self.counts["restarts"] += 1
        self._call("stopping the task after an overrun", self._task.stop)
        self._restarts.append(self.start())

    def restarts(self) -> list[SegmentStart]:
        out, self._restarts = self._restarts, []
        return out

    # ----------------------------------------------------------------- reading
    def read_block(self, timeout_s: float) -> DaqBlock | None:
        from nidaqmx.errors import DaqError as NiDaqError

        if self._task is None:
            raise DaqError(f"{self.name}: read_block before start")
        n = self.settings.block_samples
        deadline = time.monotonic() + timeout_s
        try:
            while self._task.in_stream.avail_samp_per_chan < n:
                if time.monotonic() >= deadline:
                    return None
                time.sleep(self.settings.poll_interval_s)
            data = np.empty((NUM_CHANNELS, n), dtype=np.float64)
            got = self._reader.read_many_sample(data, number_of_samples_per_channel=n,
                                                timeout=max(timeout_s, 0.0))
        except NiDaqError as err:
            if err.error_code in OVERRUN_ERRORS:
                self._restart()
                return None
            raise DaqError(f"{self.name}: reading {n} samples failed: DAQmx error {err.error_code}: "
                           f"{err}") from err
        read_local = self.clock.now_ns()
        block = DaqBlock(self._segment, self._index, np.ascontiguousarray(data[:, :got].T), read_local,
                         None, 0)
        self._index += got
        return block

    def close(self) -> None:
        if self._task is not None:
            try:
                self._task.close()
            finally:
                self._task = None


def default_ranges(gains: Sequence[float], range_V: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Symmetric input ranges ±range_V / gain per channel (the MotionPak channel config's DAQ gains)."""
    hi = tuple(range_V / g for g in gains)
    return tuple(-h for h in hi), hi
