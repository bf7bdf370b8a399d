"""The two real Septentrio receivers of ../shared/data/static_pair (RINEX 3.04, 5 min at 1 Hz)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.io import gnss_files
from insgps_ros.io.rinex import read_nav_file, read_obs, read_obs_header
from insgps_ros.nav.gnss.types import GPS_L1_HZ, GnssSystem, ReceiverRole, SignalObservation
from insgps_ros.nav.gpstime import from_week_tow


@pytest.fixture
def pair(shared_data: Path) -> Path:
    return shared_data / "static_pair"


@pytest.mark.parametrize("name", ["base", "rover"])
def test_five_minutes_of_gps_l1_ca(pair: Path, name: str) -> None:
    reader = read_obs(pair / f"{name}.obs", ReceiverRole.MASTER, name)
    epochs = list(reader)
    # 2024-06-24 08:20:00 .. 08:25:00 GPST at 1 Hz = 301 epochs; GPS week 2320, Monday.
    t0 = from_week_tow(2320, 86400 + 8 * 3600 + 20 * 60)
    assert [e.gps_ns for e in epochs] == [t0 + i * 1_000_000_000 for i in range(301)]
    assert reader.stats.total_skipped == 0
    for ep in epochs:
        assert ep.role == ReceiverRole.MASTER and ep.receiver_id == name
        l1 = ep.signals(GnssSystem.GPS, "1C")
        assert len(l1) >= 6
        for obs in l1.values():
            assert 1.9e7 < obs.pseudorange_m < 2.7e7
            assert math.isfinite(obs.doppler_hz) and abs(obs.doppler_hz) < 5000
            assert obs.frequency_hz == GPS_L1_HZ
    systems = {o.system for ep in epochs for o in ep.observations}
    assert systems == {GnssSystem.GPS, GnssSystem.GALILEO, GnssSystem.GLONASS, GnssSystem.BEIDOU,
                       GnssSystem.QZSS}


def test_header(pair: Path) -> None:
    header = read_obs_header(pair / "base.obs")
    assert header.version == 3.04 and header.marker_name == "SEPT"
    assert header.approx_position_e_m is not None
    np.testing.assert_array_equal(header.approx_position_e_m, [-3817680.7270, 3562839.5216, 3650159.2407])
    assert header.interval_s == 1.0
    assert header.obs_types["G"][:5] == ["X1", "C1C", "L1C", "D1C", "S1C"]
    assert header.first_obs_gps_ns == from_week_tow(2320, 86400 + 8 * 3600 + 20 * 60)
    assert header.glonass_k[2] == -4


def test_gps_only_filter_and_loader(pair: Path) -> None:
    epochs = list(read_obs(pair / "rover.obs", systems=[GnssSystem.GPS]))
    assert {o.system for ep in epochs for o in ep.observations} == {GnssSystem.GPS}
    loaded = list(gnss_files.load_observation_epochs(pair / "rover.obs", ReceiverRole.REMOTE, "r"))
    assert [e.gps_ns for e in loaded] == [e.gps_ns for e in epochs]
    pos = gnss_files.load_station_position(pair / "rover.obs")
    assert pos is not None and np.linalg.norm(pos) == pytest.approx(6.371e6, rel=2e-3)


def _carrier(x: SignalObservation) -> tuple[float, bool, bool, float]:
    return x.carrier_phase_cycles, x.cycle_slip, x.half_cycle_resolved, x.frequency_hz


def test_signal_filter_decodes_the_signals_asked_for_and_every_carrier(pair: Path) -> None:
    """``signals``: the observables of those signals exactly as a full read gives them; of the
    other signals only the carrier phase (and its flags); a system not named keeps everything."""
    systems = [GnssSystem.GPS, GnssSystem.BEIDOU, GnssSystem.GALILEO]
    wanted = {GnssSystem.GPS: {"1C"}, GnssSystem.BEIDOU: {"2I", "6I"}}
    full = list(read_obs(pair / "rover.obs", systems=systems))
    some = list(gnss_files.load_observation_epochs(pair / "rover.obs", ReceiverRole.REMOTE, "", systems,
                                                   wanted))
    assert [e.gps_ns for e in some] == [e.gps_ns for e in full]
    kept = carriers_only = 0
    for a, b in zip(full, some, strict=True):
        by_key = {(o.system, o.prn, o.signal): o for o in b.observations}
        for o in a.observations:
            got = by_key.pop((o.system, o.prn, o.signal), None)
            if o.signal in wanted.get(o.system, {o.signal}):
                assert got == o
                kept += 1
            elif math.isfinite(o.carrier_phase_cycles):
                assert got is not None and math.isnan(got.pseudorange_m) and math.isnan(got.doppler_hz)
                assert math.isnan(got.cn0_dbhz)
                assert _carrier(got) == _carrier(o)
                carriers_only += 1
            else:
                assert got is None
        assert not by_key
    assert kept > 20_000 and carriers_only > 10_000


def test_nav(pair: Path) -> None:
    result = read_nav_file(pair / "base.nav")
    assert len(result.ephemerides) == 13
    # of the 67 Galileo records 39 are I/NAV (E1 users) and read, 28 F/NAV; all 32 BeiDou and
    # 19 GLONASS read
    assert result.ignored_by_system == {"QZSS": 3} and len(result.galileo_fnav) == 28
    assert len(result.all_ephemerides) == 13 + 39 + 32 + 19
    g05 = result.ephemerides[0]
    # First record of the file, checked by hand against the text.
    assert (g05.prn, g05.week, g05.toe_s, g05.toc_s, g05.iode, g05.iodc) == (5, 2320, 122400.0,
                                                                           122400.0, 72, 72)
    assert g05.sqrt_a_sqrtm == 5.153635631561e03 and g05.tgd_s == -1.071020960808e-08
    assert g05.transmission_tow_s == 115218.0 and g05.fit_interval_h == 4.0
    assert result.klobuchar_alpha == (1.8626e-08, 2.2352e-08, -1.1921e-07, -5.9605e-08)
    assert gnss_files.load_gps_ephemerides(pair / "base.nav") == result.ephemerides
