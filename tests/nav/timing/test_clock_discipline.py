"""Clock discipline against a simulated 100 ppm oscillator with PPS jitter (issue 11 item 3).

The figures the issue asks for are printed (``pytest -s tests/timing``): the GPS-time error of
640 Hz DAQ sample tags with 100 ppm oscillator error and 50 µs PPS jitter, and the holdover error
after 60 s without PPS.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing import ClockStatus, DisciplineSettings, Timebase, TimebaseSettings
from insgps_ros.nav.timing.discipline import ClockDiscipline, ClockEstimate
from insgps_ros.nav.timing.oscillator import OscillatorSettings, PpsFaults, SimulatedOscillator, pps_edges

EPOCH = 2320 * 604_800 * NS_PER_S + 115_200 * NS_PER_S + 123_456_789   # not on a whole second
LOCAL0 = 7_000_000_000_000
JITTER_NS = 50_000.0          # a user-space DCD timestamp; kernel PPS is a few µs
RATE_HZ = 640
PERIOD_NS = NS_PER_S // RATE_HZ


def _setup(seed: int = 11, jitter_ns: float = JITTER_NS, ppm: float = 100.0
           ) -> tuple[SimulatedOscillator, Timebase]:
    osc = SimulatedOscillator(OscillatorSettings(frequency_error_ppm=ppm, pps_jitter_sigma_ns=jitter_ns,
                                                 seed=seed), EPOCH, LOCAL0)
    tb = Timebase(TimebaseSettings(discipline=DisciplineSettings(pps_jitter_sigma_ns=jitter_ns)))
    return osc, tb


def _local(osc: SimulatedOscillator, gps_ns: int) -> int:
    return int(osc.local_ns(gps_ns)[()])


def _run(osc: SimulatedOscillator, tb: Timebase, edges: list[tuple[int, int]],
         tim_tp_lead_s: float = 0.3) -> list[tuple[int, ClockEstimate]]:
    """Feed TIM-TP (announcing each edge ``lead`` s before) and the edges; the estimate after each."""
    out: list[tuple[int, ClockEstimate]] = []
    for gps, local in edges:
        tb.on_time_pulse(_local(osc, gps - round(tim_tp_lead_s * NS_PER_S)), gps)
        tb.on_edge(local)
        out.append((local, tb.estimate()))
    return out


def test_daq_samples_tagged_in_gps_time_well_below_1ms() -> None:
    """640 Hz samples on the 100 ppm local clock, each tagged with the model in force when taken."""
    osc, tb = _setup()
    edges = pps_edges(osc, 1, 601)
    estimates = _run(osc, tb, edges)
    # Samples from 30 s after the first edge (lock-in) to the last edge, on the local clock's ticks.
    start_local = _local(osc, EPOCH + 31 * NS_PER_S)
    sample_local = start_local + np.arange(RATE_HZ * 570, dtype=np.int64) * PERIOD_NS
    truth = osc.gps_ns(sample_local)
    tagged = np.empty_like(truth)
    refs = np.array([e[0] for e in estimates])
    which = np.searchsorted(refs, sample_local, side="right") - 1
    for i in np.unique(which):
        mask = which == i
        tagged[mask] = estimates[i][1].gps_ns_array(sample_local[mask])
    err_us = (tagged - truth) / 1e3
    rms, worst = float(np.sqrt(np.mean(err_us**2))), float(np.max(np.abs(err_us)))
    print(f"\nDAQ tags, 100 ppm oscillator, {JITTER_NS / 1e3:.0f} us PPS jitter, {len(err_us)} samples: "
          f"RMS {rms:.1f} us, max {worst:.1f} us")
    assert worst < 1000.0            # the thesis's 1 ms
    assert rms < 50.0                # the goal
    assert tb.status(int(sample_local[-1])) is ClockStatus.LOCKED
    assert tb.counts["pps_accepted"] == len(edges)
    assert tb.counts["pps_rejected"] == 0 and tb.counts["pps_missed"] == 0


def test_holdover_60s_error_and_honest_sigma() -> None:
    worst_ratio = 0.0
    errors_us = []
    for seed in range(8):
        osc, tb = _setup(seed=seed)
        _run(osc, tb, pps_edges(osc, 1, 300))
        last_local = _local(osc, EPOCH + 300 * NS_PER_S)
        truth = EPOCH + 360 * NS_PER_S
        local = _local(osc, truth)
        assert tb.status(local) is ClockStatus.HOLDOVER
        assert tb.status(last_local + NS_PER_S // 2) is ClockStatus.LOCKED
        estimate = tb.estimate(local)                # re-referenced: sigma grown to now
        err = estimate.gps_ns(local) - truth
        errors_us.append(err / 1e3)
        assert estimate.offset_sigma_ns == pytest.approx(tb.estimate().sigma_ns(local))
        assert estimate.offset_sigma_ns > tb.estimate().offset_sigma_ns
        worst_ratio = max(worst_ratio, abs(err) / estimate.offset_sigma_ns)
    rms = float(np.sqrt(np.mean(np.square(errors_us))))
    print(f"\nholdover after 60 s without PPS (8 seeds): RMS {rms:.1f} us, max "
          f"{max(map(abs, errors_us)):.1f} us; worst |error|/sigma {worst_ratio:.2f}")
    assert max(map(abs, errors_us)) < 1000.0
    assert worst_ratio < 3.5


def test_sigma_is_consistent_over_seeds() -> None:
    """Normalized errors at random times between edges: RMS near 1 (the sigma is neither too small nor
    much too large)."""
    normalized = []
    for seed in range(20):
        osc, tb = _setup(seed=seed, jitter_ns=10_000.0)
        _run(osc, tb, pps_edges(osc, 1, 120))
        for k in (0.3, 0.7):
            truth = EPOCH + round((120 + k) * NS_PER_S)
            local = _local(osc, truth)
            est = tb.estimate()
            normalized.append((est.gps_ns(local) - truth) / est.sigma_ns(local))
    rms = float(np.sqrt(np.mean(np.square(normalized))))
    assert 0.5 < rms < 1.6, rms


def test_missing_doubled_and_outlier_edges() -> None:
    osc, tb = _setup()
    edges = pps_edges(osc, 1, 200, PpsFaults(outages_s=[(50, 3), (120, 1)], doubled_every_s=40))
    # An edge 20 ms late (interference): gated, counted, not used.
    bad_index = next(i for i, (g, _) in enumerate(edges) if g > EPOCH + 150 * NS_PER_S)
    gps, local = edges[bad_index]
    edges[bad_index] = (gps, local + 20_000_000)
    _run(osc, tb, edges)
    assert tb.counts["pps_missed"] == 4
    doubled = len(edges) - len({g for g, _ in edges})
    assert doubled >= 4
    assert tb.counts["pps_doubled"] == doubled
    assert tb.counts["pps_rejected"] == 1
    truth = EPOCH + 200 * NS_PER_S + NS_PER_S // 4
    assert abs(tb.estimate().gps_ns(_local(osc, truth)) - truth) < 50_000


def test_nmea_labels_the_previous_edge() -> None:
    """Without TIM-TP: ZDA/RMC 0.4 s after each edge name its second; the clock locks to the right one."""
    osc, tb = _setup()
    edges = pps_edges(osc, 1, 20)
    for gps, local in edges:
        tb.on_edge(local)
        tb.on_time_message(_local(osc, gps + 400_000_000), gps)
    assert tb.counts["pps_accepted"] == len(edges) == 19
    assert tb.counts["label_mismatch"] == 0
    truth = EPOCH + 20 * NS_PER_S + 100_000_000
    assert abs(tb.estimate().gps_ns(_local(osc, truth)) - truth) < 100_000
    assert tb.status(_local(osc, truth)) is ClockStatus.LOCKED


def test_free_run_from_messages_then_lock() -> None:
    osc, tb = _setup()
    tb.on_time_message(_local(osc, EPOCH + 50_000_000), EPOCH)     # a sentence 50 ms late, no PPS yet
    assert tb.status(_local(osc, EPOCH)) is ClockStatus.FREE_RUN
    est = tb.estimate()
    assert abs(est.gps_ns(_local(osc, EPOCH + NS_PER_S)) - (EPOCH + NS_PER_S)) < 200_000_000
    statuses = []
    for gps, local in pps_edges(osc, 1, 6):
        tb.on_time_pulse(_local(osc, gps - 500_000_000), gps)
        tb.on_edge(local)
        statuses.append(tb.status(local))
    assert statuses == [ClockStatus.FREE_RUN, ClockStatus.FREE_RUN] + [ClockStatus.LOCKED] * 3


def test_one_stale_label_is_ignored_a_persistent_one_reacquires() -> None:
    osc, tb = _setup()
    edges = pps_edges(osc, 1, 40)
    for gps, local in edges[:20]:
        tb.on_time_pulse(_local(osc, gps - 300_000_000), gps)
        tb.on_edge(local)
    gps, local = edges[20]
    tb.on_time_pulse(_local(osc, gps - 300_000_000), gps - NS_PER_S)     # one stale TIM-TP
    tb.on_edge(local)
    assert tb.counts["label_mismatch"] == 1
    truth = gps + NS_PER_S // 2
    assert abs(tb.estimate().gps_ns(_local(osc, truth)) - truth) < 100_000
    # The receiver re-synchronized its time: every label is now one second later. After
    # max_consecutive_rejects mismatches the labels win.
    for gps, local in edges[21:]:
        tb.on_time_pulse(_local(osc, gps - 300_000_000), gps + NS_PER_S)
        tb.on_edge(local)
    assert tb.counts["reacquisitions"] == 1
    truth = edges[-1][0] + NS_PER_S // 2
    assert abs(tb.estimate().gps_ns(_local(osc, truth)) - (truth + NS_PER_S)) < 100_000


def test_discipline_gate_and_errors() -> None:
    d = ClockDiscipline(DisciplineSettings(pps_jitter_sigma_ns=1000.0, initial_drift_sigma_ppb=1000.0))
    with pytest.raises(NavError, match="no edge yet"):
        d.estimate()
    d.update(0, EPOCH)
    update = d.update(NS_PER_S, EPOCH + NS_PER_S + 1_000_000)     # 1 ms off, sigma ~1.4 µs
    assert not update.accepted and update.normalized > 5
    with pytest.raises(NavError, match="before the last one"):
        d.update(-5, EPOCH)
    with pytest.raises(NavError, match="pps_jitter_sigma_ns"):
        DisciplineSettings(pps_jitter_sigma_ns=0.0)
    with pytest.raises(NavError, match="max_prediction_sigma_ms"):
        TimebaseSettings(max_prediction_sigma_ms=400.0)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 3_000 * NS_PER_S), st.floats(-500.0, 500.0))
def test_oscillator_and_model_invert(offset_ns: int, ppm: float) -> None:
    osc = SimulatedOscillator(OscillatorSettings(frequency_error_ppm=ppm), EPOCH, LOCAL0)
    gps = EPOCH + offset_ns
    assert abs(int(osc.gps_ns(osc.local_ns(gps))[()]) - gps) <= 1
    osc2, tb = _setup(ppm=ppm)
    _run(osc2, tb, pps_edges(osc2, 1, 5))
    est = tb.estimate()
    local = LOCAL0 + offset_ns
    assert abs(est.local_ns(est.gps_ns(local)) - local) <= 1
