"""``insgps receivers SOURCE``: decode a live receiver (or a log) and report what arrives.

SOURCE is ``serial:/dev/ttyACM0``, ``tcp:host:port``, ``ntrip`` (the ``ntrip_*`` keys of
config/gps_parser.yaml or ``--config``; single keys with ``--set gps_parser.ntrip_mountpoint=M``),
``file:PATH`` or a plain path. Prints a line per interval with the records decoded so far and, at
the end, every counter: frames by protocol, bad frames by kind, what the mappers skipped.
``--record FILE`` keeps the raw bytes. A first check of real hardware before running the daemon.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from collections import Counter

NAME = "receivers"
NODES = ("gps_parser",)
HELP = "decode a receiver stream (serial, TCP, NTRIP or file) and report records and bad frames"
log = logging.getLogger("insgps.receivers")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import integer, number, output_file, text_file

    parser.add_argument("source", help="serial:PORT, tcp:HOST:PORT, ntrip, file:PATH, or a path")
    parser.add_argument("--baud", type=integer(1200, 4_000_000), default=None,
                        help="serial baud rate (default: the role's gps_parser baud)")
    parser.add_argument("--seconds", type=number(0.0, unit="s"), default=0.0,
                        help="stop after this long (0: at the end of the stream)")
    parser.add_argument("--report-every", type=number(0.0, above=True, unit="s"), default=5.0,
                        help="progress line interval (s)")
    parser.add_argument("--role", choices=("remote", "master", "heading"), default="remote")
    parser.add_argument("--config", type=text_file, default=None,
                        help="gps_parser parameter file (NTRIP caster, mountpoint, credentials; default "
                             "config/gps_parser.yaml); single keys with --set gps_parser.KEY=VALUE")
    parser.add_argument("--record", type=output_file, default=None,
                        help="also write the raw bytes received to this file (kept as far as it got)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.cli._helpers import overrides
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.receivers.decoder import ReceiverDecoder
    from insgps_ros.io.receivers.sources import open_source
    from insgps_ros.nav.gnss.types import ReceiverRole
    from insgps_ros.nav.gpstime import from_unix_ns
    from insgps_ros.params.gps_parser import load_gps_parser

    named = ":" in args.source.split("/", 1)[0] or args.source == "ntrip"
    spec = args.source if named else f"file:{args.source}"
    cfg = load_gps_parser(args.config, overrides(args, "gps_parser"))
    try:
        source = open_source(spec, args.baud or cfg.port(args.role).baud, cfg.serial_timeout_s,
                             cfg.connect_timeout_s, cfg.ntrip)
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

    timer = threading.Timer(args.seconds, stop) if args.seconds > 0 else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    kinds: Counter[str] = Counter()
    next_report = time.monotonic() + args.report_every
    # a recording is raw data: what arrived before a stop is worth keeping, so it is written
    # directly (not through atomic_output) and flushed as it comes
    record = args.record.open("wb") if args.record is not None else None
    recorded = 0
    interrupted = False
    try:
        while data := source.read(cfg.read_chunk_bytes):
            if record is not None:
                record.write(data)
                recorded += len(data)
            for item in decoder.feed(data):
                kinds[type(item).__name__] += 1
            if time.monotonic() >= next_report:
                print(f"{spec}: {_counts(kinds)}", flush=True)
                next_report += args.report_every
    except DataError as err:
        if not timed_out.is_set():         # an error after our own close is just the end
            log.error("%s", err)
            return 1
    except KeyboardInterrupt:
        interrupted = True                  # Ctrl-C ends a live session: report what came
    finally:
        if timer is not None:
            timer.cancel()
        source.close()
        if record is not None:
            record.close()
    for item in decoder.flush():
        kinds[type(item).__name__] += 1
    print(f"{spec}: records {_counts(kinds)}")
    for key, value in decoder.counters().items():
        print(f"  {key}: {value}")
    if record is not None:
        print(f"  raw stream recorded: {recorded} bytes -> {args.record}")
    if interrupted:
        print(f"{spec}: interrupted", file=sys.stderr)
        return 130
    return 0


def _counts(kinds: Counter[str]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())) or "nothing"
