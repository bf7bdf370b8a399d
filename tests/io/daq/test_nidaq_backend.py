"""The NI-DAQmx backend through the real nidaqmx package, with only the driver library faked."""

from __future__ import annotations

import time

import numpy as np
import pytest

from insgps_ros.io.daq import DaqError
from insgps_ros.io.daq.nidaq import NidaqBackend, NidaqSettings
from insgps_ros.io.daq.tagger import STATUS_DAQ_OVERRUN, SampleTagger, TaggedBlock, TaggerSettings
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.discipline import ClockEstimate
from insgps_ros.nav.timing.sample_timer import SampleTimerSettings
from tests.io.daq.fake_daqmx import (
    DAQMX_VAL_CONT_SAMPS,
    DAQMX_VAL_RISING,
    FakeDaqmxLibrary,
    decode_index,
    installed,
)

nidaqmx = pytest.importorskip("nidaqmx")
GPS_OFFSET = 1_400_000_000 * NS_PER_S + 250_000_000     # "GPS" = monotonic + this (PPS at whole GPS s)


def _exact_clock() -> ClockEstimate:
    """A perfectly disciplined clock: GPS = monotonic + GPS_OFFSET."""
    return ClockEstimate(0, GPS_OFFSET, 0.0, 0.0, np.diag([1e6, 1.0]), 1.0, 1.0)


def _settings(**kw: object) -> NidaqSettings:
    base: dict[str, object] = {"block_samples": 64, "buffer_s": 0.5, "poll_interval_s": 0.002}
    base.update(kw)
    return NidaqSettings(**base)  # type: ignore[arg-type]


def test_configuration_reaches_the_driver() -> None:
    fake = FakeDaqmxLibrary(gps_offset_ns=GPS_OFFSET)
    with installed(fake):
        backend = NidaqBackend(_settings(min_V=(-5.0,) * 6 + (0.0,), max_V=(5.0,) * 6 + (10.0,)))
        backend.start()
        (task,) = fake.tasks.values()
        assert task.name == "insgps_imu"
        assert [c["physical"] for c in task.channels] == [f"Dev1/ai{i}" for i in range(7)]
        assert {c["terminal"] for c in task.channels} == {nidaqmx.constants.TerminalConfiguration.DIFF.value}
        assert [(c["min"], c["max"]) for c in task.channels][-1] == (0.0, 10.0)
        assert task.timing == {"source": "", "rate": 640.0, "edge": DAQMX_VAL_RISING,
                               "mode": DAQMX_VAL_CONT_SAMPS, "samps": 320}
        assert task.start_trigger == {"source": "/Dev1/PFI0", "edge": DAQMX_VAL_RISING}
        assert task.buffer_size == 320
        backend.close()
        assert fake.calls[-1] == "clear"


def _read(backend: NidaqBackend, tagger: SampleTagger, n_blocks: int, pause_after: int | None = None,
          pause_s: float = 0.0) -> list[tuple[TaggedBlock, np.ndarray]]:
    out: list[tuple[TaggedBlock, np.ndarray]] = []
    clock = _exact_clock()
    while len(out) < n_blocks:
        for seg in backend.restarts():
            tagger.on_segment(seg)
        block = backend.read_block(2.0)
        if block is None:
            continue
        for tagged in tagger.tag(block, clock, True, True):
            out.append((tagged, decode_index(block.samples)))
        if pause_after is not None and len(out) == pause_after:
            time.sleep(pause_s)             # the reader stalls: the DAQ buffer overflows
    return out


def test_blocks_indices_and_gps_tags_from_the_pps_trigger() -> None:
    fake = FakeDaqmxLibrary(gps_offset_ns=GPS_OFFSET, rate_error_ppm=20.0)
    with installed(fake):
        backend = NidaqBackend(_settings())
        tagger = SampleTagger(TaggerSettings(timing_mode="pps_start_trigger", timer=SampleTimerSettings(
            mode="pps_start_trigger", read_latency_ns=3e6, read_latency_sigma_ns=3e6)))
        tagger.on_segment(backend.start())
        blocks = _read(backend, tagger, 8)
        backend.close()
    first = blocks[0][0]
    # The acquisition started on the first PPS edge after StartTask: a whole GPS second.
    assert first.first_gps_ns % NS_PER_S == 0
    for tagged, index in blocks:
        assert tagged.num_samples == 64 and tagged.samples.shape == (64, 7)
        assert tagged.first_sample_index == index[0]
        assert np.all(np.diff(index) == 1)
        assert tagged.status & STATUS_DAQ_OVERRUN == 0
        np.testing.assert_allclose(tagged.samples[:, 3] - tagged.samples[:, 0], 3.0)
    assert [b.sequence for b, _ in blocks] == list(range(8))
    assert tagger.counts["lost_samples"] == 0


def test_overrun_restarts_and_the_gap_is_counted_exactly() -> None:
    fake = FakeDaqmxLibrary(gps_offset_ns=GPS_OFFSET)
    with installed(fake):
        backend = NidaqBackend(_settings())
        tagger = SampleTagger(TaggerSettings(timing_mode="pps_start_trigger"))
        tagger.on_segment(backend.start())
        blocks = _read(backend, tagger, 6, pause_after=2, pause_s=0.9)
        backend.close()
    assert "stop" in fake.calls and fake.calls.count("start") == 2
    assert backend.counts["overruns"] == 1
    for tagged, index in blocks:
        assert tagged.first_sample_index == index[0]            # the device's own sample numbers
    gap = blocks[2][0]
    assert gap.status & STATUS_DAQ_OVERRUN
    assert gap.lost_samples == blocks[2][1][0] - (blocks[1][1][-1] + 1) > 0
    assert tagger.counts["lost_samples"] == gap.lost_samples
    assert tagger.counts["daq_restarts"] == 1
    assert gap.first_gps_ns % NS_PER_S == 0                    # re-triggered on a PPS edge


def test_driver_errors_name_the_device_and_the_call() -> None:
    fake = FakeDaqmxLibrary(devices=("Dev2",))
    with installed(fake):
        backend = NidaqBackend(_settings())
        with pytest.raises(DaqError, match=r"nidaqmx:Dev1: adding channel Dev1/ai0 failed: DAQmx error "
                                           r"-200220: .*Device identifier is invalid"):
            backend.start()


def test_settings_refused() -> None:
    with pytest.raises(DaqError, match="terminal_config 'DIF' not allowed"):
        NidaqSettings(terminal_config="DIF")
    with pytest.raises(DaqError, match="need 7 entries each"):
        NidaqSettings(channels=("ai0",))
    with pytest.raises(DaqError, match="min_V must be below max_V on channel"):
        NidaqSettings(min_V=(5.0,) * 7)
    with pytest.raises(DaqError, match="needs sample_clock_source"):
        NidaqSettings(timing_mode="gps_sample_clock")
    with pytest.raises(DaqError, match="timing_mode 'local_clock' not allowed"):
        NidaqSettings(timing_mode="local_clock")
