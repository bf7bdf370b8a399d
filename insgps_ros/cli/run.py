"""``insgps run``: the daemon — the five nodes, each its own process, supervised (issue 11).

    insgps run [--config DIR] [--simulate] [--duration S] [--record BAG [--compress]
               [--storage mcap|sqlite3] [--split-size MB] [--split-duration S] [--record-skip TOPIC ...]]

``--simulate`` runs the whole graph on simulated hardware (simulated DAQ, simulated receivers
streaming real UBX and RTCM 3 bytes through ptys and TCP, simulated PPS), for the simulated van drive
of config/simulation.yaml, and prints the error table against the simulation's truth at the end.
Without it the nodes use the hardware named in the config files (config/timebase.yaml, imu_sampler.yaml,
gps_parser.yaml). See insgps_ros/nodes/launch.py for what happens step by step.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from insgps_ros.cli import _helpers

NAME = "run"
HELP = "run the daemon: timebase, imu_sampler, gps_parser, mechanization, ekf (one process each)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, help="folder of the node parameter files (default: config/)")
    parser.add_argument("--simulate", action="store_true", help="simulated DAQ, receivers and PPS")
    parser.add_argument("--duration", type=float, help="stop after this many seconds (default: until Ctrl-C)")
    parser.add_argument("--record", type=Path, help="record every input and output into this bag (mcap)")
    parser.add_argument("--compress", action="store_true", help="--record: zstd-compressed MCAP chunks")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                        help="--record: the bag's storage (default mcap; sqlite3: rosbag2's .db3)")
    parser.add_argument("--split-size", type=_helpers.number(minimum=0.0, above=True, unit="MB"),
                        metavar="MB", help="--record: start a new file of the bag after this many MB "
                        "(1 MB = 10^6 bytes; long missions)")
    parser.add_argument("--split-duration", type=_helpers.number(minimum=0.0, above=True, unit="s"),
                        metavar="S", help="--record: start a new file of the bag every S seconds")
    parser.add_argument("--record-skip", nargs="+", default=[], metavar="TOPIC",
                        help="--record: output topics not to record (e.g. the 64 Hz /insgps/ins/state "
                             "/insgps/imu /insgps/odometry); raw inputs are always recorded")
    parser.add_argument(
        "--run-dir", type=Path, help="logs and the run's config copy (default: a temp folder)"
    )
    parser.add_argument("--no-status", action="store_true", help="no live status line")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.nodes.launch import RunOptions
    from insgps_ros.nodes.launch import run as launch

    if args.config is not None and not args.config.is_dir():
        logging.getLogger("insgps.run").error("--config %s: not a folder", args.config)
        return 2
    if args.duration is not None and args.duration <= 0:
        logging.getLogger("insgps.run").error("--duration %s: must be > 0 seconds", args.duration)
        return 2
    given = [flag for flag, value in (("--compress", args.compress), ("--split-size", args.split_size),
                                      ("--split-duration", args.split_duration),
                                      ("--storage", args.storage != "mcap"),
                                      ("--record-skip", args.record_skip)) if value]
    if given and args.record is None:
        raise _helpers.UsageError(f"{' '.join(given)} without --record: nothing is recorded")
    if args.compress and args.storage != "mcap":
        raise _helpers.UsageError(f"--compress with --storage {args.storage}: compression is for mcap only")
    return launch(
        RunOptions(
            config_dir=args.config,
            simulate=args.simulate,
            duration_s=args.duration,
            record=args.record,
            run_dir=args.run_dir,
            status=not args.no_status,
            record_compress=args.compress,
            record_skip=tuple(args.record_skip),
            record_storage=args.storage,
            record_split_size_bytes=None if args.split_size is None else round(args.split_size * 1e6),
            record_split_duration_s=args.split_duration,
        )
    )
