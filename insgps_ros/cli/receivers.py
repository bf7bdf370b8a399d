"""``insgps receivers SOURCE``: decode a live receiver (or a log) and report what arrives.

SOURCE is ``serial:/dev/ttyACM0``, ``tcp:host:port``, ``ntrip`` (the ``ntrip_*`` keys of
config/gps_parser.yaml), ``file:PATH`` or a plain path. Prints a line per interval with the records
decoded so far and, at the end, every counter: frames by protocol, bad frames by kind, what the
mappers skipped. A first check of real hardware before running the daemon.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections import Counter

NAME = "receivers"
HELP = "decode a receiver stream (serial, TCP, NTRIP or file) and report records and bad frames"
log = logging.getLogger("insgps.receivers")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", help="serial:PORT, tcp:HOST:PORT, ntrip, file:PATH, or a path")
    parser.add_argument("--baud", type=int, default=None,
                        help="serial baud rate (default: gps_parser remote_baud)")
    parser.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: at the end)")
    parser.add_argument("--report-every", type=float, default=5.0, help="progress line interval (s)")
    parser.add_argument("--role", choices=("remote", "master", "heading"), default="remote")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.receivers.decoder import ReceiverDecoder
    from insgps_ros.io.receivers.sources import open_source
    from insgps_ros.nav.gnss.types import ReceiverRole
    from insgps_ros.nav.gpstime import from_unix_ns
    from insgps_ros.params.gps_parser import load_gps_parser

    named = ":" in args.source.split("/", 1)[0] or args.source == "ntrip"
    spec = args.source if named else f"file:{args.source}"
    try:
        cfg = load_gps_parser()
        source = open_source(spec, args.baud or cfg.remote.baud, cfg.serial_timeout_s, cfg.connect_timeout_s,
                             cfg.ntrip)
    except DataError as err:
        log.error("%s", err)
        return 1
    live = not spec.startswith("file:")
    reference: int | None
    if live:
        reference = from_unix_ns(time.time_ns())
    else:
        from pathlib import Path

        from insgps_ros.io.receivers.logs import file_reference_gps_ns

        reference = file_reference_gps_ns(Path(spec[5:]))
    decoder = ReceiverDecoder(ReceiverRole[args.role.upper()], spec, reference)
    timed_out = threading.Event()

    def stop() -> None:
        timed_out.set()
        source.close()

    if args.seconds > 0:
        threading.Timer(args.seconds, stop).start()
    kinds: Counter[str] = Counter()
    next_report = time.monotonic() + args.report_every
    try:
        while data := source.read(cfg.read_chunk_bytes):
            for record in decoder.feed(data):
                kinds[type(record).__name__] += 1
            if time.monotonic() >= next_report:
                print(f"{spec}: {dict(kinds)}", flush=True)
                next_report += args.report_every
    except DataError as err:
        if not timed_out.is_set():         # an error after our own close is just the end
            log.error("%s", err)
            return 1
    except KeyboardInterrupt:
        log.info("interrupted")             # Ctrl-C ends a live session: report what came
    finally:
        source.close()
    for record in decoder.flush():
        kinds[type(record).__name__] += 1
    print(f"{spec}: records {dict(kinds)}")
    for key, value in decoder.counters().items():
        print(f"  {key}: {value}")
    return 0
