"""Double differences (thesis 4.3, 5.3.2): covariance, reference switching, Jacobians, pairing,
and exactness of the model on noise-free simulated data with millisecond tag differences.

The maths run on a synthetic nominal constellation (helpers.synthetic_store), so they need no data
folder; the real broadcast ephemerides are exercised in test_solutions.py and the io tests."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss.double_difference import (
    EpochPair,
    PairingStats,
    ReferenceSelector,
    build_dd_set,
    change_reference,
    differencing_matrix,
    form_double_differences,
    match_epochs,
    pair_epochs,
)
from insgps_ros.nav.gnss.solutions import dgps_position
from insgps_ros.nav.gnss.types import ObservationEpoch

from . import helpers

SD = {"G03": 1.5, "G07": -2.0, "G12": 0.25, "G21": 4.0}
SD_VAR = {"G03": 0.5, "G07": 0.8, "G12": 1.3, "G21": 0.2}


def test_dd_covariance_is_full_and_matches_propagation() -> None:
    """Cov(DD) from undifferenced variances through the full differencing matrix, 2n -> n-1."""
    dd = build_dd_set("pseudorange", "G21", SD, SD_VAR)
    assert dd.prns == ("G03", "G07", "G12") and dd.row_refs == ("G21",) * 3
    assert np.count_nonzero(dd.cov - np.diag(np.diag(dd.cov))) == 6      # not diagonal
    # undifferenced: remote and master variance split per satellite, order [r3 r7 r12 r21 m3 m7 m12 m21]
    order = ["G03", "G07", "G12", "G21"]
    var_r = np.array([0.3, 0.5, 1.0, 0.05])
    var_m = np.array([SD_VAR[p] for p in order]) - var_r
    single = np.hstack([np.eye(4), -np.eye(4)])                   # remote - master
    double = differencing_matrix(4, 3) @ single                     # minus the reference (index 3)
    expected = double @ np.diag(np.concatenate([var_r, var_m])) @ double.T
    np.testing.assert_allclose(dd.cov, expected, atol=1e-15)
    np.testing.assert_allclose(np.diag(dd.cov), [0.7, 1.0, 1.5])
    np.testing.assert_allclose(dd.cov[0, 1], 0.2)
    np.testing.assert_allclose(dd.values, [1.5 - 4.0, -2.0 - 4.0, 0.25 - 4.0])


def test_change_reference_is_exact() -> None:
    dd = build_dd_set("pseudorange", "G21", SD, SD_VAR)
    moved = change_reference(dd, "G07")
    direct = build_dd_set("pseudorange", "G07", SD, SD_VAR)
    assert moved.prns == direct.prns == ("G03", "G12", "G21")
    np.testing.assert_allclose(moved.values, direct.values, atol=1e-12)
    np.testing.assert_allclose(moved.cov, direct.cov, atol=1e-12)
    with pytest.raises(NavError, match="G05"):
        change_reference(dd, "G05")


def test_one_reference_per_system() -> None:
    """Two systems: rows against their own system's reference, covariance block-diagonal (no
    inter-system bias); changing the Galileo reference leaves the GPS rows alone."""
    sd = {**SD, "E02": 3.0, "E11": -1.0, "E30": 0.5}
    var = {**SD_VAR, "E02": 0.4, "E11": 0.6, "E30": 0.9}
    dd = build_dd_set("pseudorange", {"G": "G21", "E": "E11"}, sd, var)
    assert dd.prns == ("G03", "G07", "G12", "E02", "E30")
    assert dd.row_refs == ("G21", "G21", "G21", "E11", "E11") and dd.ref_prn == "G21"
    np.testing.assert_allclose(dd.values, [1.5 - 4.0, -2.0 - 4.0, 0.25 - 4.0, 3.0 + 1.0, 0.5 + 1.0])
    np.testing.assert_allclose(dd.cov[:3, 3:], 0.0)
    np.testing.assert_allclose(dd.cov[3:, 3:], [[1.0, 0.6], [0.6, 1.5]])
    moved = change_reference(dd, "E30")
    direct = build_dd_set("pseudorange", {"G": "G21", "E": "E30"}, sd, var)
    assert moved.prns == direct.prns and moved.row_refs == direct.row_refs
    np.testing.assert_allclose(moved.values, direct.values, atol=1e-12)
    np.testing.assert_allclose(moved.cov, direct.cov, atol=1e-12)
    np.testing.assert_allclose(dd.differencing() @ np.array([sd[p] for p in dd.satellites]), dd.values)


def test_reference_selector_keeps_and_switches() -> None:
    sel = ReferenceSelector(math.radians(15), math.radians(20))
    g = "G"
    assert sel.choose({"G01": 0.5, "G02": 1.0, "G03": 0.8})[g] == "G02"
    assert sel.choose({"G01": 0.6, "G02": 0.9, "G03": 1.0})[g] == "G02"   # kept: only 5.7 deg lower
    assert sel.choose({"G01": 0.6, "G02": 0.5, "G03": 1.0})[g] == "G03"   # higher by more than the margin
    assert sel.choose({"G01": 0.6, "G02": 0.5})[g] == "G01"               # reference lost
    assert sel.choose({"G01": math.radians(14), "G02": math.radians(12)})[g] == "G01"  # below 15 but highest
    assert sel.choose({"G01": math.radians(14), "G02": math.radians(30)})[g] == "G02"  # below 15 -> switch
    assert sel.switches == 3
    both = sel.choose({"G01": 0.2, "G02": 0.9, "E05": 0.4, "E07": 0.3, "C10": 1.2})
    assert both == {"G": "G02", "E": "E05"}                   # one per system; C10 alone: none
    with pytest.raises(NavError):
        sel.choose({})


def _epochs(times_ms: list[int]) -> list[ObservationEpoch]:
    return [ObservationEpoch(gps_ns=t * 1_000_000) for t in times_ms]


def test_pairing_with_millisecond_tags_and_gaps() -> None:
    remote = _epochs([0, 1000, 2000, 3000, 4000, 5000])
    master = _epochs([-3000, 3, 1002, 2999, 3500, 5004, 6000, 7000])   # no master near 4000
    stats = PairingStats()
    matched = list(match_epochs(remote, master, 0.1, stats))
    assert [(r.gps_ns // 1_000_000, None if m is None else m.gps_ns // 1_000_000) for r, m in matched] == [
        (0, 3), (1000, 1002), (2000, None), (3000, 2999), (4000, None), (5000, 5004)]
    assert (stats.paired, stats.remote_unpaired, stats.master_unused) == (4, 2, 4)
    pairs = list(pair_epochs(remote, master, 0.1))
    assert [round(p.tag_difference_s, 3) for p in pairs] == [-0.003, -0.002, 0.001, -0.004]


def _sim_epoch(offset_s: float = 0.005, n: int = 3):  # type: ignore[no-untyped-def]
    cfg = helpers.quiet_simulation(master_tag_offset_s=offset_s)
    res, store, _iono = helpers.run_sim(cfg, n, synthetic=True)
    return res, store


def test_noise_free_dd_predictions_are_exact_despite_tag_offsets() -> None:
    """Receiver clocks of hundreds of microseconds, ms steering, master tags 5 ms late: the DD
    prediction at the true remote position reproduces the observed DDs (mm, mm/s)."""
    s = helpers.settings()
    res, store = _sim_epoch()
    for k, (rem, mas) in enumerate(zip(res.remote, res.master, strict=True)):
        truth_pos, truth_vel = res.truth.remote_pos_e[k], res.truth.remote_vel_e[k]
        dd = form_double_differences(EpochPair(rem, mas), store, res.master_pos_e, truth_pos + 30.0, s.dd)
        assert len(dd.pseudorange) >= 5
        pred, _ = dd.predict_pseudorange(truth_pos)
        np.testing.assert_allclose(dd.pseudorange.values, pred, atol=2e-3)
        assert dd.range_rate is not None
        pred_rate, _, _ = dd.predict_range_rate(truth_pos, truth_vel)
        np.testing.assert_allclose(dd.range_rate.values, pred_rate, atol=2e-4)


def test_dd_jacobians_are_numerical_derivatives() -> None:
    s = helpers.settings()
    res, store = _sim_epoch(n=1)
    pos, vel = res.truth.remote_pos_e[0], res.truth.remote_vel_e[0]
    dd = form_double_differences(EpochPair(res.remote[0], res.master[0]), store, res.master_pos_e, pos, s.dd)
    _, h = dd.predict_pseudorange(pos)
    _, h_pos, h_vel = dd.predict_range_rate(pos, vel)
    num_h = np.zeros_like(h)
    num_hp = np.zeros_like(h_pos)
    num_hv = np.zeros_like(h_vel)
    for i in range(3):
        d = np.zeros(3)
        d[i] = 1.0
        num_h[:, i] = (dd.predict_pseudorange(pos + d)[0] - dd.predict_pseudorange(pos - d)[0]) / 2
        num_hp[:, i] = (dd.predict_range_rate(pos + 10 * d, vel)[0]
                        - dd.predict_range_rate(pos - 10 * d, vel)[0]) / 20
        num_hv[:, i] = (dd.predict_range_rate(pos, vel + d)[0] - dd.predict_range_rate(pos, vel - d)[0]) / 2
    np.testing.assert_allclose(h, num_h, atol=1e-6)
    np.testing.assert_allclose(h_pos, num_hp, rtol=1e-3, atol=1e-9)
    np.testing.assert_allclose(h_vel, num_hv, atol=1e-9)


def test_any_reference_gives_the_same_dgps_solution() -> None:
    """With the full DD covariance the GLS estimate does not depend on the reference satellite,
    so a reference switch causes no jump (it would with a diagonal covariance)."""
    s = helpers.settings()
    cfg = helpers.white_noise_simulation()
    res, store, _ = helpers.run_sim(cfg, 1, synthetic=True)
    pos = res.truth.remote_pos_e[0]
    dd = form_double_differences(EpochPair(res.remote[0], res.master[0]), store, res.master_pos_e, pos, s.dd)
    first = dgps_position(dd, pos + 20.0, s.solver)
    for other in dd.pseudorange.prns[:3]:
        re_ref = dataclasses.replace(dd, ref_prn=other, pseudorange=change_reference(dd.pseudorange, other))
        sol = dgps_position(re_ref, pos + 20.0, s.solver)
        assert sol.ref_prn == other
        np.testing.assert_allclose(sol.pos_e, first.pos_e, atol=1e-6)
        np.testing.assert_allclose(sol.test_statistic, first.test_statistic, rtol=1e-6)
    # a diagonal covariance (the mistake) would move the solution with the reference
    diag = dataclasses.replace(dd, pseudorange=dataclasses.replace(
        dd.pseudorange, cov=np.diag(np.diag(dd.pseudorange.cov))))
    other = dd.pseudorange.prns[0]
    moved = change_reference(dd.pseudorange, other)
    diag_other = dataclasses.replace(diag, ref_prn=other, pseudorange=dataclasses.replace(
        moved, cov=np.diag(np.diag(moved.cov))))
    jump = np.linalg.norm(dgps_position(diag, pos, s.solver).pos_e
                          - dgps_position(diag_other, pos, s.solver).pos_e)
    assert jump > 1e-3


def test_too_few_common_satellites_is_an_error() -> None:
    s = helpers.settings()
    res, store = _sim_epoch(n=1)
    rem, mas = res.remote[0], res.master[0]
    keep = {o.prn for o in rem.observations[:1]}
    rem = dataclasses.replace(rem, observations=[o for o in rem.observations if o.prn in keep])
    with pytest.raises(NavError, match="common satellites"):
        form_double_differences(EpochPair(rem, mas), store, res.master_pos_e, res.truth.remote_pos_e[0], s.dd)


def test_remote_faster_than_master_pairs_with_older_master_epochs() -> None:
    """A 5 Hz remote against a 1 Hz master: each remote epoch pairs with a master epoch up to
    0.4 s away; because each receiver's geometry is computed for its own reception time, the
    noise-free DDs are still predicted to the millimetre. What the age of the master data does
    leave is the change of the atmosphere over it (the ionosphere is switched off here: Klobuchar
    changes by mm/s at low elevation) and, on real data, satellite clock noise."""
    s = helpers.settings(max_pair_dt_s=0.5)
    cfg = helpers.quiet_simulation(interval_s=0.2, master_tag_offset_s=0.0, iono_scale=0.0)
    res, store, _ = helpers.run_sim(cfg, 11, synthetic=True)
    master = res.master[::5]                   # tags 0, 1, 2 s; remote every 0.2 s
    pairs = list(pair_epochs(res.remote, master, s.dd.max_pair_dt_s))
    assert len(pairs) == 11
    assert max(abs(p.tag_difference_s) for p in pairs) == pytest.approx(0.4, abs=1e-3)
    for k, pr in enumerate(pairs):
        pos, vel = res.truth.remote_pos_e[k], res.truth.remote_vel_e[k]
        dd = form_double_differences(pr, store, res.master_pos_e, pos, s.dd)
        np.testing.assert_allclose(dd.pseudorange.values, dd.predict_pseudorange(pos)[0], atol=2e-3)
        assert dd.range_rate is not None
        np.testing.assert_allclose(dd.range_rate.values, dd.predict_range_rate(pos, vel)[0], atol=2e-4)


def test_signal_index_gives_what_the_epoch_methods_give() -> None:
    """SignalIndex (one pass over an epoch) against ObservationEpoch.signals and
    SystemSignal.choose on real multi-band epochs, including a preference list whose first
    signal one receiver lacks."""
    from insgps_ros.io.rinex import read_obs
    from insgps_ros.nav.gnss.double_difference import SignalIndex
    from insgps_ros.nav.gnss.types import GnssSystem, SystemSignal

    if not helpers.STATIC_PAIR.is_dir():
        pytest.skip(f"real data folder {helpers.STATIC_PAIR} is absent")
    epochs = [e for _, e in zip(range(20), read_obs(helpers.STATIC_PAIR / "rover.obs"), strict=False)]
    stripped = dataclasses.replace(epochs[0],
                                   observations=[o for o in epochs[0].observations if o.signal != "6I"])
    choices = [SystemSignal(GnssSystem.BEIDOU, "6I", alternatives=("2I",)),
               SystemSignal(GnssSystem.GALILEO, "5Q", alternatives=("1C",)),
               SystemSignal(GnssSystem.GPS, "1C")]
    seen = set()
    for a, b in [(e, epochs[0]) for e in epochs] + [(epochs[1], stripped)]:
        ia, ib = SignalIndex(a), SignalIndex(b)
        for sysig in choices:
            chosen = sysig.choose_in(ia, ib)
            assert chosen == sysig.choose(a, b)
            seen.add(chosen)
            for signal in sysig.preferences:
                assert ia.signals(sysig.system, signal) == a.signals(sysig.system, signal)
    assert {"6I", "2I", "5Q", "1C"} <= seen
