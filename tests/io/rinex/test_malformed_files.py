"""The deliberately malformed files of ../shared/data/rinex: the exact behaviour for each."""

from __future__ import annotations

from pathlib import Path

import pytest

from insgps_ros.io.errors import DataError
from insgps_ros.io.rinex import read_nav_file, read_obs, read_obs_header
from insgps_ros.io.rinex.timesys import to_gps_ns
from insgps_ros.nav.gnss.types import GnssSystem
from insgps_ros.nav.gpstime import NS_PER_S


def _t(second: int) -> int:
    """2010-03-05 00:00 GPST + seconds (the test files' day)."""
    return to_gps_ns(2010, 3, 5, 0, 0, 0, "GPS") + second * NS_PER_S


@pytest.mark.parametrize("name", ["blank.10o", "blank1st.10o", "blank3.10o", "blank3_1st.10o"])
def test_blank_obs_files_have_a_header_and_no_epochs(shared_data: Path, name: str) -> None:
    """Header only (blank1st*: a blank line before it, skipped); a blank line after END OF HEADER
    is not data. Zero epochs, nothing counted as bad."""
    reader = read_obs(shared_data / "rinex" / name)
    assert list(reader) == []
    assert reader.stats.total_skipped == 0
    assert reader.header.first_obs_gps_ns == _t(0)
    assert reader.header.version == (3.01 if "3" in name else 2.11)
    expected_ignored = {} if "1st" in name else {"blank line": 1}
    assert dict(reader.stats.ignored) == expected_ignored


@pytest.mark.parametrize("name", ["blank.10n", "blank1st.10n", "blank3.10n", "blank3_1st.10n"])
def test_blank_nav_files_have_no_ephemerides(shared_data: Path, name: str) -> None:
    result = read_nav_file(shared_data / "rinex" / name)
    assert result.ephemerides == []
    assert result.stats.total_skipped == 0


def test_badtime_epoch_is_skipped_and_the_next_one_read(shared_data: Path) -> None:
    """badtime.10o: the first epoch's seconds read '0 .0000000' (line 5). Its flag, satellite count
    and list are readable, so that record (8 satellites x 2 lines) is skipped and counted, and the
    epoch at 00:01:00 is read. The header's TIME OF FIRST OBS has the same defect: left unset,
    with a warning naming file and line 3."""
    path = shared_data / "rinex" / "badtime.10o"
    reader = read_obs(path)
    epochs = list(reader)
    assert [e.gps_ns for e in epochs] == [_t(60)]
    assert {o.sat_id for o in epochs[0].observations} == {"G13"}
    assert epochs[0].signals(GnssSystem.GPS, "1C")[13].pseudorange_m == 24799318.768
    assert dict(reader.stats.skipped) == {"unreadable epoch time": 1}
    assert reader.stats.first_line == {"unreadable epoch time": 5}
    assert reader.header.first_obs_gps_ns is None
    assert len(reader.header.warnings) == 1 and f"{path}:3:" in reader.header.warnings[0]
    with pytest.raises(DataError, match=r"badtime\.10o:5: unreadable epoch time"):
        list(read_obs(path, strict=True))


def test_junk_epoch_line_in_rinex3_is_skipped(shared_data: Path) -> None:
    """junk_time_obs3.10o: line 10 is '> 23 29'. It is skipped up to the next '>' line; the epochs at
    00:00:30 and 00:01:30 are read whole (the same times georinex gives)."""
    path = shared_data / "rinex" / "junk_time_obs3.10o"
    reader = read_obs(path)
    epochs = list(reader)
    assert [e.gps_ns for e in epochs] == [_t(30), _t(90)]
    assert [sorted({o.sat_id for o in e.observations}) for e in epochs] == [["G13", "R19"],
                                                                              ["G07", "G32"]]
    assert dict(reader.stats.skipped) == {"unreadable epoch line": 1}
    assert reader.stats.first_line == {"unreadable epoch line": 10}
    with pytest.raises(DataError, match=r"junk_time_obs3\.10o:10: unreadable epoch line"):
        list(read_obs(path, strict=True))


def test_wrong_obs2_count_uses_the_listed_types(shared_data: Path) -> None:
    """wrong_obs2_count.10o declares 6 types and lists 7. The data lines hold 7 fields per satellite,
    so the listed types are used (as georinex does), with a header warning naming line 2."""
    path = shared_data / "rinex" / "wrong_obs2_count.10o"
    reader = read_obs(path)
    epochs = list(reader)
    assert reader.header.obs_types_rinex2 == ["L1", "L2", "P1", "P2", "C1", "S1", "S2"]
    assert len(reader.header.warnings) == 1
    assert f"{path}:2: # / TYPES OF OBSERV: declares 6 types but lists 7" in reader.header.warnings[0]
    g31 = {o.signal: o for o in epochs[0].observations if o.sat_id == "G31"}
    assert g31["2W"].cn0_dbhz == 63.0 and g31["1C"].cn0_dbhz == 72.0
    assert g31["1C"].pseudorange_m == 21752729.338 and g31["1W"].pseudorange_m == 21752728.352
    assert reader.stats.total_skipped == 0


def test_time_systems_of_single_system_files(shared_data: Path) -> None:
    """No time system given: GLONASS file -> GLO (UTC, +15 s in 2010), Galileo file -> GAL (= GPS)."""
    glo = read_obs(shared_data / "rinex" / "default_time_system2.10o")
    gal = read_obs(shared_data / "rinex" / "default_time_system3.10o")
    assert (glo.header.time_system, gal.header.time_system) == ("GLO", "GAL")
    assert [e.gps_ns for e in glo] == [_t(30) + 15 * NS_PER_S]
    assert [e.gps_ns for e in gal] == [_t(30)]


def test_events_in_a_rinex2_file(shared_data: Path) -> None:
    """14601736.18o: flag 2 (start moving antenna, one comment) before the first epoch, flag 3 (new
    site occupation, 5 header records: marker, position, antenna) and flag 2 again."""
    reader = read_obs(shared_data / "rinex" / "14601736.18o")
    assert len(list(reader)) == 3
    assert [(e.flag, len(e.records), e.gps_ns) for e in reader.events] == [(2, 1, None), (3, 5, None),
                                                                            (2, 1, None)]
    assert "*** Start of Occupation ***" in reader.events[1].records[0]
    assert reader.header.marker_name == "st"


def test_not_rinex_and_wrong_kind_are_refused(shared_data: Path) -> None:
    pos = shared_data / "static_pair" / "base_position.txt"
    with pytest.raises(DataError, match=r"base_position\.txt:1: not a RINEX file"):
        read_obs_header(pos)
    with pytest.raises(DataError, match=r"base\.nav:1: not an observation file"):
        read_obs(shared_data / "static_pair" / "base.nav")
    with pytest.raises(DataError, match=r"base\.obs:1: not a navigation file"):
        read_nav_file(shared_data / "static_pair" / "base.obs")


def test_every_shared_rinex_file_is_read_or_refused(shared_data: Path) -> None:
    """Each file of rinex/ and static_pair/ either reads (obs or nav, by its header) or is refused
    with a DataError naming it; the refusals are exactly the two coordinate text files."""
    refused = []
    for path in sorted([*(shared_data / "rinex").iterdir(), *(shared_data / "static_pair").iterdir()]):
        try:
            kind = read_obs_header(path).file_type
        except DataError as err:
            if "not an observation file" in str(err):
                read_nav_file(path)
                continue
            assert str(err).startswith(f"{path}:1: not a RINEX file")
            refused.append(path.name)
            continue
        assert kind == "O"
        list(read_obs(path))
    assert refused == ["base_position.txt", "rover_position.txt"]
