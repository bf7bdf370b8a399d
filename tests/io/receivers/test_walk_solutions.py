"""SPP of the real walk (walk_0827/gnss_1730.ubx, GPS L1 C/A, 4 satellites, no redundancy) against
the receiver's own RTK solution (gnss_1730_sf.pos): the sigmas must cover the errors (issue 9)."""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.io.receivers.types import ReceiverFix
from insgps_ros.nav import earth
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.pipeline import spp_solutions
from insgps_ros.nav.gnss.solutions import cov_enu
from insgps_ros.nav.gnss.types import GpsEphemeris, ObservationEpoch
from insgps_ros.nav.gpstime import GPS_EPOCH_UNIX_S, NS_PER_S
from insgps_ros.params.gnss import load_gnss_settings
from tests.conftest import SHARED_DATA

POS_FILE = SHARED_DATA / "imu_gnss" / "walk_0827" / "gnss_1730_sf.pos"


def receiver_rtk(path: Path, records: list) -> dict[int, np.ndarray]:
    """The RTKLIB .pos file (GPST, lat/lon deg, height above mean sea level) as ECEF by GPS ns;
    heights made ellipsoidal with the receiver's own geoid separation (NAV-PVT height - hMSL)."""
    pvt = sorted((r.gps_ns, r.height_m - r.height_msl_m) for r in records
                 if isinstance(r, ReceiverFix) and r.source == "NAV-PVT")
    times = np.array([t for t, _ in pvt])
    out = {}
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("%"):
            continue
        f = line.split()
        t = dt.datetime.strptime(f"{f[0]} {f[1]}", "%Y/%m/%d %H:%M:%S.%f").replace(tzinfo=dt.UTC)
        gps_ns = (round(t.timestamp() * 1000) - GPS_EPOCH_UNIX_S * 1000) * (NS_PER_S // 1000)
        separation = pvt[int(np.argmin(np.abs(times - gps_ns)))][1]
        out[gps_ns] = earth.geodetic_to_ecef(math.radians(float(f[2])), math.radians(float(f[3])),
                                             float(f[4]) + separation)
    return out


def test_walk_spp_sigmas_cover_the_errors(walk_decoded: tuple[list, object]) -> None:
    """Before the error budget of config/gnss.yaml (broadcast orbit/clock, ionosphere without
    broadcast coefficients, troposphere) the east sigma was 0.4 m against 7.4 m of error."""
    if not POS_FILE.is_file():
        pytest.skip(f"{POS_FILE} is absent")
    records, _ = walk_decoded
    settings = load_gnss_settings()
    store = EphemerisStore(settings.ephemeris, [r for r in records if isinstance(r, GpsEphemeris)])
    reference = receiver_rtk(POS_FILE, records)
    keys = np.array(sorted(reference))
    inside, errors = [], []
    for sol in spp_solutions([r for r in records if isinstance(r, ObservationEpoch)], store, settings.solver,
                             settings.solver.klobuchar_default):
        k = int(np.argmin(np.abs(keys - sol.gps_ns)))
        if abs(int(keys[k]) - sol.gps_ns) > 2_000_000:
            continue
        truth = reference[int(keys[k])]
        lat, lon, _ = earth.ecef_to_geodetic(truth)
        err = earth.dcm_e_l(lat, lon).T @ (sol.pos_e - truth)
        sd = np.sqrt(np.diag(cov_enu(sol.pos_cov_e, sol.pos_e)))
        inside.append(np.abs(err) <= 2.0 * sd)
        errors.append(err)
    assert len(inside) > 500
    share = np.mean(inside, axis=0)
    assert np.all(share >= 0.9), share                     # east, north, up
    assert np.sqrt(np.mean(np.square(errors), axis=0))[0] > 5.0    # the errors themselves are real


def test_walk_galileo_inav_ephemerides(walk_decoded: tuple[list, object]) -> None:
    """Galileo E1-B I/NAV pages of RXM-SFRBX -> ephemerides, checked against the physics: at the
    receiver's RTK positions, E1 pseudoranges minus range, satellite clock and models leave one
    receiver clock per system plus metres (a wrong field, scale or week would leave kilometres)."""
    from insgps_ros.nav.gnss import batch
    from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, GnssSystem

    if not POS_FILE.is_file():
        pytest.skip(f"{POS_FILE} is absent")
    records, _ = walk_decoded
    gal = [r for r in records if isinstance(r, GpsEphemeris) and r.system is GnssSystem.GALILEO]
    assert sorted({e.prn for e in gal}) == [7, 8, 13, 14, 26, 29, 33]
    for e in gal:
        assert e.week == 2381 and e.iodc == -1 and e.toe_s % 60 == 0 and e.ura_m == pytest.approx(3.12)
        assert abs(e.tgd_s) < 1e-7
        if e.prn == 14:     # eccentric orbit, flagged unhealthy (as static_pair's RINEX says)
            assert e.sqrt_a_sqrtm == pytest.approx(5289.33, abs=0.01) and 0.15 < e.eccentricity < 0.17
            assert e.health != 0
        else:
            assert 5440.0 < e.sqrt_a_sqrtm < 5441.0 and e.eccentricity < 0.01 and e.health == 0
    settings = load_gnss_settings()
    store = EphemerisStore(settings.ephemeris, gal)
    reference = receiver_rtk(POS_FILE, records)
    keys = np.array(sorted(reference))
    spreads = []
    for epoch in [r for r in records if isinstance(r, ObservationEpoch)][::60]:
        truth = reference[int(keys[int(np.argmin(np.abs(keys - epoch.gps_ns)))])]
        sig = epoch.signals(GnssSystem.GALILEO, "1C")
        sats = [(p, store.select(p, epoch.gps_ns, GnssSystem.GALILEO), o.pseudorange_m)
                for p, o in sig.items()]
        sats = [(p, e, pr) for p, e, pr in sats if e is not None and batch.pseudorange_plausible(pr)]
        assert len(sats) >= 4
        tx = batch.transmissions_from_pseudoranges([f"E{p:02d}" for p, _, _ in sats], [e for _, e, _ in sats],
                                                   epoch.gps_ns, [pr for _, _, pr in sats])
        geo = batch.geometric_ranges(tx.states.pos_e, truth)
        residual = np.array([pr for _, _, pr in sats]) - (geo.range_m
                                                            - SPEED_OF_LIGHT_MPS * tx.states.clock_bias_s)
        spreads.append(float(np.ptp(residual - np.median(residual))))
    assert max(spreads) < 40.0, spreads        # ionosphere and troposphere unmodelled here: tens of m


def test_walk_gps_and_galileo_spp_solves_every_epoch(walk_decoded: tuple[list, object]) -> None:
    """Issue 13: with the Galileo I/NAV ephemerides every one of the 536 epochs solves (GPS alone:
    528, four satellites); bias-removed horizontal RMS about 1 m against the receiver's RTK."""
    if not POS_FILE.is_file():
        pytest.skip(f"{POS_FILE} is absent")
    records, _ = walk_decoded
    settings = load_gnss_settings()
    store = EphemerisStore(settings.ephemeris, [r for r in records if isinstance(r, GpsEphemeris)])
    epochs = [r for r in records if isinstance(r, ObservationEpoch)]
    sols = list(spp_solutions(epochs, store, settings.solver, settings.solver.klobuchar_default))
    assert len(sols) == len(epochs) == 536
    assert min(s.n_satellites for s in sols) >= 8
    reference = receiver_rtk(POS_FILE, records)
    keys = np.array(sorted(reference))
    err = []
    for sol in sols:
        truth = reference[int(keys[int(np.argmin(np.abs(keys - sol.gps_ns)))])]
        lat, lon, _ = earth.ecef_to_geodetic(truth)
        err.append(earth.dcm_e_l(lat, lon).T @ (sol.pos_e - truth))
    e = np.array(err)
    e -= e.mean(axis=0)
    assert math.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)) < 1.2


def test_walk_cn0_weighting_of_the_ublox_profile(walk_decoded: tuple[list, object]) -> None:
    """Issue 13 item 3: C/N0 weighting with the u-blox profile (what `receiver_type: auto` picks
    for a UBX log) brings the bias-removed horizontal RMS with GPS+Galileo from 1.09 m to 0.74 m;
    without it the acceptance of 1.0 m is missed. With the shipped G+E+C (BeiDou on B3I, which
    this receiver tracks): 0.79 m -> 0.69 m."""
    if not POS_FILE.is_file():
        pytest.skip(f"{POS_FILE} is absent")
    records, _ = walk_decoded
    reference = receiver_rtk(POS_FILE, records)
    keys = np.array(sorted(reference))
    epochs = [r for r in records if isinstance(r, ObservationEpoch)]
    rms = {}
    for kind, systems in (("generic", "G,E"), ("ublox", "G,E"), ("generic", "G,E,C"), ("ublox", "G,E,C")):
        settings = load_gnss_settings(overrides={"systems": systems}).for_receiver(kind)
        store = EphemerisStore(settings.ephemeris, [r for r in records if isinstance(r, GpsEphemeris)])
        sols = list(spp_solutions(epochs, store, settings.solver, settings.solver.klobuchar_default))
        assert len(sols) == 536
        err = []
        for sol in sols:
            truth = reference[int(keys[int(np.argmin(np.abs(keys - sol.gps_ns)))])]
            lat, lon, _ = earth.ecef_to_geodetic(truth)
            err.append(earth.dcm_e_l(lat, lon).T @ (sol.pos_e - truth))
        e = np.array(err)
        e -= e.mean(axis=0)
        rms[kind, systems] = math.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))
    assert rms["ublox", "G,E"] <= 1.0 < rms["generic", "G,E"], rms
    assert rms["ublox", "G,E,C"] < rms["generic", "G,E,C"] <= 1.0, rms
