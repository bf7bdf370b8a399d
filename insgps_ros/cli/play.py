"""``insgps play``: play a bag onto the ROS 2 graph at its recorded pace (or K times it) with /clock.

    insgps play BAG [--rate K] [--topics T ...] [--clock-hz 100] [--wait-s 1.0] [--ros-args ...]

The graph's nodes see the bag as live when they run with ``use_sim_time:=true``
(:mod:`insgps_ros.nodes.player`). ROS_DOMAIN_ID selects the graph as for every node.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "play"
HELP = "play a bag onto the ROS 2 graph with /clock (use_sim_time), at real time or K times it"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, help="rosbag2 folder, or a .mcap / .db3 file")
    parser.add_argument("--rate", type=float, default=1.0, help="K times real time (default 1)")
    parser.add_argument("--topics", nargs="*", help="topics to play (default: all in the bag)")
    parser.add_argument("--clock-hz", type=float, default=100.0, help="/clock rate on the wall clock")
    parser.add_argument("--wait-s", type=float, default=1.0, help="time for subscribers to match (s)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.nodes import player

    argv = [str(args.bag), "--rate", str(args.rate), "--clock-hz", str(args.clock_hz), "--wait-s",
            str(args.wait_s)]
    if args.topics:
        argv += ["--topics", *args.topics]
    return player.main(argv)
