"""``insgps demo``: the main job on simulated hardware.

Until the daemon's nodes exist this runs what is real today: two OS processes on a private ROS
domain, one publishing every insgps_msgs message, the other receiving and checking each one.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys

NAME = "demo"
HELP = "run the system on simulated hardware (today: the DDS round trip of every message)"
log = logging.getLogger("insgps.demo")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=30.0, help="give up after this long (s)")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.nodes import msgcheck

    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    log.info("starting publisher and subscriber processes on ROS_DOMAIN_ID=%s", env["ROS_DOMAIN_ID"])
    cmd = [sys.executable, "-m", "insgps_ros.nodes.msgcheck"]
    pub = subprocess.Popen([*cmd, "pub", "--seconds", str(args.seconds + 5)], env=env,
                           stdout=subprocess.DEVNULL)
    try:
        sub = subprocess.run([*cmd, "sub", "--seconds", str(args.seconds)], env=env,
                             capture_output=True, text=True, timeout=args.seconds + 30)
    finally:
        pub.terminate()
        pub.wait(timeout=10)
    expected = {n: msgcheck.message_to_dict(m) for n, m in msgcheck.samples().items()}
    ok = 0
    for line in sub.stdout.splitlines():
        record = json.loads(line)
        same = record["msg"] == expected[record["name"]]
        ok += same
        log.info("%-22s received over DDS, %s", record["name"], "intact" if same else "DIFFERENT")
    missing = sorted(set(expected) - {json.loads(s)["name"] for s in sub.stdout.splitlines()})
    for name in missing:
        log.error("%s not received within %.0f s", name, args.seconds)
    log.info("%d of %d custom messages crossed between processes intact", ok, len(expected))
    return 0 if ok == len(expected) else 1
