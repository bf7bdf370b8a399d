"""``insgps demo`` (the README's first command) runs every step and passes, as its own process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def test_demo_runs_all_steps(ros_domain_env: dict[str, str], shared_data: Path, tmp_path: Path) -> None:
    nav = shared_data / "static_pair" / "base.nav"
    result = subprocess.run(
        [sys.executable, "-m", "insgps_ros.cli", "demo", "--gnss-seconds", "10", "--ins-seconds", "10",
         "--nav", str(nav), "--workdir", str(tmp_path)],
        env=ros_domain_env, capture_output=True, text=True, timeout=300)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log
    assert "8 of 8 custom messages crossed between processes intact" in log
    assert "DGPS vs the simulated truth over 10 epochs" in log
    assert "epochs at 64 Hz" in log and "demo passed" in log
    for name in ("vehicle.ubx", "base.rtcm3", "dgps.csv", "imu.csv", "truth.csv", "ins.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
