"""GPS time of DAQ samples when the DAQ has its own clock (start trigger on PPS, GPS-locked clock)."""

from __future__ import annotations

import numpy as np
import pytest

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.sample_timer import SampleTimer, SampleTimerSettings, sample_period_ns

G0 = 2320 * 604_800 * NS_PER_S + 200_000 * NS_PER_S      # the PPS second that started the task
BLOCK = 64


def _reads(rate_error_ppm: float, seconds: float, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(last index, read GPS time) of each block: the block is read 1-5 ms after its last sample."""
    rng = np.random.default_rng(seed)
    period = NS_PER_S / 640 * (1 + rate_error_ppm * 1e-6)
    last = np.arange(BLOCK - 1, int(seconds * 640), BLOCK)
    read = G0 + np.rint(last * period + rng.uniform(1e6, 5e6, len(last))).astype(np.int64)
    return last, read


def test_start_trigger_mode_estimates_the_daq_crystal() -> None:
    """A 30 ppm DAQ crystal would be 18 ms off after 10 min; the read times bring it under 1 ms."""
    timer = SampleTimer(SampleTimerSettings(mode="pps_start_trigger", rate_error_sigma_ppm=50.0,
                                            read_latency_ns=3e6, read_latency_sigma_ns=1.2e6))
    timer.anchor(0, G0)
    last, read = _reads(30.0, 600.0)
    for k, r in zip(last, read, strict=True):
        timer.observe_read(int(k), int(r))
    idx = np.arange(0, 600 * 640, 997, dtype=np.int64)
    truth = G0 + np.rint(idx * NS_PER_S / 640 * (1 + 30e-6)).astype(np.int64)
    err_us = (timer.gps_ns(idx) - truth) / 1e3
    assert np.max(np.abs(err_us[-50:])) < 1000.0
    assert timer.estimate().drift_ppb == pytest.approx(30_000.0, abs=1_000.0)
    assert timer.rejected_reads == 0


def test_gps_sample_clock_is_exact() -> None:
    timer = SampleTimer(SampleTimerSettings(mode="gps_sample_clock", rate_error_sigma_ppm=0.0))
    timer.anchor(0, G0)
    idx = np.array([0, 1, 640, 640 * 3600], dtype=np.int64)
    assert (timer.gps_ns(idx) - G0).tolist() == [0, 1_562_500, NS_PER_S, 3600 * NS_PER_S]


def test_settings_refused() -> None:
    with pytest.raises(NavError, match="whole number of ns"):
        sample_period_ns(700.0)
    with pytest.raises(NavError, match="mode 'fast'"):
        SampleTimerSettings(mode="fast")  # type: ignore[arg-type]
    with pytest.raises(NavError, match="local_clock"):
        SampleTimer(SampleTimerSettings(mode="local_clock"))
    timer = SampleTimer(SampleTimerSettings(mode="pps_start_trigger"))
    with pytest.raises(NavError, match="before anchor"):
        timer.observe_read(63, G0)
