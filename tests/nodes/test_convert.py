"""Core types <-> ROS messages: every field survives, missing values stay missing."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from insgps_ros.io.daq.tagger import TaggedBlock
from insgps_ros.io.gnss_files import load_gps_ephemerides
from insgps_ros.nav.gnss.types import (
    AntennaHeading,
    GnssSystem,
    ObservationEpoch,
    ReceiverRole,
    SignalObservation,
)
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing import ClockStatus
from insgps_ros.nav.timing.discipline import ClockEstimate
from insgps_ros.nodes import convert

LEAP = 18
T0 = 2320 * 604_800 * NS_PER_S + 123_456_789


def _through_cdr(msg: object) -> object:
    return deserialize_message(serialize_message(msg), type(msg))


def test_stamp_is_utc_of_gps_time() -> None:
    t = convert.stamp(T0, LEAP)
    assert convert.gps_ns_of(t, LEAP) == T0
    # 1980-01-06 GPS epoch = Unix 315964800 s; UTC is 18 s behind GPS.
    assert t.sec == T0 // NS_PER_S + 315_964_800 - LEAP and t.nanosec == 123_456_789


def test_clock_model_round_trip_keeps_the_model() -> None:
    cov = np.array([[400.0, 3.0], [3.0, 9.0]])
    est = ClockEstimate(5_000_000_000, 1_400_000_000 * NS_PER_S, 0.25, -99_987.5, cov, 1.0, 4.0)
    counts = {"pps_accepted": 7, "pps_missed": 2}
    msg = _through_cdr(convert.clock_model(est, ClockStatus.HOLDOVER, counts, LEAP))
    back = convert.clock_estimate(msg)
    for local in (5_000_000_000, 65_000_000_000):
        assert abs(back.gps_ns(local) - est.gps_ns(local)) <= 1
        assert back.sigma_ns(local) == pytest.approx(est.sigma_ns(local))
    assert msg.status == msg.STATUS_HOLDOVER and msg.pps_count == 7 and msg.pps_missed == 2  # type: ignore[attr-defined]


def test_raw_imu_block_round_trip() -> None:
    samples = np.arange(64 * 7, dtype=np.float64).reshape(64, 7) * 1e-3
    times = T0 + np.arange(64) * 1_562_345
    block = TaggedBlock(3, 192, int(times[0]), times, samples, 2 | 4, 5, 12.5)
    msg = _through_cdr(convert.raw_imu_block(block, 640.0, LEAP))
    t, s = convert.raw_imu_samples(msg)
    np.testing.assert_array_equal(s, samples)
    np.testing.assert_array_equal(t, times)
    assert (msg.sequence, msg.first_sample_index, msg.lost_samples, msg.status) == (3, 192, 5, 6)  # type: ignore[attr-defined]
    uniform = dataclasses.replace(block, sample_gps_ns=None)
    t2, _ = convert.raw_imu_samples(_through_cdr(convert.raw_imu_block(uniform, 640.0, LEAP)))
    assert (np.diff(t2) == 1_562_500).all() and t2[0] == times[0]


def test_observation_epoch_round_trip_keeps_nan_as_missing() -> None:
    obs = [SignalObservation(GnssSystem.GPS, 5, "1C", 2.1e7, 1.1e8, -1234.5, 45.0, 12.0, 1575.42e6, False,
                             True, 0.3, 0.01, 0.05),
           SignalObservation(GnssSystem.GALILEO, 11, "1X", 2.3e7, math.nan, math.nan, 38.0, 0.0, 1575.42e6,
                             True, False)]
    epoch = ObservationEpoch(T0, obs, "rover", ReceiverRole.MASTER, 0, 1e-4, True, np.array([1.0, 2.0, 3.0]))
    back = convert.observation_epoch_core(_through_cdr(convert.observation_epoch(epoch, LEAP)))
    assert back.gps_ns == T0 and back.role is ReceiverRole.MASTER and back.receiver_id == "rover"
    np.testing.assert_array_equal(back.station_position_e_m, [1.0, 2.0, 3.0])
    a, b = back.observations
    assert (a.pseudorange_m, a.carrier_phase_cycles, a.doppler_hz) == (2.1e7, 1.1e8, -1234.5)
    assert a.doppler_sigma_hz == pytest.approx(0.05) and not a.cycle_slip and a.half_cycle_resolved
    assert math.isnan(b.carrier_phase_cycles) and math.isnan(b.doppler_hz) and b.cycle_slip
    assert not b.half_cycle_resolved and math.isnan(b.pseudorange_sigma_m)


def test_ephemerides_of_a_real_nav_file_round_trip(shared_data: Path) -> None:
    ephemerides = load_gps_ephemerides(shared_data / "static_pair" / "base.nav")
    assert ephemerides
    for eph in ephemerides[:20]:
        assert convert.gps_ephemeris_core(_through_cdr(convert.gps_ephemeris(eph, T0, LEAP))) == eph


def test_heading_round_trip() -> None:
    h = AntennaHeading(T0, 1.2, math.nan, 0.01, math.nan, 1.5, (1.0, 1.1, 0.0), True, "mb")
    back = convert.dual_antenna_heading_core(_through_cdr(convert.dual_antenna_heading(h, LEAP)))
    assert back.heading_rad == 1.2 and math.isnan(back.pitch_rad) and back.carrier_fixed
    assert back.heading_sigma_rad == 0.01 and back.baseline_enu_m == (1.0, 1.1, 0.0)


def test_every_systems_ephemeris_round_trips_through_its_message(shared_data: Path) -> None:
    """Galileo I/NAV and F/NAV, BeiDou (KeplerEphemeris) and GLONASS (GlonassEphemeris) of real
    navigation files through CDR and back: equal to what was read; GPS stays GpsEphemeris."""
    from insgps_ros.io.rinex import read_nav_file

    static = read_nav_file(shared_data / "static_pair" / "base.nav")
    mixed = read_nav_file(shared_data / "rinex" / "BRDM00DLR_R_20130010000_01D_MN.rnx")
    sets = [*static.all_ephemerides, *static.galileo_fnav, *mixed.all_ephemerides]
    seen: dict[str, int] = {}
    for eph in sets:
        msg = convert.ephemeris_message(eph, T0, LEAP)
        kind = type(msg).__name__
        back = _through_cdr(msg)
        if kind == "GpsEphemeris":
            assert eph.system is GnssSystem.GPS
            core = convert.gps_ephemeris_core(back)
        elif kind == "KeplerEphemeris":
            core = convert.kepler_ephemeris_core(back)
        else:
            core = convert.glonass_ephemeris_core(back)
        assert core == eph, (kind, eph)
        label = f"{kind}:{eph.system.name}:{getattr(eph, 'nav_message', '')}"
        seen[label] = seen.get(label, 0) + 1
    assert {"KeplerEphemeris:GALILEO:", "KeplerEphemeris:GALILEO:F/NAV", "KeplerEphemeris:BEIDOU:",
            "GlonassEphemeris:GLONASS:", "GpsEphemeris:GPS:"} <= set(seen), seen


def test_kepler_message_refuses_gps_and_unknown_systems(shared_data: Path) -> None:
    eph = load_gps_ephemerides(shared_data / "static_pair" / "base.nav")[0]
    with pytest.raises(ValueError, match="GpsEphemeris"):
        convert.kepler_ephemeris(eph, T0, LEAP)
    msg = convert.kepler_ephemeris(dataclasses.replace(eph, system=GnssSystem.GALILEO), T0, LEAP)
    msg.system = int(GnssSystem.QZSS)
    with pytest.raises(ValueError, match="QZSS"):
        convert.kepler_ephemeris_core(msg)
