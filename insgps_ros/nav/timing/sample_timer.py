"""GPS time of DAQ sample indices.

A hardware-timed DAQ samples on its own clock, so sample k is valid at

    t(k) = t(0) + k T (1 + e)          T = 1 / nominal rate, e = the sample clock's rate error

How t(0) and e are known depends on the wiring (``timing_mode`` of the imu_sampler):

- ``local_clock``: the sample clock is the local oscillator the timebase disciplines (the thesis's
  arrangement: samples and PPS both on the computer's time tick; also the simulated DAQ). The local
  time of every sample is exact, and its GPS time is the clock model's: nothing to estimate here.
- ``pps_start_trigger``: a PFI line wired to the receiver's 1PPS starts the acquisition, so t(0) is a
  GPS second (exact to the trigger latency); e (the DAQ crystal, tens of ppm) is estimated from the
  block read times on the disciplined clock, whose noise (the read latency) is large per block but
  averages down over many.
- ``gps_sample_clock``: the sample clock itself is a GPS-locked pulse train on a PFI line (a receiver
  time pulse programmed to the sample rate) and the start trigger the 1PPS: e = 0 exactly.
- ``software_start``: nothing wired; t(0) and e both from the read times (milliseconds: below the
  thesis's 1 ms only with a quiet host; the fallback when no PFI line is free).

The estimator is :class:`~insgps_ros.nav.timing.discipline.ClockDiscipline` over the "sample clock"
whose reading is k T in ns (T is an integer number of ns for 640 Hz: 1 562 500 ns), so its offset is
t(0) and its drift is e.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.discipline import ClockDiscipline, ClockEstimate, DisciplineSettings

IntArray = npt.NDArray[np.int64]
TimingMode = Literal["local_clock", "pps_start_trigger", "gps_sample_clock", "software_start"]
TIMING_MODES: tuple[TimingMode, ...] = ("local_clock", "pps_start_trigger", "gps_sample_clock",
                                        "software_start")


def sample_period_ns(rate_hz: float) -> int:
    """The nominal period in integer ns; refused when the rate does not give a whole number of ns."""
    period = NS_PER_S / rate_hz
    if rate_hz <= 0 or abs(period - round(period)) > 1e-6:
        raise NavError(f"sample rate {rate_hz} Hz: the period {period} ns is not a whole number of ns")
    return round(period)


@dataclass(frozen=True)
class SampleTimerSettings:
    rate_hz: float = 640.0
    mode: TimingMode = "local_clock"
    rate_error_sigma_ppm: float = 50.0      # prior on e (DAQ crystal spec); 0 for a GPS-locked clock
    anchor_sigma_ns: float = 100.0          # trigger latency of a PFI start trigger
    read_latency_ns: float = 2_000_000.0    # mean delay from the last sample of a block to its read
    read_latency_sigma_ns: float = 1_000_000.0

    def __post_init__(self) -> None:
        if self.mode not in TIMING_MODES:
            raise NavError(f"sample timer: mode {self.mode!r} not one of {', '.join(TIMING_MODES)}")
        sample_period_ns(self.rate_hz)


class SampleTimer:
    """Maps sample indices to GPS time in the ``pps_start_trigger`` and ``gps_sample_clock`` modes."""

    def __init__(self, settings: SampleTimerSettings) -> None:
        if settings.mode == "local_clock":
            raise NavError("sample timer: in local_clock mode the clock model times the samples directly")
        self.settings = settings
        self.period_ns = sample_period_ns(settings.rate_hz)
        rate_sigma_ppb = max(settings.rate_error_sigma_ppm * 1e3, 1e-3)
        self._filter = ClockDiscipline(DisciplineSettings(
            pps_jitter_sigma_ns=settings.read_latency_sigma_ns, white_frequency_noise_ns2_per_s=0.0,
            frequency_random_walk_ppb2_per_s=1e-6 if settings.mode == "gps_sample_clock" else 1.0,
            initial_drift_sigma_ppb=rate_sigma_ppb, gate_sigma=6.0))
        self.rejected_reads = 0

    def anchor(self, index: int, gps_ns: int, sigma_ns: float | None = None) -> None:
        """Sample ``index`` is known to be at ``gps_ns`` (the start trigger's PPS second), to ``sigma_ns``
        (default ``anchor_sigma_ns``)."""
        self._filter.reset(index * self.period_ns, gps_ns,
                           self.settings.anchor_sigma_ns if sigma_ns is None else sigma_ns)

    @property
    def anchored(self) -> bool:
        return self._filter.initialized

    def observe_read(self, last_index: int, read_gps_ns: int) -> bool:
        """A block ending with sample ``last_index`` was read at ``read_gps_ns`` (disciplined clock).

        Only improves the rate (e) estimate; refused (False) when the latency is implausible.
        """
        if self.settings.mode == "gps_sample_clock":
            return True                      # e = 0 by construction
        if not self.anchored:
            raise NavError("sample timer: observe_read before anchor")
        update = self._filter.update(last_index * self.period_ns,
                                     read_gps_ns - round(self.settings.read_latency_ns))
        if not update.accepted:
            self.rejected_reads += 1
        return update.accepted

    def estimate(self) -> ClockEstimate:
        return self._filter.estimate()

    def gps_ns(self, indices: IntArray) -> IntArray:
        """GPS times of sample ``indices``."""
        return self._filter.estimate().gps_ns_array(np.asarray(indices, dtype=np.int64) * self.period_ns)
