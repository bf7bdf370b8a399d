"""The whole graph as separate processes over DDS on simulated hardware (issue 11 items 7, 8).

``insgps run --simulate --record`` for a minute and a half: the bag (read with rosbags) holds
sensor_msgs/Imu at 64 Hz, NavSatFix at >= 1 Hz, TimeReference, and RawImuBlocks whose
num_samples add up to every sample taken; the report compares with the simulation's truth. Mid-run
the ekf process is killed (SIGKILL: a crash): the launcher restarts it and it re-initializes from
the running INS, so the corrections go on after a gap of a few seconds. A second, foreign publisher
on another ROS domain puts blocks on the same topic name: none of them reaches this graph's bag.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import SHARED_DATA

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(
    not (SHARED_DATA / "static_pair" / "base.nav").is_file(),
    reason=f"real broadcast ephemerides {SHARED_DATA}/static_pair/base.nav absent",
)

FOREIGN = r"""
import sys, time, rclpy
from insgps_msgs.msg import RawImuBlock
from insgps_ros.nodes import qos, topics
rclpy.init(); n = rclpy.create_node("foreign")
pub = n.create_publisher(RawImuBlock, topics.RAW_IMU, qos.RAW)
m = RawImuBlock(); m.sequence = 987654321; m.num_samples = 0
end = time.time() + float(sys.argv[1])
while time.time() < end:
    pub.publish(m); time.sleep(0.05)
"""


def _read_bag(bag: Path) -> dict[str, list[tuple[int, object]]]:
    from rosbags.rosbag2 import Reader

    from insgps_ros.io.bags.typestore import typestore

    store = typestore()
    out: dict[str, list[tuple[int, object]]] = {}
    with Reader(bag) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    return out


def _kill_ekf_after(run_dir: Path, seconds: float) -> None:
    time.sleep(seconds)
    pids = json.loads((run_dir / "pids.json").read_text())
    os.kill(pids["ekf"], signal.SIGKILL)


def test_simulated_graph_records_everything(
    ros_domain_env: dict[str, str], ros_domain: Callable[[], int], tmp_path: Path
) -> None:
    other = dict(ros_domain_env, ROS_DOMAIN_ID=str(ros_domain()))
    foreign = subprocess.Popen([sys.executable, "-c", FOREIGN, "120"], env=other)
    bag = tmp_path / "run.bag"
    run_dir = tmp_path / "run"
    # the shipped configuration with a 20 s levelling: the drive stands 60 s, and the ekf must be
    # running (the mechanization aided) before it is killed at 60 s
    config = tmp_path / "config"
    shutil.copytree(ROOT / "config", config)
    ekf_yaml = config / "ekf.yaml"
    text = ekf_yaml.read_text()
    assert "    levelling_max_s: 60.0" in text
    ekf_yaml.write_text(text.replace("    levelling_max_s: 60.0", "    levelling_max_s: 20.0"))
    killer = threading.Thread(target=_kill_ekf_after, args=(run_dir, 60.0), daemon=True)
    killer.start()
    try:
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "insgps_ros.cli",
                "run",
                "--simulate",
                "--duration",
                "90",
                "--config",
                str(config),
                "--record",
                str(bag),
                "--run-dir",
                str(tmp_path / "run"),
                "--no-status",
            ],
            env=ros_domain_env,
            capture_output=True,
            text=True,
            timeout=400,
        )
    finally:
        foreign.terminate()
        foreign.wait(timeout=10)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log + "".join(
        f"\n--- {p.name}\n{p.read_text()[-3000:]}" for p in sorted((tmp_path / "run" / "logs").glob("*.log"))
    )
    assert "error table against the simulation's truth" in log
    assert "(0 lost)" in log and "0 sequence gaps" in log, log[-3000:]
    msgs = _read_bag(bag)
    for topic in (
        "/insgps/imu",
        "/insgps/fix",
        "/insgps/time/reference",
        "/insgps/imu/raw",
        "/insgps/ins/state",
        "/insgps/odometry",
        "/insgps/ekf/correction",
        "/insgps/gps/remote/observations",
        "/insgps/gps/master/observations",
        "/insgps/gps/ephemeris",
        "/insgps/time/clock_model",
        "/diagnostics",
    ):
        assert msgs.get(topic), f"nothing recorded on {topic}"
    blocks = [m for _, m in msgs["/insgps/imu/raw"]]
    assert not any(b.sequence == 987654321 for b in blocks), "a foreign domain's message reached this graph"
    seq = np.array([b.sequence for b in blocks])
    first = np.array([b.first_sample_index for b in blocks])
    n = np.array([b.num_samples for b in blocks])
    assert np.all(np.diff(seq) == 1) and np.all(np.diff(first) == n[:-1])
    assert int(n.sum()) == int(first[-1] + n[-1] - first[0])  # every sample taken is in the bag
    # sensor_msgs/Imu at 64 Hz (stamps: times of validity), NavSatFix at >= 1 Hz after initialization
    imu_t = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs["/insgps/imu"]])
    rate = (len(imu_t) - 1) / ((imu_t[-1] - imu_t[0]) / 1e9)
    assert abs(rate - 64.0) < 0.5, rate
    fix_t = np.array([m.header.stamp.sec + m.header.stamp.nanosec / 1e9 for _, m in msgs["/insgps/fix"]])
    gaps = np.diff(fix_t)
    assert len(fix_t) > 30 and np.sum(gaps > 1.01) <= 1 and np.max(gaps) < 15.0, gaps.max()
    # the restarted ekf took the running INS's state: no second levelling, corrections go on
    ekf_log = (run_dir / "logs" / "ekf.log").read_text()
    assert "re-initialized from the running INS" in ekf_log, ekf_log[-3000:]
    assert "ekf died (signal 9)" in log and "restarting" in log
    # after the restart: still DGPS-aided (the filter did not start over from GNSS and levelling)
    late = [m for _, m in msgs["/insgps/ekf/correction"]][-10:]
    assert all(m.mode == "ins-dgps" for m in late), [m.mode for m in late]
    fix = msgs["/insgps/fix"][-1][1]
    assert fix.position_covariance_type == fix.COVARIANCE_TYPE_KNOWN
    assert fix.status.status == fix.status.STATUS_GBAS_FIX  # DGPS-aided
    cov = np.array(fix.position_covariance).reshape(3, 3)
    assert np.all(np.linalg.eigvalsh(cov) > 0) and np.sqrt(cov[0, 0]) < 2.0
    q = msgs["/insgps/imu"][-1][1].orientation
    assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-9
