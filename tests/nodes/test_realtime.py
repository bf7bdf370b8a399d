"""realtime_priority (params/realtime.py): every thread of the node process in SCHED_FIFO, and the
RLIMIT_RTTIME guard that ends a runaway realtime thread. Run in child processes (never pytest's)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

_CHILD = r"""
import json, os, sys, threading, time
from insgps_ros.nodes.skeleton import _settle_process
from insgps_ros.params.spec import Params

class Log:
    def info(self, m): print("INFO", m, flush=True)
    def warning(self, m): print("WARN", m, flush=True)

class Node:
    def get_logger(self): return Log()

stop = threading.Event()
worker = threading.Thread(target=stop.wait, daemon=True)  # a thread made before, like DDS's
worker.start()
priority, burst, spin = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == "spin"
_settle_process(Node(), Params({"realtime_priority": priority, "realtime_max_burst_s": burst}, "test"))
policies = {t: os.sched_getscheduler(int(t)) for t in os.listdir("/proc/self/task")}
print(json.dumps({"fifo": sorted(set(p == os.SCHED_FIFO for p in policies.values())),
                  "threads": len(policies)}), flush=True)
if spin:
    end = time.monotonic() + 5.0
    while time.monotonic() < end:   # a runaway: never blocks
        pass
    print("survived", flush=True)
stop.set()
"""


def _fifo_allowed() -> bool:
    result = subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler(0, os.SCHED_FIFO, "
                             "os.sched_param(1))"], capture_output=True)
    return result.returncode == 0


def test_realtime_priority_puts_every_thread_in_fifo_and_zero_does_not() -> None:
    if not _fifo_allowed():
        pytest.skip("SCHED_FIFO is not permitted here (no CAP_SYS_NICE / rtprio limit)")
    rt = subprocess.run([sys.executable, "-c", _CHILD, "20", "5.0", "idle"], capture_output=True, text=True,
                        timeout=60)
    assert rt.returncode == 0, rt.stderr
    assert '"fifo": [true]' in rt.stdout and "SCHED_FIFO priority 20" in rt.stdout
    normal = subprocess.run([sys.executable, "-c", _CHILD, "0", "5.0", "idle"], capture_output=True,
                            text=True, timeout=60)
    assert normal.returncode == 0 and '"fifo": [false]' in normal.stdout


def test_a_runaway_realtime_thread_is_stopped_by_the_kernel() -> None:
    if not _fifo_allowed():
        pytest.skip("SCHED_FIFO is not permitted here (no CAP_SYS_NICE / rtprio limit)")
    # 0.2 s without blocking at FIFO priority: the kernel sends SIGXCPU (then SIGKILL)
    spin = subprocess.run([sys.executable, "-c", _CHILD, "10", "0.2", "spin"], capture_output=True,
                          text=True, timeout=60)
    assert '"fifo": [true]' in spin.stdout
    assert "survived" not in spin.stdout
    assert spin.returncode in (-signal.SIGXCPU, -signal.SIGKILL), (spin.returncode, spin.stderr)
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # pytest itself untouched


def test_the_environment_overrides_the_priority_and_bad_values_are_refused(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from insgps_ros.params import realtime
    from insgps_ros.params.spec import ConfigError

    monkeypatch.delenv(realtime.REALTIME_PRIORITY_ENV, raising=False)
    assert realtime.priority_from_environment() is None
    monkeypatch.setenv(realtime.REALTIME_PRIORITY_ENV, "0")
    assert realtime.priority_from_environment() == 0
    monkeypatch.setenv(realtime.REALTIME_PRIORITY_ENV, " 30 ")
    assert realtime.priority_from_environment() == 30
    for bad, said in (("100", "outside 0..99"), ("-1", "outside 0..99"), ("fifo", "not an integer")):
        monkeypatch.setenv(realtime.REALTIME_PRIORITY_ENV, bad)
        with pytest.raises(ConfigError, match=f"INSGPS_REALTIME_PRIORITY.*{said}"):
            realtime.priority_from_environment()


def test_the_ekf_is_realtime_below_the_latency_path_and_the_environment_covers_it() -> None:
    """In the normal class a loaded machine let the ekf lag past the mechanization's history_s
    (its corrections refused): it runs at FIFO too, below the sampler and the mechanization so a
    filter burst cannot delay a 64 Hz block, and INSGPS_REALTIME_PRIORITY reaches it."""
    from insgps_ros.nodes.launch import REALTIME_NODES
    from insgps_ros.params import ekf, imu_sampler, mechanization
    from insgps_ros.params.files import config_path
    from insgps_ros.params.spec import load_node

    shipped = {m.NODE: m.load_params().integer("realtime_priority") for m in (ekf, mechanization)}
    shipped["imu_sampler"] = load_node(config_path(imu_sampler.FILE), imu_sampler.NODE,
                                       imu_sampler.SPECS).integer("realtime_priority")
    assert 0 < shipped["ekf"] < min(shipped["imu_sampler"], shipped["mechanization"]), shipped
    assert set(REALTIME_NODES) == {"imu_sampler", "mechanization", "ekf"}
