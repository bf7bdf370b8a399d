"""EphemerisStore.select's cache (choice + validity interval per system and PRN) against the scan.

Real broadcast data (a day of GPS in ab422100.18n, GPS + GLONASS and Galileo sets of the RINEX 3
samples) and, made from those real sets, a day of sets per system as a receiver collects them
(GLONASS every 30 min, Galileo every 10 min, BeiDou in BDT every hour, GPS every 2 h; gaps,
re-uploads of a toe with a new IODE, unhealthy sets, transmission times, Galileo F/NAV twins
queried for E1, E5a and E5b), four selection
policies, queried in random order and in time order, at random times and at every place where
the choice can change (toe, fit-interval edges, midpoints between toes, transmission times)
plus or minus 0, 1, 999, 1000 and 1001 ns: the cached answer is the very object the uncached
scan returns. Also a week crossover (a set carrying the week of transmission,
repaired by the half-week fold) and a set added after queries (the cache dropped for it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from insgps_ros.io.gnss_files import load_ephemerides
from insgps_ros.nav.gnss.ephemeris import EphemerisStore, SelectionPolicy
from insgps_ros.nav.gnss.types import Ephemeris, GlonassEphemeris, GnssSystem, GpsEphemeris
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK
from tests.conftest import SHARED_DATA

RINEX = SHARED_DATA / "rinex"
SIGNALS = (None, "1C", "5Q", "7Q")
FILES = ("ab422100.18n", "BRDM00DLR_R_20130010000_01D_MN.rnx", "BRDC00IGS_R_20201360000_01D_MN.rnx")
POLICIES = [SelectionPolicy(use_unhealthy=u, fit_margin_s=m, realtime=r)
            for u, m, r in ((False, 0.0, False), (False, 300.0, True), (True, 0.0, True),
                            (True, 300.0, False))]


def _family(template: Ephemeris, spacing_s: float, rng: np.random.Generator) -> list[Ephemeris]:
    """A day of sets of one satellite like a receiver collects them: toe every ``spacing_s`` with
    gaps, re-uploads of the same toe (new IODE, sent later), unhealthy sets, transmission times."""
    out: list[Ephemeris] = []
    for k in range(int(86_400 / spacing_s)):
        if rng.random() < 0.15:
            continue
        for upload in range(1 + int(rng.random() < 0.2)):
            dt_ns = round(k * spacing_s * NS_PER_S)
            tx_s = -float(rng.uniform(0.0, spacing_s)) + 60.0 * upload
            health = int(rng.random() < 0.1)
            iode = (k * 2 + upload) % 256
            if isinstance(template, GlonassEphemeris):
                toe = template.toe_gps_ns + dt_ns
                out.append(dataclasses.replace(template, toe_gps_ns=toe, health=health,
                                               transmission_gps_ns=toe + round(tx_s * NS_PER_S)))
            else:
                week, tow = divmod(template.toe_s + dt_ns / NS_PER_S, 604_800.0)
                eph = dataclasses.replace(
                    template, week=template.week + int(week), toe_s=tow, toc_s=tow, health=health,
                    iode=iode, iodc=iode, transmission_tow_s=(tow + tx_s) % 604_800.0)
                out.append(eph)
                if eph.system is GnssSystem.GALILEO and rng.random() < 0.5:   # its F/NAV twin
                    out.append(dataclasses.replace(eph, nav_message="F/NAV", tgd_s=2e-9,
                                                   transmission_tow_s=(tow + tx_s + 20.0) % 604_800.0))
    return out


@pytest.fixture(scope="module")
def ephemerides() -> list[Ephemeris]:
    if not all((RINEX / f).is_file() for f in FILES):
        pytest.skip(f"real broadcast files in {RINEX} are absent")
    real = [e for f in FILES for e in load_ephemerides(RINEX / f)]
    rng = np.random.default_rng(2020)
    by_system = {e.system: e for e in real}
    gps = by_system[GnssSystem.GPS]
    assert isinstance(gps, GpsEphemeris)
    templates: list[tuple[Ephemeris, float]] = [
        (dataclasses.replace(by_system[GnssSystem.GLONASS], prn=30), 1800.0),
        (dataclasses.replace(by_system[GnssSystem.GALILEO], prn=36), 600.0),
        (dataclasses.replace(gps, system=GnssSystem.BEIDOU, prn=40, fit_interval_h=1.0), 3600.0),
        (dataclasses.replace(gps, prn=32), 7200.0),
    ]
    synthetic = [e for t, spacing in templates for e in _family(t, spacing, rng)]
    ephs = real + synthetic
    assert {e.system for e in ephs} >= {GnssSystem.GPS, GnssSystem.GLONASS, GnssSystem.GALILEO,
                                        GnssSystem.BEIDOU}
    return ephs


def _critical_times(store: EphemerisStore, key: tuple[GnssSystem, int]) -> list[int]:
    sets = store.all(key[1], key[0])
    toes = [e.toe_gps_ns for e in sets]
    out = list(toes)
    for e in sets:
        half = round((e.fit_interval_h * 1800.0 + store.policy.fit_margin_s) * NS_PER_S)
        out += [e.toe_gps_ns - half, e.toe_gps_ns + half]
        if e.transmission_tow_s >= 0.0:
            out.append(e.toe_gps_ns + round((e.transmission_tow_s - e.toe_s) * NS_PER_S))
    out += [(a + b) // 2 for a in toes for b in toes if a < b]
    return [t + d for t in out for d in (-1001, -1000, -999, -1, 0, 1, 999, 1000, 1001)]


def _check(store: EphemerisStore, queries: list[tuple[tuple[GnssSystem, int], int]]) -> int:
    found = 0
    for i, ((system, prn), t) in enumerate(queries):
        # Galileo: the band decides I/NAV or F/NAV (E5a prefers F/NAV, E5b never takes it)
        signal = SIGNALS[i % len(SIGNALS)] if system is GnssSystem.GALILEO else None
        cached = store.select(prn, t, system, signal)
        assert cached is store._select_scan(prn, t, system, (signal or "1")[:1]), (system, prn, t, signal)
        found += cached is not None
    return found


@pytest.mark.parametrize("policy", POLICIES, ids=lambda p: f"unhealthy{p.use_unhealthy}-margin"
                         f"{p.fit_margin_s:.0f}-realtime{p.realtime}")
def test_cached_select_is_the_scan_for_every_system(
    ephemerides: list[Ephemeris], policy: SelectionPolicy
) -> None:
    store = EphemerisStore(policy, ephemerides)
    rng = np.random.default_rng(136)
    keys = store.satellites
    near: dict[tuple[GnssSystem, int], list[int]] = {}   # every 2 min within 3 h of a toe
    for k in keys:
        toes = {e.toe_gps_ns // (120 * NS_PER_S) for e in store.all(k[1], k[0])}
        near[k] = sorted({(c + d) * 120 * NS_PER_S for c in toes for d in range(-90, 91)})
    queries = [(k, t) for k in keys for t in _critical_times(store, k)]
    shuffled = [queries[int(i)] for i in rng.permutation(len(queries))[:4000]]
    # a solver's pattern: nearby times in order, then random jumps
    steps = [(k, t) for k in keys[::10] for t in near[k]]
    jumps = [(k, int(rng.choice(near[k])) + int(rng.integers(0, 120 * NS_PER_S)))
             for k in (keys[int(i)] for i in rng.integers(0, len(keys), 2000))]
    found = _check(store, steps) + _check(store, shuffled) + _check(store, jumps)
    assert found > 5_000  # the comparison is mostly between real choices, not None == None
    systems = {k[0] for k, _ in queries}
    assert systems >= {GnssSystem.GPS, GnssSystem.GLONASS, GnssSystem.GALILEO, GnssSystem.BEIDOU}


def test_week_crossover_and_a_set_added_later(ephemerides: list[Ephemeris]) -> None:
    gps = [e for e in ephemerides if isinstance(e, GpsEphemeris) and e.system is GnssSystem.GPS]
    base = gps[0]
    # toe 2 min before the end of the week; a second set written with the week of transmission
    # (one week too early for a toe after the crossover): the fold makes both usable
    end = dataclasses.replace(base, toe_s=604_680.0, toc_s=604_680.0, iode=1, iodc=1)
    early = dataclasses.replace(base, toe_s=3_600.0, toc_s=3_600.0, iode=2, iodc=2)
    store = EphemerisStore(SelectionPolicy(False, 0.0, False), [end, early])
    week_end = (base.week + 1) * NS_PER_WEEK
    times = [week_end + d * NS_PER_S for d in range(-7200, 7200, 7)]
    times += [t + d for t in (week_end - 120 * NS_PER_S, week_end + 3600 * NS_PER_S - NS_PER_WEEK,
                              week_end + 1740 * NS_PER_S - NS_PER_WEEK) for d in (-1000, -1, 0, 1, 1000)]
    assert _check(store, [((GnssSystem.GPS, base.prn), t) for t in times]) > 100
    # a set added after queries: the next query sees it
    t = week_end + 600 * NS_PER_S
    before = store.select(base.prn, t)
    newer = dataclasses.replace(base, toe_s=600.0, toc_s=600.0, week=base.week + 1, iode=3, iodc=3)
    assert store.add(newer)
    assert store.select(base.prn, t) is newer is not before
    assert _check(store, [((GnssSystem.GPS, base.prn), x) for x in times]) > 100
