"""The observable simulator: visibility masks, outages, clocks, phase/Doppler consistency."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from insgps_ros.nav.gnss.propagation import elevation_azimuth
from insgps_ros.nav.gnss.simulate import L1_WAVELENGTH_M, static_trajectory
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, ReceiverRole

from . import helpers


def test_reproducible_with_seed_and_tags() -> None:
    cfg = helpers.white_noise_simulation(seed=3, master_tag_offset_s=0.004)
    a, _, _ = helpers.run_sim(cfg, 3)
    b, _, _ = helpers.run_sim(cfg, 3)
    assert ([o.pseudorange_m for o in a.remote[2].observations]
            == [o.pseudorange_m for o in b.remote[2].observations])
    assert all(m.gps_ns - r.gps_ns == 4_000_000 for r, m in zip(a.remote, a.master, strict=True))
    assert a.remote[0].role == ReceiverRole.REMOTE and a.master[0].role == ReceiverRole.MASTER
    assert a.master[0].station_position_e_m is not None


def test_building_mask_and_outage() -> None:
    # block everything below 60 deg from azimuth 90 through 270 (the southern half) ...
    cfg = helpers.quiet_simulation(building_mask=((math.radians(90), math.radians(270), math.radians(60)),),
                                   remote_outages_s=((2.0, 4.0),))
    res, store, _ = helpers.run_sim(cfg, 6)
    open_sky, _, _ = helpers.run_sim(helpers.quiet_simulation(), 1)
    assert len(res.remote[0].observations) < len(open_sky.remote[0].observations)
    assert len(res.master[0].observations) == len(open_sky.master[0].observations)   # master unmasked
    pos = res.truth.remote_pos_e[0]
    for obs in res.remote[0].observations:
        eph = store.select(obs.prn, res.remote[0].gps_ns)
        assert eph is not None
        from insgps_ros.nav.gnss.propagation import path_from_light_time

        path = path_from_light_time(eph, res.remote[0].gps_ns, pos)
        el, az = elevation_azimuth(pos, path.sat_pos_e)
        assert not (math.radians(90) <= az <= math.radians(270) and el < math.radians(60))
    # ... and no satellite at all during the outage; after it, every satellite is a new lock
    assert [len(e.observations) for e in res.remote[2:4]] == [0, 0]
    assert res.remote[4].observations and all(o.cycle_slip for o in res.remote[4].observations)
    assert not any(o.cycle_slip for o in res.remote[5].observations)


def test_wrapped_building_mask() -> None:
    """A sector through North (270 -> 90 deg) removes exactly the satellites in it."""
    from insgps_ros.nav.gnss.propagation import path_from_light_time

    cfg = helpers.quiet_simulation(building_mask=((math.radians(270), math.radians(90), math.radians(89)),))
    res, store, _ = helpers.run_sim(cfg, 1)
    open_sky, _, _ = helpers.run_sim(helpers.quiet_simulation(), 1)
    pos = open_sky.truth.remote_pos_e[0]
    north, south = set(), set()
    for obs in open_sky.remote[0].observations:
        eph = store.select(obs.prn, open_sky.remote[0].gps_ns)
        assert eph is not None
        _, az = elevation_azimuth(pos, path_from_light_time(eph, open_sky.remote[0].gps_ns, pos).sat_pos_e)
        (north if az >= math.radians(270) or az <= math.radians(90) else south).add(obs.prn)
    assert north and south                          # the epoch has satellites on both sides
    assert {o.prn for o in res.remote[0].observations} == south


def test_receiver_clock_steering_keeps_bias_within_half_a_millisecond() -> None:
    clock = dataclasses.replace(helpers.quiet_simulation().remote_clock, initial_bias_s=4.9e-4,
                                initial_drift_sps=2.0e-5, ms_steering=True)
    res, _, _ = helpers.run_sim(helpers.quiet_simulation(remote_clock=clock), 4)
    biases = res.truth.remote_clock_bias_s
    assert all(abs(b) <= 5e-4 for b in biases)
    assert biases[1] < 0 < biases[0]          # stepped by 1 ms after the first epoch


def test_doppler_is_the_rate_of_the_carrier_phase() -> None:
    cfg = helpers.quiet_simulation()
    res, _, _ = helpers.run_sim(cfg, 3, static_trajectory(helpers.MASTER_POS_E + 500.0))
    by_prn = [{o.prn: o for o in e.observations} for e in res.remote]
    for prn, mid in by_prn[1].items():
        phase_rate_cps = (by_prn[2][prn].carrier_phase_cycles - by_prn[0][prn].carrier_phase_cycles) / 2.0
        assert -mid.doppler_hz == pytest.approx(phase_rate_cps, abs=2e-3)     # 0.4 mm/s


def test_code_minus_carrier_shows_twice_the_ionosphere() -> None:
    cfg = helpers.quiet_simulation()
    iono_off = helpers.quiet_simulation(iono_scale=0.0)
    a, _, _ = helpers.run_sim(cfg, 1)
    b, _, _ = helpers.run_sim(iono_off, 1)
    for oa, ob in zip(a.remote[0].observations, b.remote[0].observations, strict=True):
        cmc_a = oa.pseudorange_m - oa.carrier_phase_cycles * L1_WAVELENGTH_M
        cmc_b = ob.pseudorange_m - ob.carrier_phase_cycles * L1_WAVELENGTH_M
        iono = oa.pseudorange_m - ob.pseudorange_m
        assert 0.5 < iono < 30.0
        assert cmc_a - cmc_b == pytest.approx(2 * iono, abs=1e-6)


def test_pseudorange_contains_the_clocks() -> None:
    res, store, _ = helpers.run_sim(helpers.quiet_simulation(iono_scale=0.0), 1)
    obs = res.remote[0].observations[0]
    eph = store.select(obs.prn, res.remote[0].gps_ns)
    assert eph is not None
    from insgps_ros.nav.gnss.propagation import path_from_pseudorange

    path = path_from_pseudorange(eph, res.remote[0].gps_ns, obs.pseudorange_m, res.truth.remote_pos_e[0])
    clock_m = SPEED_OF_LIGHT_MPS * (res.truth.remote_clock_bias_s[0] - path.sat.clock_bias_s)
    tropo = obs.pseudorange_m - path.range_m - clock_m
    assert 2.0 < tropo < 25.0                 # only the troposphere is left
    assert np.isfinite(obs.cn0_dbhz) and obs.frequency_hz > 1.5e9
