"""Behaviour of the observation readers on synthetic files: epoch flags, LLI, scale factors,
RINEX 2 layout and code mapping, damaged records, exact time tags, compression, streaming."""

from __future__ import annotations

import bz2
import datetime as dt
import gzip
import io
import math
import subprocess
import tracemalloc
import zipfile
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from insgps_ros.io.errors import DataError
from insgps_ros.io.rinex import read_nav, read_obs, read_obs_header
from insgps_ros.io.rinex import source as rinex_source
from insgps_ros.io.rinex.codes import carrier_frequency_hz, rinex2_to_rinex3
from insgps_ros.io.rinex.timesys import seconds_text_to_ns, to_gps_ns
from insgps_ros.nav.gnss.types import GPS_L1_HZ, GPS_L2_HZ, GnssSystem
from insgps_ros.nav.gpstime import NS_PER_S, from_week_tow, leap_seconds_at

from .synth import epoch2, epoch3, field, hdr, obs2_header, obs3_header, sat_lines2

T0 = to_gps_ns(2024, 6, 24, 8, 20, 0, "GPS")
GPS4 = {"G": ["C1C", "L1C", "D1C", "S1C"]}


def write(tmp_path: Path, lines: list[str], name: str = "x.24o") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def sat3(prn: int, pr: float, lli: int | None = None, system: str = "G") -> str:
    return f"{system}{prn:02d}" + field(pr) + field(pr / 0.19, lli, 7) + field(-1234.5) + field(45.25)


# --- time tags ------------------------------------------------------------------------------------
@given(st.integers(min_value=0, max_value=60 * 10_000_000 - 1))
def test_seconds_with_seven_decimals_are_exact(tenths_of_us: int) -> None:
    text = f"{tenths_of_us // 10_000_000}.{tenths_of_us % 10_000_000:07d}"
    assert seconds_text_to_ns(text.rjust(11)) == tenths_of_us * 100
    # The float route the reader avoids is not exact for every such value:
    assert Fraction(text) * NS_PER_S == tenths_of_us * 100


@given(st.datetimes(min_value=dt.datetime(1980, 1, 6), max_value=dt.datetime(2099, 12, 31)))
def test_calendar_to_gps_ns_matches_week_and_tow(t: dt.datetime) -> None:
    delta = t - dt.datetime(1980, 1, 6)
    week, rem = divmod(delta.days, 7)
    tow_us = (rem * 86400 + delta.seconds) * 1_000_000 + delta.microseconds
    sec_ns = (t.second * 1_000_000 + t.microsecond) * 1000
    assert to_gps_ns(t.year, t.month, t.day, t.hour, t.minute, sec_ns, "GPS") == (
        from_week_tow(week, 0) + tow_us * 1000)


def test_time_systems() -> None:
    gps = to_gps_ns(2024, 6, 24, 8, 20, 0, "GPS")
    assert to_gps_ns(2024, 6, 24, 8, 20, 0, "BDT") == gps + 14 * NS_PER_S
    assert to_gps_ns(2024, 6, 24, 8, 20, 0, "GLO") == gps + 18 * NS_PER_S
    assert to_gps_ns(2024, 6, 24, 8, 20, 0, "GAL") == gps
    assert leap_seconds_at(dt.date(2016, 12, 31)) == 17 and leap_seconds_at(dt.date(2017, 1, 1)) == 18
    assert leap_seconds_at(dt.date(1980, 1, 6)) == 0
    for bad in ("0 .0000000", "-1.0", "1e3", "", "1.2.3"):
        with pytest.raises(ValueError):
            seconds_text_to_ns(bad)


def test_epoch_time_tag_exact_to_100_ns(tmp_path: Path) -> None:
    lines = [*obs3_header(GPS4), epoch3(59.9999999, 1, minute=20), sat3(5, 2.1e7)]
    (ep,) = read_obs(write(tmp_path, lines))
    assert ep.gps_ns == T0 + 59 * NS_PER_S + 999_999_900


# --- RINEX 3 records ------------------------------------------------------------------------------
def test_rinex3_values_lli_clock_and_frequency(tmp_path: Path) -> None:
    types = {"G": ["C1C", "L1C", "D1C", "S1C"], "R": ["C1C", "L1C", "D1C", "S1C"]}
    extra = [hdr("     1", "RCV CLOCK OFFS APPL"), hdr("  2 R01  1 R02 -4", "GLONASS SLOT / FRQ #")]
    lines = [*obs3_header(types, extra),
             epoch3(0, 3, clock=" 0.000123456789"),
             sat3(5, 2.1e7, lli=1), sat3(7, 2.2e7, lli=2), sat3(2, 2.3e7, lli=0, system="R")]
    reader = read_obs(write(tmp_path, lines))
    (ep,) = reader
    assert ep.receiver_clock_bias_s == 0.000123456789 and ep.clock_bias_applied
    g5 = ep.signals()[5]
    assert (g5.pseudorange_m, g5.carrier_phase_cycles, g5.doppler_hz, g5.cn0_dbhz) == (
        2.1e7, round(2.1e7 / 0.19, 3), -1234.5, 45.25)
    assert g5.cycle_slip and g5.half_cycle_resolved and g5.frequency_hz == GPS_L1_HZ
    g7 = ep.signals()[7]
    assert not g7.cycle_slip and not g7.half_cycle_resolved
    r2 = ep.signals(GnssSystem.GLONASS)[2]
    assert r2.frequency_hz == 1602.0e6 - 4 * 0.5625e6
    assert reader.stats.total_skipped == 0


def test_scale_factor_divides_values(tmp_path: Path) -> None:
    extra = [hdr("G   10  2 C1C D1C", "SYS / SCALE FACTOR")]
    lines = [*obs3_header(GPS4, extra), epoch3(0, 1), sat3(5, 2.1e8)]
    (ep,) = read_obs(write(tmp_path, lines))
    g5 = ep.signals()[5]
    assert g5.pseudorange_m == pytest.approx(2.1e7) and g5.doppler_hz == pytest.approx(-123.45)
    assert g5.carrier_phase_cycles == round(2.1e8 / 0.19, 3)   # not in the list: factor 1


def test_epoch_flags_rinex3(tmp_path: Path) -> None:
    """1: yielded, carriers slipped; 4: new types from then on; 6: read past; 5: event kept."""
    lines = [
        *obs3_header(GPS4),
        epoch3(0, 1), sat3(5, 2.1e7),
        epoch3(1, 1, flag=1), sat3(5, 2.1e7),
        epoch3(2, 2, flag=4),
        hdr("G    2 C1C S1C", "SYS / # / OBS TYPES"), hdr("NEW TYPES", "COMMENT"),
        epoch3(3, 1), "G05" + field(2.0e7) + field(40.0),
        epoch3(3, 1, flag=6), "G05" + field(2.0e7) + field(40.0),
        epoch3(4, 0, flag=5),
        epoch3(5, 1), "G05" + field(2.0e7) + field(41.0),
    ]
    reader = read_obs(write(tmp_path, lines))
    epochs = list(reader)
    assert [(e.gps_ns - T0) // NS_PER_S for e in epochs] == [0, 1, 3, 5]
    assert [e.epoch_flag for e in epochs] == [0, 1, 0, 0]
    assert not epochs[0].signals()[5].cycle_slip and epochs[1].signals()[5].cycle_slip
    after = epochs[2].signals()[5]
    assert after.pseudorange_m == 2.0e7 and after.cn0_dbhz == 40.0 and math.isnan(after.doppler_hz)
    assert [(e.flag, e.gps_ns) for e in reader.events] == [(4, T0 + 2 * NS_PER_S),
                                                           (5, T0 + 4 * NS_PER_S)]
    assert reader.header.obs_types["G"] == ["C1C", "S1C"]
    assert dict(reader.stats.ignored) == {"epoch flag 6 cycle-slip records": 1}
    assert reader.stats.total_skipped == 0


def test_damaged_rinex3_records_are_counted_and_good_data_kept(tmp_path: Path) -> None:
    bad_value = sat3(9, 2.1e7)
    bad_value = bad_value[:3 + 16] + "  12x45.678   " + bad_value[3 + 30:]
    lines = [
        *obs3_header(GPS4),
        epoch3(0, 3), sat3(5, 2.1e7), sat3(6, 2.2e7),       # announces 3, holds 2
        epoch3(1, 2), sat3(5, 2.1e7), bad_value,
        "garbage between epochs",
        "> 2024 06 24 08 20  x.0000000  0  1", sat3(5, 2.1e7),
        epoch3(3, 3), sat3(5, 2.1e7), "Q05" + field(1.0), "5?" + field(1.0),
        epoch3(4, 2), sat3(5, 2.1e7),                      # file ends inside the record
    ]
    path = write(tmp_path, lines)
    reader = read_obs(path)
    epochs = list(reader)
    assert [(e.gps_ns - T0) // NS_PER_S for e in epochs] == [0, 1, 3, 4]
    assert [sorted(e.signals()) for e in epochs] == [[5, 6], [5, 9], [5], [5]]
    assert math.isnan(epochs[1].signals()[9].carrier_phase_cycles)
    assert epochs[1].signals()[9].pseudorange_m == 2.1e7
    assert dict(reader.stats.skipped) == {
        "epoch record has fewer lines than announced": 1, "line outside an epoch record": 1,
        "unreadable observation value": 1, "unreadable epoch line": 1,
        "unreadable satellite id": 1, "file ends inside an epoch record": 1,
        "satellite of a system without observation types": 1}
    header_lines = len(obs3_header(GPS4))
    assert reader.stats.first_line["line outside an epoch record"] == header_lines + 7
    assert reader.stats.first_line["unreadable epoch line"] == header_lines + 8
    with pytest.raises(DataError, match=rf"{path.name}:{header_lines + 1}: epoch record has fewer"):
        list(read_obs(path, strict=True))


def test_bad_headers_are_refused_with_file_and_line(tmp_path: Path) -> None:
    lines = obs3_header({"G": ["C1C", "L1C"]})
    lines[3] = hdr("G    4 C1C L1C", "SYS / # / OBS TYPES")
    with pytest.raises(DataError, match=r"x\.24o:4: SYS / # / OBS TYPES \(G\): declares 4 types but "
                                        r"lists only 2"):
        read_obs(write(tmp_path, lines))
    with pytest.raises(DataError, match=r"y\.24o:5: file ends inside the header"):
        read_obs(write(tmp_path, obs3_header(GPS4)[:-1], "y.24o"))
    with pytest.raises(DataError, match=r"z\.24o: empty file"):
        read_obs(write(tmp_path, ["", "  "], "z.24o"))
    lines = obs3_header(GPS4)
    lines[0] = hdr("     4.01           OBSERVATION DATA    M", "RINEX VERSION / TYPE")
    with pytest.raises(DataError, match=r"v4\.24o:1: RINEX observation version 4\.01 not supported"):
        read_obs(write(tmp_path, lines, "v4.24o"))


# --- RINEX 2 records ------------------------------------------------------------------------------
TYPES2 = ["C1", "P1", "L1", "D1", "S1", "P2", "L2", "S2"]   # 2 lines per satellite


def sat2(pr: float, lli: int = 0) -> list[str]:
    values = [pr, pr + 1.5, pr / 0.19, -321.25, 44.0, pr + 3.0, pr / 0.244, 30.0]
    return sat_lines2([field(v, lli if t[0] == "L" else None, 8)
                       for v, t in zip(values, TYPES2, strict=True)])


def test_rinex2_layout_mapping_and_continuation(tmp_path: Path) -> None:
    sats = [f"G{p:02d}" for p in range(1, 13)] + [" 13", "R 1"]
    extra = [hdr("     1     1", "WAVELENGTH FACT L1/2"),
             hdr("     1     2     1   G03", "WAVELENGTH FACT L1/2")]
    lines = obs2_header(TYPES2, "M", extra) + epoch2(0.0, sats, clock=-0.000012345)
    for i, _ in enumerate(sats):
        lines += sat2(2.0e7 + i, lli=1 if i == 1 else 0)
    reader = read_obs(write(tmp_path, lines, "m.10o"))
    (ep,) = reader
    assert reader.stats.total_skipped == 0
    assert ep.receiver_clock_bias_s == -0.000012345
    assert sorted({o.sat_id for o in ep.observations}) == [f"G{p:02d}" for p in range(1, 14)] + ["R01"]
    g1 = {o.signal: o for o in ep.observations if o.sat_id == "G01"}
    assert set(g1) == {"1C", "1W", "2W"}
    assert (g1["1C"].pseudorange_m, g1["1C"].doppler_hz, g1["1C"].cn0_dbhz) == (2.0e7, -321.25, 44.0)
    assert g1["1W"].pseudorange_m == 2.0e7 + 1.5 and math.isnan(g1["1W"].carrier_phase_cycles)
    assert g1["2W"].pseudorange_m == 2.0e7 + 3.0 and g1["2W"].frequency_hz == GPS_L2_HZ
    assert g1["2W"].cn0_dbhz == 30.0
    g2 = ep.signals()[2]
    assert g2.cycle_slip and not ep.signals()[1].cycle_slip
    g3_l2 = next(o for o in ep.observations if o.sat_id == "G03" and o.signal == "2W")
    assert not g3_l2.half_cycle_resolved and ep.signals()[3].half_cycle_resolved
    assert ep.signals()[13].pseudorange_m == 2.0e7 + 12   # blank system letter = GPS
    r1 = ep.signals(GnssSystem.GLONASS)
    assert set(r1) == {1} and {o.signal for o in ep.observations if o.sat_id == "R01"} == {"1C", "1P", "2P"}


def test_rinex2_code_table() -> None:
    assert [rinex2_to_rinex3(t, "G") for t in ("C1", "P1", "L1", "D1", "S1", "C2", "P2", "L2", "C5")] == [
        "C1C", "C1W", "L1C", "D1C", "S1C", "C2X", "C2W", "L2W", "C5X"]
    assert rinex2_to_rinex3("P2", "R") == "C2P" and rinex2_to_rinex3("L8", "E") == "L8X"
    assert rinex2_to_rinex3("C6", "G") is None
    assert carrier_frequency_hz("R", "2P", glonass_k=None) != carrier_frequency_hz("R", "2P", 0)


def test_rinex2_flags_types_change_and_resync(tmp_path: Path) -> None:
    lines = obs2_header(TYPES2) + epoch2(0.0, ["G05"]) + sat2(2.0e7)
    lines += epoch2(30.0, ["G05"], flag=1) + sat2(2.0e7)
    lines += [" 10  3  5  0  1  0.0000000  3  2",
              hdr("     2    C1    S1", "# / TYPES OF OBSERV"),
              hdr("  4000000.0000  5000000.0000  6000000.0000", "APPROX POSITION XYZ")]
    lines += [*epoch2(30.0, ["G05"], minute=1), field(2.1e7) + field(40.0)]
    lines += ["this is not an epoch line", "nor this one"]
    lines += [*epoch2(0.0, ["G05"], minute=2, flag=6), field(2.1e7) + field(40.0)]
    lines += [*epoch2(30.0, ["G05"], minute=2), field(2.2e7) + field(41.0)]
    reader = read_obs(write(tmp_path, lines, "f.10o"))
    epochs = list(reader)
    t0 = to_gps_ns(2010, 3, 5, 0, 0, 0, "GPS")
    assert [(e.gps_ns - t0) // NS_PER_S for e in epochs] == [0, 30, 90, 150]
    assert epochs[1].epoch_flag == 1 and epochs[1].signals()[5].cycle_slip
    assert epochs[2].signals()[5].pseudorange_m == 2.1e7 and epochs[3].signals()[5].cn0_dbhz == 41.0
    assert reader.header.approx_position_e_m is not None
    assert list(reader.header.approx_position_e_m) == [4e6, 5e6, 6e6]
    assert [(e.flag, e.gps_ns) for e in reader.events] == [(3, t0 + 60 * NS_PER_S)]
    assert dict(reader.stats.skipped) == {"unreadable lines where an epoch record must start": 1}
    assert dict(reader.stats.ignored) == {"epoch flag 6 cycle-slip records": 1}


# --- compression, streaming -----------------------------------------------------------------------
def test_compressed_copies_read_the_same(tmp_path: Path, shared_data: Path) -> None:
    plain = shared_data / "rinex" / "demo3.10o"
    data = plain.read_bytes()
    (tmp_path / "a.gz").write_bytes(gzip.compress(data))
    (tmp_path / "b.bz2").write_bytes(bz2.compress(data))
    with zipfile.ZipFile(tmp_path / "c.zip", "w") as z:
        z.writestr("demo3.10o", data)
    want = [(e.gps_ns, e.observations) for e in read_obs(plain)]
    for name in ("a.gz", "b.bz2", "c.zip"):
        assert [(e.gps_ns, e.observations) for e in read_obs(tmp_path / name)] == want
    with zipfile.ZipFile(tmp_path / "two.zip", "w") as z:
        z.writestr("one.10o", data)
        z.writestr("two.10o", data)
    with pytest.raises(DataError, match=r"two\.zip: zip archive holds 2 files"):
        read_obs(tmp_path / "two.zip")
    (tmp_path / "cut.gz").write_bytes(gzip.compress(data * 20)[:3000])
    with pytest.raises(DataError, match=r"cut\.gz: cannot read"):
        list(read_obs(tmp_path / "cut.gz"))


def test_hatanaka_child_is_ended_when_reading_stops_early(shared_data: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    started: list[subprocess.Popen[Any]] = []
    real_popen = subprocess.Popen

    def spy(*args: Any, **kwargs: Any) -> subprocess.Popen[Any]:
        proc = real_popen(*args, **kwargs)
        started.append(proc)
        return proc

    monkeypatch.setattr(rinex_source.subprocess, "Popen", spy)
    reader = read_obs(shared_data / "rinex" / "P43300USA_R_20190012056_17M_15S_MO.crx")
    first = next(reader)
    assert first.gps_ns == to_gps_ns(2019, 1, 1, 20, 56, 45 * NS_PER_S, "GPS")
    assert started and started[-1].returncode is None   # still streaming
    reader.close()
    assert all(p.returncode is not None for p in started)
    assert read_obs_header(shared_data / "rinex" / "P43300USA_R_20190012056_17M_15S_MO.crx").version == 3.03


def _big_file(path: Path, n_epochs: int) -> Path:
    with path.open("w") as f:
        f.write("\n".join(obs3_header(GPS4)) + "\n")
        body = "\n".join(sat3(p, 2.0e7 + p) for p in range(1, 9)) + "\n"
        for i in range(n_epochs):
            sec = i % 60
            minute = 20 + (i // 60) % 40
            hour = 8 + i // 2400
            f.write(f"> 2024 06 24 {hour:02d} {minute:02d}{sec:11.7f}  0  8\n")
            f.write(body)
    return path


def test_reading_is_streamed_in_constant_memory(tmp_path: Path) -> None:
    """Peak memory while iterating does not grow with the file: 10x the epochs, about the same peak."""
    peaks = []
    for n in (500, 5000):
        path = _big_file(tmp_path / f"big{n}.24o", n)
        tracemalloc.start()
        count = sum(1 for _ in read_obs(path))
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert count == n
    assert path.stat().st_size > 2_500_000
    assert peaks[1] < 1.5 * peaks[0] + 200_000, peaks


class _ForwardOnly(io.RawIOBase):
    """A pipe-like stream: read(n) only, no seek, no name."""

    def __init__(self, data: bytes) -> None:
        self._data = io.BytesIO(data)

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        chunk = self._data.read(min(len(buffer), 700))   # short reads, like a pipe
        buffer[:len(chunk)] = chunk
        return len(chunk)

    def seekable(self) -> bool:
        return False


def test_byte_streams_read_like_files(shared_data: Path) -> None:
    rinex = shared_data / "rinex"
    for name in ("demo3.10o", "demo.10o", "ab430140.18o.zip", "ac660270.18o.Z",
                 "P43300USA_R_20190012056_17M_15S_MO.crx"):
        want = [(e.gps_ns, e.observations) for e in read_obs(rinex / name)]
        data = (rinex / name).read_bytes()
        streams = [_ForwardOnly(data)]
        if not name.endswith((".zip", ".Z")):   # one compression layer: .crx.gz yes, .zip.gz no
            streams.append(_ForwardOnly(gzip.compress(data)))
        for stream in streams:
            reader = read_obs(stream)   # type: ignore[arg-type]
            assert reader.name == "<_ForwardOnly stream>"
            assert [(e.gps_ns, e.observations) for e in reader] == want, name
    with (rinex / "demo.10n").open("rb") as f:
        assert len(read_nav(f)) == 2
    bad = _ForwardOnly(b"garbage\n")
    with pytest.raises(DataError, match=r"<_ForwardOnly stream>:1: not a RINEX file"):
        read_obs(bad)   # type: ignore[arg-type]


def test_rinex2_types_continued_on_a_second_line(tmp_path: Path) -> None:
    types = ["C1", "P1", "L1", "D1", "S1", "C2", "P2", "L2", "D2", "S2", "C5"]
    lines = obs2_header(types) + epoch2(0.0, ["G05"]) + sat_lines2(
        [field(float(i + 1)) for i in range(len(types))])
    reader = read_obs(write(tmp_path, lines, "t.10o"))
    assert reader.header.obs_types_rinex2 == types
    (ep,) = reader
    by_signal = {o.signal: o for o in ep.observations}
    assert by_signal["2X"].pseudorange_m == 6.0 and by_signal["5X"].pseudorange_m == 11.0
    assert by_signal["2W"].doppler_hz == 9.0
