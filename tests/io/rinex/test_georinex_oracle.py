"""Cross-check of the RINEX readers against georinex (an independent implementation, test-only).

For every good observation file: the epoch times, and every observable value read (pseudorange,
carrier phase, Doppler, signal strength) with its satellite and code, plus loss-of-lock on carrier
phases. For every navigation file holding GPS: every field of every GPS ephemeris, and its time of
clock. georinex keeps RINEX 2 codes (C1, P2...) and time tags in the file's time system; they are
mapped here with the project's documented code table and time-system offsets.
Big files are compared over a time window to keep the test fast.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from insgps_ros.io.rinex import read_nav_file, read_obs
from insgps_ros.io.rinex.codes import rinex2_to_rinex3
from insgps_ros.io.rinex.timesys import to_gps_ns
from insgps_ros.nav.gnss.types import GnssSystem
from insgps_ros.nav.gpstime import NS_PER_S

gr = pytest.importorskip("georinex")

_ATTR = {"C": "pseudorange_m", "L": "carrier_phase_cycles", "D": "doppler_hz", "S": "cn0_dbhz"}
_GPS_EPOCH = np.datetime64("1980-01-06T00:00:00", "ns")

Key = tuple[int, str, str]   # (gps_ns, "G05", "C1C")


def _load(path: Path, **kwargs: Any) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # georinex's xarray FutureWarnings
        return gr.load(path, **kwargs)


def _gps_ns_of(times: Any, time_system: str) -> list[int]:
    out = []
    for t in np.asarray(times).astype("datetime64[ns]"):
        day = t.astype("datetime64[D]")
        ns_of_day = int((t - day).astype(np.int64))
        y, m, d = (int(x) for x in str(day).split("-"))
        out.append(to_gps_ns(y, m, d, 0, 0, 0, time_system) + ns_of_day)
    return out


def _oracle_table(ds: Any, rinex2: bool) -> tuple[dict[Key, float], dict[Key, bool], list[int]]:
    system = ds.attrs.get("time_system", "GPS")
    # georinex reads the time system at fixed columns; files that shift them give it "GP".
    times = _gps_ns_of(ds.time.values, "GPS" if system == "GP" else system)
    sats = [str(s).replace(" ", "0") for s in ds.sv.values]
    values: dict[Key, float] = {}
    slips: dict[Key, bool] = {}
    for name in ds.data_vars:
        if name.endswith(("lli", "ssi")):
            continue
        data = ds[name].values
        lli = ds[name + "lli"].values if name + "lli" in ds.data_vars else None
        for j, sat in enumerate(sats):
            code = rinex2_to_rinex3(name, sat[0]) if rinex2 else name
            if code is None or code[0] not in _ATTR:
                continue
            for i, t in enumerate(times):
                v = data[i, j]
                if not math.isnan(v):
                    values[(t, sat, code)] = float(v)
                    # georinex leaves out some LLI columns (e.g. L5I of the .crx file although
                    # the text has LLI 1 there): compare only where it has one.
                    if code[0] == "L" and lli is not None:
                        flag = lli[i, j]
                        slips[(t, sat, code)] = bool(int(flag) & 1) if not math.isnan(flag) else False
    return values, slips, times


def _our_table(path: Path, t_min: int | None = None, t_max: int | None = None,
               systems: list[GnssSystem] | None = None,
               ) -> tuple[dict[Key, float], dict[Key, bool], list[int]]:
    values: dict[Key, float] = {}
    slips: dict[Key, bool] = {}
    times = []
    for ep in read_obs(path, systems=systems):
        if (t_min is not None and ep.gps_ns < t_min) or (t_max is not None and ep.gps_ns > t_max):
            continue
        times.append(ep.gps_ns)
        for o in ep.observations:
            for letter, attr in _ATTR.items():
                v = getattr(o, attr)
                if not math.isnan(v):
                    key = (ep.gps_ns, o.sat_id, letter + o.signal)
                    assert key not in values, f"duplicate {key}"
                    values[key] = v
                    if letter == "L":
                        slips[key] = o.cycle_slip
    return values, slips, times


def _compare(ours: tuple[dict[Key, float], dict[Key, bool], list[int]],
             theirs: tuple[dict[Key, float], dict[Key, bool], list[int]]) -> None:
    our_values, our_slips, our_times = ours
    their_values, their_slips, their_times = theirs
    assert our_times == their_times
    assert our_values.keys() == their_values.keys()
    keys = sorted(our_values)
    a = np.array([our_values[k] for k in keys])
    b = np.array([their_values[k] for k in keys])
    # Values are written with 3 decimals; both readers parse the same text.
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)
    assert their_slips.keys() <= our_slips.keys()
    assert {k: our_slips[k] for k in their_slips} == their_slips


OBS_FILES = [
    "demo.10o", "demo3.10o", "minimal2.10o", "minimal3.10o", "rinex2onesat.10o", "14601736.18o",
    "default_time_system3.10o", "wrong_obs2_count.10o", "junk_time_obs3.10o",
    "ab430140.18o.zip", "ac660270.18o.Z", "P43300USA_R_20190012056_17M_15S_MO.crx",
]


@pytest.mark.parametrize("name", OBS_FILES)
def test_obs_matches_georinex(shared_data: Path, name: str) -> None:
    path = shared_data / "rinex" / name
    ds = _load(path, useindicators=True)
    rinex2 = float(ds.attrs["version"]) < 3
    _compare(_our_table(path), _oracle_table(ds, rinex2))


def test_glonass_time_system_obs_matches_georinex(shared_data: Path) -> None:
    """A GLONASS RINEX 2 file without time system: GLO (UTC) tags, +15 leap seconds in 2010."""
    path = shared_data / "rinex" / "default_time_system2.10o"
    ds = _load(path, useindicators=True)
    assert ds.attrs["time_system"] == "GLO"
    ours = _our_table(path, systems=[GnssSystem.GLONASS])
    _compare(ours, _oracle_table(ds, rinex2=True))
    assert ours[2] == [to_gps_ns(2010, 3, 5, 0, 0, 30 * NS_PER_S, "GPS") + 15 * NS_PER_S]


@pytest.mark.parametrize("name", ["base.obs", "rover.obs"])
def test_static_pair_matches_georinex(shared_data: Path, name: str) -> None:
    path = shared_data / "static_pair" / name
    ds = _load(path, useindicators=True, tlim=("2024-06-24T08:22:00", "2024-06-24T08:22:20"))
    t0 = to_gps_ns(2024, 6, 24, 8, 22, 0, "GPS")
    _compare(_our_table(path, t0, t0 + 20 * NS_PER_S), _oracle_table(ds, rinex2=False))


NAV_FIELDS = {
    "SVclockBias": "af0_s", "SVclockDrift": "af1_sps", "SVclockDriftRate": "af2_sps2",
    "IODE": "iode", "Crs": "crs_m", "DeltaN": "delta_n_radps", "M0": "m0_rad", "Cuc": "cuc_rad",
    "Eccentricity": "eccentricity", "Cus": "cus_rad", "sqrtA": "sqrt_a_sqrtm", "Toe": "toe_s",
    "Cic": "cic_rad", "Omega0": "omega0_rad", "Cis": "cis_rad", "Io": "i0_rad", "Crc": "crc_m",
    "omega": "omega_rad", "OmegaDot": "omega_dot_radps", "IDOT": "idot_radps", "GPSWeek": "week",
    "SVacc": "ura_m", "health": "health", "TGD": "tgd_s", "IODC": "iodc",
}

NAV_FILES = [
    ("rinex", "demo.10n", 2), ("rinex", "minimal2.10n", 1), ("rinex", "ab422100.18n", 206),
    ("rinex", "14601736.18n", 7), ("rinex", "BRDM00DLR_R_20130010000_01D_MN.rnx", 4),
    ("rinex", "demo_nav3.17n", 4), ("rinex", "spare_filled_nav3.rnx", 4),
    ("static_pair", "base.nav", 13),
]


@pytest.mark.parametrize(("folder", "name", "count"), NAV_FILES)
def test_nav_matches_georinex(shared_data: Path, folder: str, name: str, count: int) -> None:
    path = shared_data / folder / name
    ephemerides = read_nav_file(path).ephemerides
    assert len(ephemerides) == count
    ds = _load(path, use="G")
    times = dict(zip(_gps_ns_of(ds.time.values, "GPS"), range(ds.sizes["time"]), strict=True))
    sats = [str(s).replace(" ", "0") for s in ds.sv.values]
    found = set()
    for eph in ephemerides:
        i = times[eph.toc_gps_ns]
        j = sats.index(f"G{eph.prn:02d}")
        found.add((i, j))
        for their_name, our_name in NAV_FIELDS.items():
            theirs = float(ds[their_name].values[i, j])
            assert getattr(eph, our_name) == theirs, (name, eph.prn, their_name)
        fit = float(ds["FitIntvl"].values[i, j])
        assert eph.fit_interval_h == (4.0 if math.isnan(fit) or fit == 0 else 6.0 if fit == 1 else fit)
        tx = float(ds["TransTime"].values[i, j])
        assert eph.transmission_tow_s == (-1.0 if math.isnan(tx) or tx >= 9e8 else tx)
    # Every GPS record georinex holds was read by us.
    present = {(i, j) for i in range(ds.sizes["time"]) for j in range(len(sats))
               if not math.isnan(float(ds["sqrtA"].values[i, j]))}
    assert present == found


def test_lli_where_georinex_has_none(shared_data: Path) -> None:
    """georinex drops the L5I LLI column of the .crx file; the crx2rnx text of epoch 20:57:00 reads
    'S35  38000353.933 7 199693217.09717 ... 149121461.53817': LLI 1 on L1C and on L5I."""
    path = shared_data / "rinex" / "P43300USA_R_20190012056_17M_15S_MO.crx"
    t = to_gps_ns(2019, 1, 1, 20, 57, 0, "GPS")
    epoch = next(e for e in read_obs(path) if e.gps_ns == t)
    s35 = {o.signal: o for o in epoch.observations if o.sat_id == "S35"}
    assert s35["1C"].carrier_phase_cycles == 199693217.097 and s35["1C"].cycle_slip
    assert s35["5I"].carrier_phase_cycles == 149121461.538 and s35["5I"].cycle_slip
