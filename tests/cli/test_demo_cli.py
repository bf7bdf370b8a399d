"""``insgps demo`` (the README's first command) runs every step and passes, as its own process; it
fails when a step misses its bound and is incomplete when a step cannot run."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from insgps_ros.cli import demo
from insgps_ros.nodes import msgcheck


def test_demo_runs_all_steps(ros_domain_env: dict[str, str], shared_data: Path, tmp_path: Path) -> None:
    nav = shared_data / "static_pair" / "base.nav"
    result = subprocess.run(
        [sys.executable, "-m", "insgps_ros.cli", "demo", "--gnss-seconds", "10", "--ins-seconds", "10",
         "--nav", str(nav), "--workdir", str(tmp_path)],
        env=ros_domain_env, capture_output=True, text=True, timeout=300)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log
    n = len(msgcheck.MESSAGE_NAMES)  # every message of insgps_msgs
    assert f"{n} of {n} custom messages crossed between processes intact" in log
    rms = re.search(r"DGPS vs the simulated truth over 10 epochs: horizontal RMS ([\d.]+) m, "
                    r"vertical RMS ([\d.]+) m", log)
    assert rms is not None, log
    assert float(rms.group(1)) <= demo.DGPS_MAX_RMS_H_M and float(rms.group(2)) <= demo.DGPS_MAX_RMS_V_M
    ins = re.search(r"free-inertial horizontal error after ([\d.]+) s: ([\d.]+) m", log)
    assert ins is not None and float(ins.group(2)) <= demo.ins_max_error_m(float(ins.group(1))), log
    assert "demo passed: every step met its bound" in log
    for name in ("vehicle.ubx", "base.rtcm3", "dgps.csv", "imu.csv", "truth.csv", "ins.csv"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_dgps_bound() -> None:
    assert demo.dgps_problems([0.3, 0.5], [0.4, -0.2]) == []
    assert demo.dgps_problems([2.5, 2.5], [0.1, 0.1]) == ["horizontal RMS 2.50 m above 2.0 m"]
    assert demo.dgps_problems([0.1], [float("nan")]) == ["vertical RMS nan m above 4.0 m"]
    assert demo.dgps_problems([], []) == ["no DGPS epoch matched a simulated NAV-PVT epoch"]


def test_missing_nav_is_incomplete_not_passed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(demo, "dds_step", lambda seconds: demo.PASSED)
    monkeypatch.setattr(demo, "ins_step", lambda work, seconds: demo.PASSED)
    import argparse

    args = argparse.Namespace(seconds=1.0, gnss_seconds=1.0, ins_seconds=1.0, nav=tmp_path / "none.nav",
                              workdir=tmp_path)
    assert demo.run(args) == 1
    assert "demo INCOMPLETE: gnss skipped" in caplog.text and "demo passed" not in caplog.text
    monkeypatch.setattr(demo, "gnss_step", lambda work, nav, seconds: demo.FAILED)
    assert demo.run(args) == 1
    assert "demo FAILED: gnss" in caplog.text


def test_message_check_covers_every_message() -> None:
    """The DDS check (the demo's first step) sends one of each message that msg_defs defines."""
    defined = {p.stem for p in (Path(__file__).parents[2] / "msg_defs" / "insgps_msgs" / "msg").glob("*.msg")}
    assert defined and set(msgcheck.MESSAGE_NAMES) == defined
