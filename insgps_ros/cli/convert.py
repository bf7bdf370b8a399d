"""``insgps convert LOG --rinex-obs OUT.obs [--rinex-nav OUT.nav]``: UBX / RTCM 3 log -> RINEX 3.04.

Observations from RXM-RAWX / RXM-RAW or RTCM 1002/1004/MSM4-7, GPS ephemerides from RXM-SFRBX /
RXM-SFRB or RTCM 1019. The header's approximate position is the base station's RTCM 1005/1006
position, else the receiver's first 3-D NAV-PVT / GGA fix, else zero. Bad frames are skipped and
reported. The output reads in georinex and RTKLIB (tests/io/rinex/test_write.py).
"""

from __future__ import annotations

import argparse
import datetime as dt
import logging
from collections.abc import Mapping

NAME = "convert"
HELP = "convert a UBX or RTCM 3 log to RINEX 3.04 observation / navigation files"
log = logging.getLogger("insgps.convert")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import add_time_window, input_file, output_file

    parser.add_argument("log", type=input_file, help="UBX or RTCM 3 log file")
    parser.add_argument("--rinex-obs", type=output_file, help="RINEX 3 observation file to write")
    parser.add_argument("--rinex-nav", type=output_file, help="RINEX 3 GPS navigation file to write")
    add_time_window(parser, "observation epochs written")
    parser.add_argument("--systems", default="GRECJSI",
                        help="RINEX system letters to write (default: all the log has)")
    parser.add_argument("--marker", help="MARKER NAME (default: the log's file name)")
    parser.add_argument("--marker-type", default="NON_GEODETIC", help="MARKER TYPE (RINEX 3.04 list)")
    parser.add_argument("--receiver-type", default="", help="REC # / TYPE / VERS: type")
    parser.add_argument("--antenna-type", default="", help="ANT # / TYPE: type")
    parser.add_argument("--reference-date", type=dt.date.fromisoformat,
                        help="a date near the data (YYYY-MM-DD) when the log itself leaves the GPS week open")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from insgps_ros.cli._helpers import time_window
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.receivers.decoder import ReceiverDecoder
    from insgps_ros.io.receivers.logs import file_reference_gps_ns
    from insgps_ros.io.receivers.types import FixType, ReceiverFix, StationPosition
    from insgps_ros.io.rinex.write import ObsHeaderInfo, write_gps_nav, write_obs
    from insgps_ros.nav import earth
    from insgps_ros.nav.gnss.types import GnssSystem, GpsEphemeris, ObservationEpoch
    from insgps_ros.nav.gpstime import NS_PER_S, from_unix_ns

    _POSITION_FIXES = {FixType.FIX_3D, FixType.DGNSS, FixType.RTK_FLOAT, FixType.RTK_FIXED}
    if args.rinex_obs is None and args.rinex_nav is None:
        log.error("nothing to do: give --rinex-obs and/or --rinex-nav")
        return 2
    try:
        systems = {GnssSystem.from_rinex_letter(c) for c in args.systems}
    except ValueError as err:
        log.error("--systems %r: %s", args.systems, err)
        return 2
    reference = None
    if args.reference_date is not None:
        midnight = dt.datetime.combine(args.reference_date, dt.time(), tzinfo=dt.UTC)
        reference = from_unix_ns(int(midnight.timestamp()) * NS_PER_S)
    try:
        if reference is None:
            reference = file_reference_gps_ns(args.log)
        decoder = ReceiverDecoder(receiver_id=args.log.stem, reference_gps_ns=reference)
        epochs: list[ObservationEpoch] = []
        ephemerides: dict[tuple[int, int, int], GpsEphemeris] = {}
        position = None
        fallback = None
        with args.log.open("rb") as fh:
            while data := fh.read(1 << 16):
                records = decoder.feed(data)
                for record in records:
                    if isinstance(record, ObservationEpoch):
                        epochs.append(record)
                    elif isinstance(record, GpsEphemeris) and record.system is GnssSystem.GPS:
                        ephemerides.setdefault((record.prn, record.toe_gps_ns, record.iode), record)
                    elif isinstance(record, StationPosition):
                        position = record.as_array()
                    elif (isinstance(record, ReceiverFix) and fallback is None
                          and record.fix_type in _POSITION_FIXES and np.isfinite(record.height_m)):
                        fallback = earth.geodetic_to_ecef(record.lat_rad, record.lon_rad, record.height_m)
        for record in decoder.flush():
            if isinstance(record, ObservationEpoch):
                epochs.append(record)
        window = time_window(args)
        if not window.is_open:
            epochs = list(window.select(epochs, lambda e: e.gps_ns))
        held = (f"it held {decoder.frames.stats.bytes_in} bytes, frames "
                f"{_counts(decoder.frames.stats.frames)}, {len(epochs)} observation epochs"
                f"{f' in {window}' if not window.is_open else ''}, {len(ephemerides)} GPS ephemerides")
        wanted = [e for e in epochs if any(o.system in systems for o in e.observations)]
        if args.rinex_obs is not None and not wanted:
            raise DataError(f"{args.log}: no observations of the systems {args.systems} to convert ({held})")
        if args.rinex_nav is not None and not ephemerides:
            raise DataError(f"{args.log}: no GPS ephemerides to convert ({held})")
        approx = position if position is not None else fallback
        info = ObsHeaderInfo(
            marker_name=args.marker or args.log.stem, marker_type=args.marker_type,
            receiver_type=args.receiver_type, antenna_type=args.antenna_type,
            approx_position_e_m=((float(approx[0]), float(approx[1]), float(approx[2])) if approx is not None
                                 else (0.0, 0.0, 0.0)),
            leap_seconds=decoder.ubx.leap_seconds,
            comments=(f"converted from {args.log.name} by insgps convert",))
        if args.rinex_obs is not None:
            report = write_obs(args.rinex_obs, epochs, info, systems)
            print(f"{args.rinex_obs}: {report.epochs} epochs, {report.satellites} satellites, "
                  f"{report.observations} observations")
            for reason, count in report.skipped.items():
                print(f"  left blank: {count} x {reason}")
        if args.rinex_nav is not None:
            count = write_gps_nav(args.rinex_nav, list(ephemerides.values()), leap_seconds=info.leap_seconds)
            print(f"{args.rinex_nav}: {count} GPS ephemerides")
    except DataError as err:
        log.error("%s", err)
        return 1
    except OSError as err:
        log.error("%s: %s", args.log, err)
        return 1
    skipped = decoder.skipped()
    skipped_text = _counts(skipped) if skipped else "nothing"
    frames = _counts(decoder.frames.stats.frames)
    print(f"{args.log}: {decoder.frames.stats.bytes_in} bytes, frames {frames}, skipped {skipped_text}")
    return 0


def _counts(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"
