"""Carrier-smoothed code (Hatch) and time-differenced carrier velocity (issue 13 item 4)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from insgps_ros.nav.gnss.pipeline import PipelineStats, dgps_solutions
from insgps_ros.nav.gnss.smoothing import HatchConfig, HatchSmoother
from insgps_ros.nav.gnss.types import ObservationEpoch
from tests.nav.gnss import helpers

HATCH = HatchConfig(window_s=100.0, max_gap_s=5.0, max_divergence_m=15.0)


def _noisy_static(n: int, **overrides: float):  # type: ignore[no-untyped-def]
    cfg = helpers.white_noise_simulation(code_sigma_floor_m=0.5, code_sigma_elevation_m=0.3,
                                         phase_sigma_floor_m=0.002, phase_sigma_elevation_m=0.001,
                                         **overrides)
    traj = helpers.linear_trajectory(helpers.MASTER_POS_E, np.zeros(3), helpers.SIM_START_NS,
                                     np.array([30.0, 40.0, 1.0]))
    return helpers.run_sim(cfg, n, traj, synthetic=True)


def _code_errors(epochs: list[ObservationEpoch], truth: list[ObservationEpoch]) -> np.ndarray:
    """Smoothed minus noise-free pseudoranges (same satellites, same epochs)."""
    out = []
    for e, t in zip(epochs, truth, strict=True):
        clean = {o.prn: o.pseudorange_m for o in t.observations}
        out += [o.pseudorange_m - clean[o.prn] for o in e.observations if o.prn in clean]
    return np.array(out)


def test_hatch_filter_averages_the_code_noise_and_keeps_the_geometry() -> None:
    noisy, _, _ = _noisy_static(150)
    static = helpers.linear_trajectory(helpers.MASTER_POS_E, np.zeros(3), helpers.SIM_START_NS,
                                       np.array([30.0, 40.0, 1.0]))
    clean, _, _ = helpers.run_sim(helpers.quiet_simulation(), 150, static, synthetic=True)
    smoothed = list(HatchSmoother(HATCH).stream(noisy.remote))
    raw_err = _code_errors(noisy.remote[100:], clean.remote[100:])
    smooth_err = _code_errors(smoothed[100:], clean.remote[100:])
    assert abs(np.mean(smooth_err)) < 0.1                      # no bias (same ionosphere as the truth)
    assert np.std(smooth_err) < np.std(raw_err) / 4.0, (np.std(raw_err), np.std(smooth_err))


def _flag(epoch: ObservationEpoch, prn: int, **changes: object) -> ObservationEpoch:
    obs = [dataclasses.replace(o, **changes) if o.prn == prn else o for o in epoch.observations]
    return dataclasses.replace(epoch, observations=obs)


@pytest.mark.parametrize("change", ["slip", "lock_time", "jump", "gap"])
def test_hatch_filter_restarts_where_the_carrier_breaks(change: str) -> None:
    noisy, _, _ = _noisy_static(40)
    epochs = list(noisy.remote)
    prn = epochs[0].observations[0].prn
    k = 30
    if change == "slip":
        epochs[k] = _flag(epochs[k], prn, cycle_slip=True)
    elif change == "lock_time":
        epochs[k] = _flag(epochs[k], prn, lock_time_s=0.5)
    elif change == "jump":       # 300 cycles (57 m) without a flag
        o = next(o for o in epochs[k].observations if o.prn == prn)
        for j in range(k, len(epochs)):
            p = next(x for x in epochs[j].observations if x.prn == prn)
            epochs[j] = _flag(epochs[j], prn, carrier_phase_cycles=p.carrier_phase_cycles + 300.0)
        assert o is not None
    else:                        # the satellite missing for 10 s
        for j in range(k - 10, k):
            epochs[j] = dataclasses.replace(epochs[j], observations=[x for x in epochs[j].observations
                                                                     if x.prn != prn])
    smoother = HatchSmoother(HATCH)
    out = list(smoother.stream(epochs))
    raw = next(o for o in epochs[k].observations if o.prn == prn).pseudorange_m
    smoothed = next(o for o in out[k].observations if o.prn == prn).pseudorange_m
    assert smoothed == raw                                     # restarted from the raw code
    before = next(o for o in out[k - 11].observations if o.prn == prn)
    assert before.pseudorange_m != next(o for o in epochs[k - 11].observations if o.prn == prn).pseudorange_m
    assert sum(v for r, v in smoother.resets.items() if r != "start") >= 1


def test_tdcp_velocity_of_a_moving_receiver_and_an_undetected_slip() -> None:
    """Constant velocity 8 m/s: the TDCP velocity is good to a centimetre per second; a
    slip nobody flagged is excluded by the chi-square FDE."""
    s = helpers.settings(systems="G")
    assert s.tdcp is not None
    res, store, iono = helpers.run_sim(helpers.white_noise_simulation(), 12, synthetic=True)
    prn = res.remote[0].observations[1].prn
    remote = list(res.remote)
    for j in range(6, len(remote)):        # 50 cycles from epoch 6 on, no loss-of-lock flag
        p = next(x for x in remote[j].observations if x.prn == prn)
        remote[j] = _flag(remote[j], prn, carrier_phase_cycles=p.carrier_phase_cycles + 50.0)
    stats = PipelineStats()
    sols = list(dgps_solutions(remote, res.master, res.master_pos_e, store, s.solver, s.dd, iono, stats,
                               s.tdcp))
    truth = dict(zip(res.truth.gps_ns, res.truth.remote_vel_e, strict=True))
    with_tdcp = [x for x in sols if x.tdcp is not None]
    assert len(with_tdcp) == len(sols) - 2                     # not the first and the last epoch
    doppler = {x.gps_ns: x.vel_e for x in dgps_solutions(res.remote, res.master, res.master_pos_e, store,
                                                          s.solver, s.dd, iono)}
    err_tdcp, err_doppler = [], []
    for x in with_tdcp:
        sd = np.sqrt(np.diag(x.vel_cov_e))
        assert np.all(np.abs(x.vel_e - truth[x.gps_ns]) < 4 * sd + 1e-3)
        err_tdcp.append(x.vel_e - truth[x.gps_ns])
        err_doppler.append(doppler[x.gps_ns] - truth[x.gps_ns])
    rms_tdcp, rms_doppler = (float(np.sqrt(np.mean(np.square(e)))) for e in (err_tdcp, err_doppler))
    assert rms_tdcp < 0.03 and rms_tdcp < 0.6 * rms_doppler, (rms_tdcp, rms_doppler)
    slip_epochs = (res.truth.gps_ns[5], res.truth.gps_ns[6])      # their spans hold the slip
    spanning = [x for x in with_tdcp if x.tdcp is not None and x.gps_ns in slip_epochs]
    assert spanning and all(f"G{prn:02d}" in x.tdcp.fde.excluded for x in spanning if x.tdcp is not None)


def test_static_pair_dgps_smoothed_and_tdcp_velocity() -> None:
    """Real static pair, every system, carrier smoothing and TDCP (config as shipped). Before
    smoothing: RMS E/N/U 0.09 / 0.06 / 0.24 m; RTKLIB's Doppler velocity 0.007 / 0.010 / 0.019 m/s."""
    from insgps_ros.io.rinex import read_obs
    from insgps_ros.nav import earth
    from insgps_ros.nav.gnss.types import ReceiverRole

    s = helpers.settings().for_receiver("septentrio")
    assert s.hatch is not None and s.tdcp is not None
    store, iono = helpers.nav_store()
    from insgps_ros.io.rinex import read_nav_file
    store = type(store)(s.ephemeris, read_nav_file(helpers.STATIC_PAIR / "base.nav").all_ephemerides)
    systems = [x.system for x in s.solver.systems()]
    rover = HatchSmoother(s.hatch).stream(read_obs(helpers.STATIC_PAIR / "rover.obs", systems=systems))
    base = HatchSmoother(s.hatch).stream(read_obs(helpers.STATIC_PAIR / "base.obs", ReceiverRole.MASTER,
                                                  systems=systems))

    def ref(name: str) -> np.ndarray:
        lat, lon, h = (float(v) for v in (helpers.STATIC_PAIR / name).read_text().split())
        return earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)

    truth, base_pos = ref("rover_position.txt"), ref("base_position.txt")
    sols = list(dgps_solutions(rover, base, base_pos, store, s.solver, s.dd, iono, PipelineStats(), s.tdcp))
    assert len(sols) == 301 and all(x.mode == "dgps" for x in sols)
    err = np.array([helpers.enu(truth, x.pos_e - truth) for x in sols])
    rms = np.sqrt(np.mean(err**2, axis=0))
    # issue 13's acceptance 0.15 / 0.25 / 0.40 m; measured 0.07 / 0.01 / 0.14 m with BeiDou B3I
    # (dd_signal_beidou "6I,2I"); with B1I 0.19 / 0.10 / 0.15 m (its DD code biases, up to 1.8 m on a GEO)
    assert np.all(rms < [0.10, 0.10, 0.25]), rms
    vel = np.array([helpers.enu(truth, x.vel_e) for x in sols if x.tdcp is not None])
    assert len(vel) == 299
    # DD Doppler alone 0.005 / 0.006 / 0.014 m/s; RTKLIB 0.007 / 0.010 / 0.019
    assert np.all(np.sqrt(np.mean(vel**2, axis=0)) < [0.003, 0.003, 0.008])


def test_static_pair_spp_tdcp_velocity_of_one_receiver() -> None:
    """SPP mode (one receiver, no master): the receiver's own time-differenced carrier with the
    satellite clock change and troposphere modelled. Doppler velocity RMS E/N/U 0.004 / 0.004 /
    0.011 m/s; measured with TDCP 0.0015 / 0.0016 / 0.0043 m/s on 299 of 301 epochs."""
    from insgps_ros.io.rinex import read_nav_file, read_obs
    from insgps_ros.nav import earth
    from insgps_ros.nav.gnss.ephemeris import EphemerisStore
    from insgps_ros.nav.gnss.pipeline import spp_solutions

    s = helpers.settings().for_receiver("septentrio")
    assert s.hatch is not None and s.tdcp is not None
    _, iono = helpers.nav_store()
    nav = read_nav_file(helpers.STATIC_PAIR / "base.nav")
    lat, lon, h = (float(v) for v in (helpers.STATIC_PAIR / "rover_position.txt").read_text().split())
    truth = earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)
    systems = [x.system for x in s.solver.systems()]
    rms = {}
    for tdcp in (None, s.tdcp):
        store = EphemerisStore(s.ephemeris, nav.all_ephemerides)
        stats = PipelineStats()
        epochs = HatchSmoother(s.hatch).stream(read_obs(helpers.STATIC_PAIR / "rover.obs", systems=systems))
        sols = list(spp_solutions(epochs, store, s.solver, iono, stats, tdcp))
        assert len(sols) == 301
        vel = np.array([helpers.enu(truth, x.vel_e) for x in sols])
        rms[tdcp is not None] = np.sqrt(np.mean(vel**2, axis=0))
        if tdcp is not None:
            with_tdcp = [x.tdcp is not None for x in sols]
            assert stats.tdcp_velocities >= 295 and sum(with_tdcp) == stats.tdcp_velocities
            sig = np.array([np.sqrt(np.diag(helpers.enu_cov(truth, x.vel_cov_e))) for x in sols if x.tdcp])
            assert np.all((np.abs(vel[with_tdcp]) <= 2 * sig).mean(axis=0) >= 0.95)
    assert np.all(rms[True] < [0.003, 0.003, 0.008]) and np.all(rms[True] < 0.6 * rms[False]), rms


def test_with_pseudorange_copies_every_field_like_replace() -> None:
    """The smoother's fast copy against dataclasses.replace, every field set away from its default
    (a field added to SignalObservation and not to the copy fails here)."""
    from insgps_ros.nav.gnss.types import GnssSystem, SignalObservation
    values: dict[str, object] = {"system": GnssSystem.GALILEO, "prn": 11, "signal": "5Q", "cycle_slip": True,
                                 "half_cycle_resolved": False}
    for k, f in enumerate(dataclasses.fields(SignalObservation)):
        values.setdefault(f.name, 1000.0 + k)
    obs = SignalObservation(**values)  # type: ignore[arg-type]
    copy = obs.with_pseudorange(2.5e7)
    assert copy == dataclasses.replace(obs, pseudorange_m=2.5e7) and copy is not obs
    assert obs.pseudorange_m == values["pseudorange_m"]
