"""The simulated DAQ, the simulated PPS and the timebase together: GPS tags of 640 Hz samples."""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest

from insgps_ros.io.daq import DaqError
from insgps_ros.io.daq.simulated import SimulatedDaq, SimulatedDaqSettings
from insgps_ros.io.daq.tagger import (
    STATUS_DAQ_OVERRUN,
    STATUS_SIMULATED,
    STATUS_TIME_UNLOCKED,
    SampleTagger,
    TaggedBlock,
    TaggerSettings,
)
from insgps_ros.io.timing.clocks import SimulatedLocalClock, SimWorld
from insgps_ros.io.timing.simulated import SimulatedPps
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.motionpak import DaqConfig, MotionPakModel, MotionPakSimulator
from insgps_ros.nav.timing import ClockStatus, DisciplineSettings, Timebase, TimebaseSettings
from insgps_ros.nav.timing.oscillator import OscillatorSettings
from insgps_ros.nav.trajectory import van_trajectory
from insgps_ros.params.imu_sampler import load_channels
from insgps_ros.params.imu_sim import load_motionpak_model

EPOCH = 2320 * 604_800 * NS_PER_S + 30_000 * NS_PER_S
JITTER_NS = 50_000.0


def _world(factor: float) -> tuple[SimWorld, SimulatedLocalClock]:
    world = SimWorld(EPOCH, time.monotonic_ns(), factor,
                     OscillatorSettings(frequency_error_ppm=100.0, pps_jitter_sigma_ns=JITTER_NS))
    return world, SimulatedLocalClock(world)


def _daq(world: SimWorld, clock: SimulatedLocalClock, buffer_s: float = 2.0,
         ideal: bool = False) -> SimulatedDaq:
    channels, daq_cfg = load_channels()
    model = MotionPakModel.ideal() if ideal else load_motionpak_model()
    imu = MotionPakSimulator(model, channels, daq_cfg, power_on_gps_ns=EPOCH)
    return SimulatedDaq(SimulatedDaqSettings(buffer_s=buffer_s), world, clock,
                        van_trajectory(3.0, start_gps_ns=EPOCH), imu)


def test_tags_against_truth_with_a_live_paced_timebase() -> None:
    """40 simulated seconds at 25x: PPS edges feed the timebase in a thread, blocks are tagged with the
    clock model of the moment; every tag is compared with the sample's true GPS time."""
    world, clock = _world(25.0)
    timebase = Timebase(TimebaseSettings(discipline=DisciplineSettings(pps_jitter_sigma_ns=JITTER_NS)))
    lock = threading.Lock()
    stop = threading.Event()
    pps = SimulatedPps(world, clock=clock)

    def edges() -> None:
        while not stop.is_set():
            edge = pps.wait_edge(0.05)
            if edge is None:
                continue
            true_second = clock.true_at(edge.local_ns + 5 * NS_PER_S // 10) // NS_PER_S * NS_PER_S
            with lock:   # the TIM-TP label of the edge (the receiver's own time message)
                timebase.on_time_pulse(edge.local_ns - 300_000_000, true_second)
                timebase.on_edge(edge.local_ns)

    thread = threading.Thread(target=edges, daemon=True)
    thread.start()
    # the whole run's buffer: at 25x the shipped 2 s are 80 ms of wall time, and a loaded machine
    # stalls this reader longer (CI lost 57 samples at load ~10); overruns have their own test below
    daq = _daq(world, clock, buffer_s=40.0)
    tagger = SampleTagger(TaggerSettings(), simulated=True)
    start = daq.start()
    tagger.on_segment(start)
    tagged: list[tuple[TaggedBlock, np.ndarray]] = []
    try:
        while world.true_gps_ns() < EPOCH + 40 * NS_PER_S:
            block = daq.read_block(0.5)
            assert block is not None
            with lock:
                estimate = timebase.estimate() if timebase.has_time else None
                status = timebase.status(block.read_local_ns)
            for t in tagger.tag(block, estimate, status is ClockStatus.LOCKED,
                                status is not ClockStatus.FREE_RUN):
                index = t.first_sample_index + np.arange(t.num_samples)
                local = start.armed_local_ns + index * daq.period_ns
                tagged.append((t, clock.true_at_array(local)))
    finally:
        stop.set()
        pps.close()
        daq.close()
    errors = []
    # the blocks waited for the PPS lock (not tagged on the TIM-TP-only first model, 0.3 s off
    # here): from the first sample on, every tag within 1 ms of the truth, and the times never go back
    first_err = np.concatenate([
        (out.sample_gps_ns if out.sample_gps_ns is not None
         else out.first_gps_ns + np.arange(out.num_samples) * tagger.period_ns) - truth
        for out, truth in tagged])
    assert tagged[0][0].first_sample_index == 0
    print(f"\nfrom sample 0 (before the lock too): max tag error {np.max(np.abs(first_err)) / 1e3:.1f} us")
    assert np.max(np.abs(first_err)) < 1_000_000, np.max(np.abs(first_err))
    assert all(b.first_gps_ns > a.first_gps_ns for (a, _), (b, _) in itertools.pairwise(tagged))
    assert tagger.counts["coarse_time_blocks"] == 0
    for out, truth in tagged:
        assert out.status & STATUS_SIMULATED
        if not out.status & STATUS_TIME_UNLOCKED and out.first_gps_ns > EPOCH + 20 * NS_PER_S:
            assert out.sample_gps_ns is not None             # 100 ppm: not uniform within 1 µs
            errors.append(out.sample_gps_ns - truth)
    err_us = np.concatenate(errors) / 1e3
    print(f"\nlive: {len(err_us)} samples after lock-in: RMS {np.sqrt(np.mean(err_us**2)):.1f} us, "
          f"max {np.max(np.abs(err_us)):.1f} us")
    assert np.max(np.abs(err_us)) < 1000.0
    assert np.sqrt(np.mean(err_us**2)) < 50.0
    indices = [b.first_sample_index for b, _ in tagged]
    assert indices == list(range(0, 64 * len(tagged), 64))     # no sample lost
    assert tagger.counts["lost_samples"] == 0


def test_a_stalled_reader_loses_samples_and_is_told() -> None:
    world, clock = _world(10.0)
    daq = _daq(world, clock, buffer_s=0.5, ideal=True)
    tagger = SampleTagger(TaggerSettings(), simulated=True)
    start = daq.start()
    tagger.on_segment(start)
    from insgps_ros.nav.timing.discipline import ClockEstimate

    # The true clock model of the oscillator (a stand-in for the timebase).
    exact = ClockEstimate(start.armed_local_ns, clock.true_at(start.armed_local_ns) - start.armed_local_ns,
                          0.0, -100_000.0, np.diag([1.0, 1.0]), 0.0, 0.0)
    out: list[TaggedBlock] = []
    for i in range(6):
        block = daq.read_block(1.0)
        assert block is not None
        out += tagger.tag(block, exact, True, True)
        if i == 2:
            time.sleep(0.15)                    # 1.5 simulated s > the 0.5 s buffer
    gap = out[3]
    assert gap.status & STATUS_DAQ_OVERRUN and gap.lost_samples > 0
    assert gap.first_sample_index == out[2].first_sample_index + 64 + gap.lost_samples
    assert tagger.counts["lost_samples"] == gap.lost_samples
    assert [b.sequence for b in out] == list(range(6))


def test_blocks_wait_for_the_first_clock_model() -> None:
    world, clock = _world(20.0)
    daq = _daq(world, clock, ideal=True)
    tagger = SampleTagger(TaggerSettings(max_pending_blocks=3), simulated=True)
    tagger.on_segment(daq.start())
    for _ in range(5):
        block = daq.read_block(1.0)
        assert block is not None
        assert tagger.tag(block, None, False, False) == []
    assert tagger.counts["dropped_no_clock_blocks"] == 2
    assert tagger.counts["dropped_no_clock_samples"] == 128


def test_blocks_wait_for_the_pps_lock_not_the_coarse_first_model() -> None:
    """A coarse model (the receiver's time message alone: 0.475 s off) does not tag: the blocks wait
    for the disciplined one, which tags them all, from sample 0, without a step back; a timebase
    that never locks: after max_pending_blocks the blocks go out on the coarse model, flagged and
    counted, none lost."""
    from insgps_ros.nav.timing.discipline import ClockEstimate

    world, clock = _world(20.0)
    daq = _daq(world, clock, ideal=True)
    start = daq.start()
    exact = ClockEstimate(start.armed_local_ns, clock.true_at(start.armed_local_ns) - start.armed_local_ns,
                          0.0, -100_000.0, np.diag([1.0, 1.0]), 0.0, 0.0)
    coarse = ClockEstimate(start.armed_local_ns, exact.offset_ns + 475_000_000, 0.0, 0.0,
                           np.diag([0.2e9**2, 1e10]), 0.0, 0.0)
    waiting = SampleTagger(TaggerSettings(max_pending_blocks=5), simulated=True)
    never = SampleTagger(TaggerSettings(max_pending_blocks=3), simulated=True)
    waiting.on_segment(start)
    never.on_segment(start)
    got: list[TaggedBlock] = []
    coarse_out: list[TaggedBlock] = []
    for i in range(6):
        block = daq.read_block(1.0)
        assert block is not None
        out = waiting.tag(block, coarse if i < 4 else exact, False, i >= 4)
        assert (out == []) == (i < 4)
        got += out
        coarse_out += never.tag(block, coarse, False, False)
    assert [b.first_sample_index for b in got] == list(range(0, 6 * 64, 64))
    t = np.concatenate([b.first_gps_ns + np.arange(b.num_samples) * waiting.period_ns for b in got])
    true = clock.true_at_array(start.armed_local_ns + np.arange(6 * 64) * daq.period_ns)
    assert np.max(np.abs(t - true)) < 10_000          # the exact model: within 10 us, none 0.475 s off
    assert waiting.counts["coarse_time_blocks"] == 0 and waiting.counts["pps_wait_expired"] == 0
    # never locked: 3 blocks held, the 4th releases all on the coarse model, and later ones at once
    assert [b.first_sample_index for b in coarse_out] == list(range(0, 6 * 64, 64))
    assert never.counts["pps_wait_expired"] == 1 and never.counts["coarse_time_blocks"] == 6
    assert all(b.status & STATUS_TIME_UNLOCKED for b in coarse_out)
    assert never.counts.get("dropped_no_clock_samples", 0) == 0 and never.pending_blocks == 0
    # a restarted timebase's coarse first model after the disciplined one: not used
    block = daq.read_block(1.0)
    assert block is not None
    (after,) = waiting.tag(block, coarse, False, False)
    assert after.first_sample_index == 6 * 64 and after.status & STATUS_TIME_UNLOCKED
    assert abs(after.first_gps_ns - clock.true_at(start.armed_local_ns + 6 * 64 * daq.period_ns)) < 10_000
    assert waiting.counts["blocks_on_an_earlier_pps_model"] == 1


def test_refusals() -> None:
    world, clock = _world(1.0)
    with pytest.raises(DaqError, match="block_samples 0 must be >= 1"):
        SimulatedDaqSettings(block_samples=0)
    channels = load_channels()[0]
    imu = MotionPakSimulator(MotionPakModel.ideal(sample_rate_hz=1280.0), channels, DaqConfig())
    with pytest.raises(DaqError, match=r"differs from the MotionPak model's 1280\.0 Hz"):
        SimulatedDaq(SimulatedDaqSettings(), world, clock, van_trajectory(1.0, start_gps_ns=EPOCH), imu)


def test_blocks_cut_from_the_stream_simulated_ahead_equal_the_model_block_by_block() -> None:
    """The DAQ evaluates trajectory and MotionPak model SIMULATE_AHEAD_S at a time; the blocks equal,
    to the bit, the model called for each block's own samples (noise streams per generator)."""
    world, clock = _world(2.0)
    daq = _daq(world, clock, buffer_s=60.0)
    channels, daq_cfg = load_channels()
    reference = MotionPakSimulator(load_motionpak_model(), channels, daq_cfg, power_on_gps_ns=EPOCH)
    trajectory = van_trajectory(3.0, start_gps_ns=EPOCH)
    daq.start()
    sizes = [10, 9, 11, 10, 10, 64, 1]  # 16.4 samples a block on average
    blocks = 0
    try:
        while blocks < 300:  # 7.6 simulated s: thirty SIMULATE_AHEAD_S refills
            block = daq.read_block(1.0, sizes[blocks % len(sizes)])
            assert block is not None and block.lost_samples == 0
            idx = block.index + np.arange(block.num_samples)
            true_ns = clock.true_at_array(daq.local_of(0) + idx * daq.period_ns)
            truth = trajectory.sample_gps(true_ns)
            expected = reference.sample_volts(true_ns, truth.omega_ib_b, truth.f_b)
            assert block.first_local_ns == daq.local_of(block.index)
            np.testing.assert_array_equal(block.samples, expected)
            blocks += 1
    finally:
        daq.close()
