"""A launcher killed outright (SIGKILL: no chance to stop its nodes) leaves no orphans: every node,
the simulated receivers and the recorder see their parent gone (nodes/orphan.py), stop as on
SIGTERM within a few seconds, and the recorder closes its bag, which reads whole."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from insgps_ros.io.bags.reader import open_bag
from insgps_ros.nodes import topics
from insgps_ros.nodes.orphan import CHECK_PERIOD_S


def _alive(pid: int) -> bool:
    """Running (a zombie that the container's init has not reaped yet counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"


def test_nodes_stop_and_the_bag_closes_when_the_launcher_is_killed(tmp_path: Path,
                                                                    ros_domain_env: dict[str, str]) -> None:
    run_dir, bag = tmp_path / "run", tmp_path / "bag"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "insgps_ros.cli", "run", "--simulate", "--duration", "300", "--record",
         str(bag), "--run-dir", str(run_dir), "--no-status"],
        env=ros_domain_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    pids: dict[str, int] = {}
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and launcher.poll() is None:
            f = run_dir / "pids.json"
            if f.is_file():
                pids = json.loads(f.read_text())
                if {"recorder", "ekf", "sim_receivers"} <= set(pids):
                    break
            time.sleep(0.5)
        assert launcher.poll() is None, "the launcher ended before its nodes were up"
        nodes = {"recorder", "timebase", "imu_sampler", "gps_parser", "mechanization", "ekf"}
        assert nodes <= set(pids), pids
        time.sleep(8.0)                           # some data into the bag
        os.kill(launcher.pid, signal.SIGKILL)
        launcher.wait(timeout=10)
        deadline = time.monotonic() + 10 * CHECK_PERIOD_S + 20
        while time.monotonic() < deadline and any(_alive(p) for p in pids.values()):
            time.sleep(0.2)
        left = {n: p for n, p in pids.items() if _alive(p)}
        assert not left, f"still running after the launcher was killed: {left}"
    finally:
        if launcher.poll() is None:
            launcher.kill()
        for p in pids.values():
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    # the recorder stopped as on SIGTERM: the bag is closed (metadata written), not cut short
    assert (bag / "metadata.yaml").is_file()
    recorded = open_bag(bag)
    # (the IMU blocks may still wait for the PPS lock 8 s in: imu_sampler max_pending_blocks)
    assert not recorded.cut_short and recorded.count(topics.CLOCK_MODEL) > 0
    assert recorded.count(topics.REMOTE_OBS) > 0
