"""insgps play: a bag played onto a real DDS graph reaches another process byte for byte, in order,
at the asked rate, with /clock covering the bag's log times and never behind a message."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from rclpy.serialization import serialize_message

from insgps_ros.io.bags import BagRecorder
from insgps_ros.nodes import msgcheck, topics

T0 = 1_700_000_000_000_000_000
N_BLOCKS = 30          # 3 s of log time at 10 Hz
# topics of this test only: other test runs on this host may share the ROS domain id (pid % 100)
NS = f"/player_test_{os.getpid()}"
RAW, EPH = f"{NS}/imu/raw", f"{NS}/gps/ephemeris"

_SUB = r"""
import hashlib, json, sys, time
import rclpy
from rclpy.node import Node
from insgps_msgs.msg import GpsEphemeris, RawImuBlock
from rosgraph_msgs.msg import Clock
from insgps_ros.nodes import qos
rclpy.init()
node = Node("player_test_sub")
got = {"raw": [], "eph": 0, "clock": []}
def on_raw(data):
    got["raw"].append((hashlib.sha1(data).hexdigest(), got["clock"][-1] if got["clock"] else None))
def on_eph(data):
    got["eph"] += 1
def on_clock(msg):
    got["clock"].append(msg.clock.sec * 10**9 + msg.clock.nanosec)
node.create_subscription(RawImuBlock, sys.argv[2], on_raw, qos.SENSOR, raw=True)
node.create_subscription(GpsEphemeris, sys.argv[3], on_eph, qos.LATCHED, raw=True)
node.create_subscription(Clock, "/clock", on_clock, qos.EVENTS)
print("ready", flush=True)
end = time.monotonic() + 40
while time.monotonic() < end and len(got["raw"]) < int(sys.argv[1]):
    rclpy.spin_once(node, timeout_sec=0.05)
for _ in range(20):
    rclpy.spin_once(node, timeout_sec=0.01)
print(json.dumps(got), flush=True)
"""


def _bag(path: Path) -> list[str]:
    raw = msgcheck.samples()["RawImuBlock"]
    eph = msgcheck.samples()["GpsEphemeris"]
    digests = []
    with BagRecorder(path) as rec:
        rec.write(EPH, topics.TYPES[topics.EPHEMERIS], serialize_message(eph), T0)
        for i in range(N_BLOCKS):
            raw.sequence = i
            data = serialize_message(raw)
            digests.append(hashlib.sha1(data).hexdigest())
            rec.write(RAW, topics.TYPES[topics.RAW_IMU], data, T0 + (i + 1) * 100_000_000)
    return digests


def test_bag_played_onto_the_graph_arrives_intact_at_pace(tmp_path: Path, ros_domain_env: dict[str, str]
                                                         ) -> None:
    digests = _bag(tmp_path / "bag")
    sub = subprocess.Popen([sys.executable, "-c", _SUB, str(N_BLOCKS), RAW, EPH], env=ros_domain_env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert sub.stdout is not None and sub.stdout.readline().strip() == "ready"
        t0 = time.monotonic()
        play = subprocess.run([sys.executable, "-m", "insgps_ros.nodes.player", str(tmp_path / "bag"),
                               "--rate", "2", "--wait-s", "3"], env=ros_domain_env, capture_output=True,
                              text=True, timeout=60)
        wall = time.monotonic() - t0
        out, _ = sub.communicate(timeout=60)
    finally:
        if sub.poll() is None:
            sub.kill()
    assert play.returncode == 0, play.stderr
    summary = json.loads(play.stdout.strip().splitlines()[-1])
    assert summary["messages"] == {EPH: 1, RAW: N_BLOCKS}
    assert abs(summary["span_s"] - 3.0) < 1e-9
    assert wall >= 3.0 + 3.0 / 2          # waited, then 3 s of log time at twice real time
    got = json.loads(out.strip().splitlines()[-1])
    assert [d for d, _ in got["raw"]] == digests            # every block, byte for byte, in order
    assert got["eph"] == 1
    clocks = got["clock"]
    assert clocks == sorted(clocks) and clocks[-1] == T0 + N_BLOCKS * 100_000_000
    # the clock a subscriber has seen when a block arrives follows the blocks' log times (two topics
    # have no common order in DDS: allow the clock of two blocks before)
    for i, (_, clk) in enumerate(got["raw"][2:], start=2):
        assert clk is not None and clk >= T0 + (i - 1) * 100_000_000
