"""The DAQ backend protocol and its block type.

Sample indices count from the start of an acquisition *segment*: a backend that had to restart its
acquisition (an overrun that the driver cannot recover from) starts a new segment, and how many
samples fell between segments is worked out from the segments' start times by the tagger. Within a
segment, a block whose ``index`` is beyond the previous block's end says exactly how many samples
were lost (``lost_samples``).

Units: volts as the DAQ reports them (input-referred), channel order of ``RawImuBlock`` (gyro x y z,
accel x y z, temperature). Times: local-clock readings (ns, :mod:`insgps_ros.io.timing.clocks`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.timing.sample_timer import TimingMode

FloatArray = npt.NDArray[np.float64]
NUM_CHANNELS = 7


@dataclass(frozen=True, slots=True)
class SegmentStart:
    """An acquisition (re)start: the local time the task was armed / started."""

    segment: int
    armed_local_ns: int


@dataclass(frozen=True, slots=True)
class DaqBlock:
    segment: int
    index: int                       # index of samples[0] within its segment
    samples: FloatArray              # (n, NUM_CHANNELS) volts
    read_local_ns: int               # local time the read returned
    first_local_ns: int | None       # local time of samples[0] when the sample clock is the local clock
    lost_samples: int                # samples lost right before this block within the segment

    @property
    def num_samples(self) -> int:
        return int(self.samples.shape[0])


class DaqBackend(Protocol):
    name: str
    rate_hz: float
    timing_mode: TimingMode
    simulated: bool

    def start(self) -> SegmentStart: ...

    def read_block(self, timeout_s: float) -> DaqBlock | None:
        """The next block, or None when none was complete within ``timeout_s``."""
        ...

    def restarts(self) -> list[SegmentStart]:
        """Segments started since the last call (after overruns), oldest first."""
        ...

    def close(self) -> None: ...
