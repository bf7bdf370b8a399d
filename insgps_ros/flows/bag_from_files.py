"""The files ``insgps process`` takes, as the bag the live graph would have recorded (``insgps make-bag``).

    insgps make-bag --remote R --nav N [--master M --master-position X,Y,Z] --imu IMU.csv
                    [--heading H.csv] --out BAG [--storage mcap|sqlite3] [--block-samples 64]

Each input becomes the messages its node publishes (:mod:`insgps_ros.nodes.convert`, the one place
fields cross the boundary): IMU samples in ``RawImuBlock`` of ``block_samples`` (engineering units:
rad/s, m/s^2, deg C as the message defines them, or volts as recorded), remote and master epochs as
``ObservationEpoch`` (the master with its station position), every broadcast ephemeris once
(``GpsEphemeris``; Galileo and BeiDou ``KeplerEphemeris``; ``GlonassEphemeris``), headings as
``DualAntennaHeading``, on the topics of
:mod:`insgps_ros.nodes.topics`. Log time is each message's time of validity (UTC, as the graph's
receive time would be, without the latency). An ephemeris is written when a receiver would have
it (:func:`ephemeris_log_ns`): at its transmission time (the RINEX "transmission time of
message"; unknown: half its fit interval before toe, when GPS starts broadcasting a set),
no earlier than the first observation epoch (a receiver already has the sets broadcast before it
starts) and no later than the last one (sets broadcast after the data are written at the end, so
``insgps replay`` has the same sets ``insgps process`` reads from the file, and a live replay
never sees one before it was broadcast). What the sample bag of ``bags/`` is made with until the
live demo records it, and the equivalence test of ``insgps replay`` against ``insgps process``.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from insgps_ros.io import gnss_files
from insgps_ros.io.bags import BagRecorder, RecorderSettings
from insgps_ros.io.errors import DataError
from insgps_ros.io.heading_csv import read_heading_csv
from insgps_ros.io.imu.csv import read_imu_csv
from insgps_ros.io.rinex import read_nav_file
from insgps_ros.nav.gnss.types import (
    AntennaHeading,
    Ephemeris,
    GlonassEphemeris,
    GnssSystem,
    GpsEphemeris,
    ReceiverRole,
)
from insgps_ros.nav.gpstime import NS_PER_S, SECONDS_PER_WEEK, to_unix_ns

_SYSTEMS_WITH_MESSAGE = (GnssSystem.GPS, GnssSystem.GALILEO, GnssSystem.BEIDOU, GnssSystem.GLONASS)


@dataclass
class MadeBag:
    path: Path
    counts: dict[str, int]
    start_ns: int
    end_ns: int


def ephemeris_log_ns(eph: Ephemeris, first_ns: int, last_ns: int) -> int:
    """GPS time at which a receiver has ``eph`` (module docstring), inside [first_ns, last_ns]
    (GLONASS: its message frame time when known)."""
    toe_ns = eph.toe_gps_ns
    if isinstance(eph, GlonassEphemeris):
        tx_ns = (eph.transmission_gps_ns if eph.transmission_gps_ns >= 0
                 else toe_ns - round(eph.fit_interval_h * 3600.0 / 2.0 * NS_PER_S))
    elif eph.transmission_tow_s >= 0.0:
        # the transmission time is a time of week: the week is toe's, folded to within half a week
        dt_s = eph.transmission_tow_s - eph.toe_s
        dt_s -= round(dt_s / SECONDS_PER_WEEK) * SECONDS_PER_WEEK
        tx_ns = toe_ns + round(dt_s * NS_PER_S)
    else:
        tx_ns = toe_ns - round(eph.fit_interval_h * 3600.0 / 2.0 * NS_PER_S)
    return min(max(tx_ns, first_ns), last_ns)


def make_bag(out: Path, remote: Path, nav: Path, imu: Path, master: Path | None = None,
             master_pos_e: tuple[float, float, float] | None = None, heading: Path | None = None,
             storage: str = "mcap", block_samples: int = 64, compress: bool = False) -> MadeBag:
    from rclpy.serialization import serialize_message

    from insgps_ros.io.daq.tagger import TaggedBlock
    from insgps_ros.nodes import convert, topics

    if block_samples < 1:
        raise DataError(f"--block-samples {block_samples}: at least 1")
    # every system with a message: GPS (GpsEphemeris), Galileo I/NAV + F/NAV and BeiDou
    # (KeplerEphemeris), GLONASS (GlonassEphemeris)
    if gnss_files.sniff_format(nav) == "rinex_nav":
        nav_file = read_nav_file(nav)
        ephemerides: list[Ephemeris] = [*nav_file.all_ephemerides, *nav_file.galileo_fnav]
    else:
        ephemerides = list(gnss_files.load_ephemerides(nav))
    ephemerides = [e for e in ephemerides if e.system in _SYSTEMS_WITH_MESSAGE]
    if not any(e.system is GnssSystem.GPS for e in ephemerides):
        raise DataError(f"{nav}: no GPS ephemeris")
    rem = list(gnss_files.load_observation_epochs(remote, ReceiverRole.REMOTE, "remote"))
    if not rem:
        raise DataError(f"{remote}: no observation epochs")
    mas = []
    if master is not None:
        mas = list(gnss_files.load_observation_epochs(master, ReceiverRole.MASTER, "master"))
        station = (np.asarray(master_pos_e, dtype=np.float64) if master_pos_e is not None
                   else gnss_files.load_station_position(master))
        if station is None:
            raise DataError(f"{master}: no station position in the header; give --master-position X,Y,Z")
        for e in mas:
            e.station_position_e_m = np.asarray(station, dtype=np.float64)
    heads = read_heading_csv(heading) if heading is not None else []

    def imu_messages() -> Iterator[tuple[int, str, str, bytes]]:
        seq = 0
        index = 0
        rate = None
        from insgps_msgs.msg import RawImuBlock

        for block in read_imu_csv(imu):
            if rate is None:
                step = int(np.median(np.diff(block.gps_ns[:1001])))
                rate = NS_PER_S / step
            units = RawImuBlock.UNITS_ENGINEERING if block.units == "engineering" else RawImuBlock.UNITS_VOLTS
            for k in range(0, len(block), block_samples):
                t = block.gps_ns[k:k + block_samples]
                uniform = np.all(np.abs(t - (t[0] + np.rint(np.arange(len(t)) * (NS_PER_S / rate))
                                             .astype(np.int64))) == 0)
                tb = TaggedBlock(seq, index, int(t[0]), None if uniform else t.copy(),
                                 block.samples[k:k + block_samples], 0, 0, 0.0)
                msg = convert.raw_imu_block(tb, rate, convert.leap_seconds(int(t[0])), units=units)
                yield int(t[-1]), topics.RAW_IMU, topics.TYPES[topics.RAW_IMU], serialize_message(msg)
                seq += 1
                index += len(t)

    def gnss_messages() -> Iterator[tuple[int, str, str, bytes]]:
        t0 = min(e.gps_ns for e in [*rem, *mas])
        t1 = max(e.gps_ns for e in [*rem, *mas])
        seen = set()
        for eph in ephemerides:
            glonass = isinstance(eph, GlonassEphemeris)
            message = eph.nav_message if isinstance(eph, GpsEphemeris) else ""
            key = (eph.system, eph.prn, eph.iode, eph.toe_gps_ns, message)
            if key in seen:
                continue
            seen.add(key)
            t = ephemeris_log_ns(eph, t0, t1)
            topic = (topics.GLONASS_EPHEMERIS if glonass else
                     topics.EPHEMERIS if eph.system is GnssSystem.GPS else topics.KEPLER_EPHEMERIS)
            msg = convert.ephemeris_message(eph, t, convert.leap_seconds(t))
            yield t, topic, topics.TYPES[topic], serialize_message(msg)
        for topic, epochs in ((topics.REMOTE_OBS, rem), (topics.MASTER_OBS, mas)):
            for e in epochs:
                msg = convert.observation_epoch(e, convert.leap_seconds(e.gps_ns))
                yield e.gps_ns, topic, topics.TYPES[topic], serialize_message(msg)
        for h in heads:
            ah = AntennaHeading(gps_ns=h.gps_ns, heading_rad=h.heading_rad, pitch_rad=math.nan,
                                heading_sigma_rad=h.sigma_rad, pitch_sigma_rad=math.nan,
                                baseline_length_m=math.nan, baseline_enu_m=(math.nan,) * 3,
                                carrier_fixed=True, receiver_id="heading")
            msg = convert.dual_antenna_heading(ah, convert.leap_seconds(h.gps_ns))
            yield h.gps_ns, topics.HEADING, topics.TYPES[topics.HEADING], serialize_message(msg)

    counts: dict[str, int] = {}
    first = last = None
    gnss_sorted = sorted(gnss_messages(), key=lambda m: m[0])
    with BagRecorder(out, RecorderSettings(storage=storage, compress=compress)) as rec:
        for t_ns, topic, msgtype, data in heapq.merge(imu_messages(), gnss_sorted, key=lambda m: m[0]):
            rec.write(topic, msgtype, data, to_unix_ns(t_ns, convert.leap_seconds(t_ns)))
            counts[topic] = counts.get(topic, 0) + 1
            first = t_ns if first is None else first
            last = t_ns
    assert first is not None and last is not None
    return MadeBag(out, counts, first, last)
