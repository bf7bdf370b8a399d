"""insgps_ros.io.gnss_files: format sniffing by content, and dispatch of the loaders."""

from __future__ import annotations

import shutil
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from insgps_ros.io import gnss_files
from insgps_ros.io.errors import DataError
from insgps_ros.nav.gnss.types import ReceiverRole

SNIFF_CASES = [
    ("rinex/demo.10o", "rinex_obs"), ("rinex/demo3.10o", "rinex_obs"),
    ("rinex/P43300USA_R_20190012056_17M_15S_MO.crx", "rinex_obs"),
    ("rinex/ab430140.18o.zip", "rinex_obs"), ("rinex/ac660270.18o.Z", "rinex_obs"),
    ("rinex/blank1st.10o", "rinex_obs"), ("rinex/demo.10n", "rinex_nav"),
    ("static_pair/base.nav", "rinex_nav"), ("rinex/galileo3.15n", "rinex_nav"),
    ("receivers/ubx/pygpsdata-RXMRAWX.log", "ubx"),
    ("receivers/ubx/ubx_20080526.ubx", "ubx"),            # UBX with much NMEA interleaved
    ("receivers/ubx/pygpsdata-MIXED.log", "ubx"),
    ("receivers/rtcm3/GMSD7_20121014.rtcm3", "rtcm3"),
    ("receivers/rtcm3/pygpsdata-MIXED-RTCM3.log", "rtcm3"),
    ("receivers/nmea/trimble_nmea.log", "nmea"),
    ("static_pair/base_position.txt", "unknown"),
]


@pytest.mark.parametrize(("relpath", "fmt"), SNIFF_CASES)
def test_sniff_format(shared_data: Path, relpath: str, fmt: str) -> None:
    assert gnss_files.sniff_format(shared_data / relpath) == fmt


def test_sniff_ignores_the_extension(shared_data: Path, tmp_path: Path) -> None:
    misnamed = tmp_path / "log.ubx"
    shutil.copy(shared_data / "static_pair" / "base.nav", misnamed)
    assert gnss_files.sniff_format(misnamed) == "rinex_nav"
    assert len(gnss_files.load_gps_ephemerides(misnamed)) == 13
    with pytest.raises(DataError, match=r"missing\.obs: cannot read"):
        gnss_files.sniff_format(tmp_path / "missing.obs")


def test_rinex_loaders(shared_data: Path) -> None:
    epochs = gnss_files.load_observation_epochs(shared_data / "rinex" / "demo3.10o",
                                                ReceiverRole.MASTER, "base")
    first = next(iter(epochs))
    assert first.role == ReceiverRole.MASTER and first.receiver_id == "base"
    pos = gnss_files.load_station_position(shared_data / "rinex" / "demo3.10o")
    assert pos is not None
    np.testing.assert_array_equal(pos, [4789028.4701, 176610.0133, 4195017.0310])
    assert gnss_files.load_station_position(shared_data / "rinex" / "minimal3.10o") is None
    with pytest.raises(DataError, match=r"demo\.10n: format 'rinex_nav' holds no observations"):
        gnss_files.load_observation_epochs(shared_data / "rinex" / "demo.10n", ReceiverRole.REMOTE)
    with pytest.raises(DataError, match=r"trimble_nmea\.log: NMEA holds no GPS ephemerides"):
        gnss_files.load_gps_ephemerides(shared_data / "receivers" / "nmea" / "trimble_nmea.log")


def test_receiver_logs_missing_is_a_clear_error(shared_data: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "insgps_ros.io.receivers.logs", None)   # import fails
    ubx = shared_data / "receivers" / "ubx" / "pygpsdata-RXMRAWX.log"
    with pytest.raises(DataError, match=r"pygpsdata-RXMRAWX\.log: ubx files are not supported yet"):
        gnss_files.load_observation_epochs(ubx, ReceiverRole.REMOTE)
    rtcm = shared_data / "receivers" / "rtcm3" / "GMSD7_20121014.rtcm3"
    with pytest.raises(DataError, match=r"GMSD7_20121014\.rtcm3: rtcm3 files are not supported yet"):
        gnss_files.load_station_position(rtcm)


def test_receiver_logs_are_called_for_ubx_and_rtcm3(shared_data: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[str, Any]] = []
    fake: Any = types.ModuleType("insgps_ros.io.receivers.logs")
    fake.observation_epochs = (
        lambda path, role, rid: calls.append(("obs", (path.name, role, rid))) or iter(()))
    fake.gps_ephemerides = lambda path: calls.append(("eph", path.name)) or []
    fake.station_position = lambda path: calls.append(("pos", path.name)) or None
    monkeypatch.setitem(sys.modules, "insgps_ros.io.receivers.logs", fake)
    ubx = shared_data / "receivers" / "ubx" / "pygpsdata-RXMRAWX.log"
    rtcm = shared_data / "receivers" / "rtcm3" / "GMSD7_20121014.rtcm3"
    assert list(gnss_files.load_observation_epochs(ubx, ReceiverRole.HEADING, "h")) == []
    assert gnss_files.load_gps_ephemerides(rtcm) == []
    assert gnss_files.load_station_position(rtcm) is None
    assert calls == [("obs", (ubx.name, ReceiverRole.HEADING, "h")), ("eph", rtcm.name),
                     ("pos", rtcm.name)]
