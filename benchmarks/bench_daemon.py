"""The daemon on simulated hardware: CPU of each node, end-to-end latency, accuracy (issue 11).

Runs ``insgps run --simulate --record`` for ``INSGPS_BENCH_DAEMON_S`` seconds (default 240) on its
own ROS domain and measures, between 40 s after the start and 10 s before the end:

- CPU per node process (user + system time from /proc/<pid>/stat) as % of one core, and the
  sum over the five nodes (the graph); the simulated hardware (sim_receivers, and the simulated
  DAQ's MotionPak model inside the imu_sampler) and the recorder are listed apart from it;
- latency from sample time to the published navigation output: a probe subscribes to the
  mechanization's 64 Hz InsState and takes, for each message, the time of the newest 640 Hz sample
  in that output (its stamp + the low-pass delay - T/2, :mod:`insgps_ros.nav.imu.compensation`)
  against the simulated world's true GPS time at three points: when the mechanization published
  it (the DDS source timestamp: the daemon's own latency, what the targets are about), when the
  probe's DDS layer received it, and when the probe's Python callback ran (which adds the probe's
  own scheduling on a busy machine); p50 / p99 / p99.9 / max and a histogram of each;
- the ekf's lag behind the IMU: for each FilterCorrection, the simulated world's true GPS time when
  the ekf published it (DDS source timestamp) minus its epoch, over the corrections published from
  5 s after the first one (the first is the catch-up batch after the levelling, its lag listed
  apart); and the mechanization's own counts from its last ``/diagnostics`` (corrections applied,
  refused as older than its row history: ``corrections_too_old``, superseded, waiting for rows);
- the run's own report: samples lost, time-tag errors, navigation errors against the truth.

The machine's load average is saved with the figures: other processes on a shared 2-core machine
move the latency tail.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from insgps_ros.nodes.domains import DomainLease, lease_domain

DURATION_S = float(os.environ.get("INSGPS_BENCH_DAEMON_S", "240"))
# INSGPS_BENCH_REALTIME_PRIORITY: run with this realtime_priority for the imu_sampler and the
# mechanization (0: the normal time-sharing class) instead of the shipped config's
# (the ekf keeps ekf.yaml's, FIFO 10: below theirs by design)
_RT = os.environ.get("INSGPS_BENCH_REALTIME_PRIORITY")
REALTIME_PRIORITY = int(_RT) if _RT else None
NODES = ("timebase", "imu_sampler", "gps_parser", "mechanization", "ekf")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class LatencyProbe:
    def __init__(self, sim_file: Path, domain: str) -> None:
        os.environ["ROS_DOMAIN_ID"] = domain
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from insgps_msgs.msg import FilterCorrection, InsState
        from rclpy.node import Node

        from insgps_ros.nodes import qos, topics
        from insgps_ros.params.mechanization import load_mechanization
        from insgps_ros.params.simulation import load_simulation

        self.world = load_simulation(sim_file).world()
        design = load_mechanization(sim_file.parent / "config" / "mechanization.yaml").design
        self.offset_ns = design.delay_ns - design.sample_period_ns // 2
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node: Any = Node("latency_probe", context=self.context)
        # (monotonic s, latency at publish, at DDS reception, at the callback) in ms
        self.latency_ms: list[tuple[float, float, float, float]] = []
        self.node.create_subscription(InsState, topics.INS_STATE, self._on_state, qos.SENSOR)
        # (monotonic s of reception, lag of the ekf at publication in s) per FilterCorrection
        self.correction_lag: list[tuple[float, float]] = []
        self.mechanization_counts: dict[str, str] = {}
        self.node.create_subscription(FilterCorrection, topics.CORRECTION, self._on_correction,
                                      qos.EPOCH_OUTPUTS)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, 50)
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_state(self, msg: Any, info: Any) -> None:
        mono = time.monotonic_ns()
        now = self.world.true_gps_ns(mono)
        # the DDS timestamps are CLOCK_REALTIME: onto CLOCK_MONOTONIC, then the simulated world
        real_minus_mono = time.clock_gettime_ns(time.CLOCK_REALTIME) - mono
        published = self.world.true_gps_ns(int(info["source_timestamp"]) - real_minus_mono)
        received = self.world.true_gps_ns(int(info["received_timestamp"]) - real_minus_mono)
        newest_sample = int(msg.gps_time_ns) + self.offset_ns
        self.latency_ms.append(
            (
                mono / 1e9,
                (published - newest_sample) / 1e6,
                (received - newest_sample) / 1e6,
                (now - newest_sample) / 1e6,
            )
        )

    def _on_correction(self, msg: Any, info: Any) -> None:
        mono = time.monotonic_ns()
        real_minus_mono = time.clock_gettime_ns(time.CLOCK_REALTIME) - mono
        published = self.world.true_gps_ns(int(info["source_timestamp"]) - real_minus_mono)
        self.correction_lag.append((mono / 1e9, (published - int(msg.gps_time_ns)) / 1e9))

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.name == "insgps/mechanization":
                self.mechanization_counts = {kv.key: kv.value for kv in status.values}

    def ekf_figures(self) -> dict[str, object]:
        """The ekf's lag behind the IMU and the mechanization's correction counts."""
        lag = np.array(self.correction_lag).reshape(-1, 2)
        steady = lag[lag[:, 0] >= lag[0, 0] + 5.0, 1] if len(lag) else np.zeros(0)
        pc = np.percentile(steady, [50, 90, 99]) if len(steady) else None
        counts = self.mechanization_counts
        return {
            "corrections_received": len(lag),
            "first_correction_lag_s": round(float(lag[0, 1]), 3) if len(lag) else None,
            "ekf_lag_s_after_catch_up": None if pc is None else {
                "p50": round(float(pc[0]), 3), "p90": round(float(pc[1]), 3), "p99": round(float(pc[2]), 3),
                "max": round(float(steady.max()), 3), "corrections": len(steady),
            },
            # a count the mechanization never incremented is not in its diagnostics: 0
            "mechanization_corrections": {
                k: int(counts.get(k, 0)) for k in ("corrections_applied", "corrections_too_old",
                                                    "corrections_superseded", "corrections_waiting_for_rows",
                                                    "bad_corrections")
            } if counts else None,
        }

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.2)
            except Exception:
                return

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _stats(x: np.ndarray) -> dict[str, float] | None:
    if not len(x):
        return None
    pc = np.percentile(x, [50, 90, 99, 99.9])
    return {
        "p50": round(float(pc[0]), 2),
        "p90": round(float(pc[1]), 2),
        "p99": round(float(pc[2]), 2),
        "p99.9": round(float(pc[3]), 2),
        "max": round(float(x.max()), 2),
        "share_over_10ms": round(float(np.mean(x > 10.0)), 5),
    }


def _histogram(x: np.ndarray) -> dict[str, int]:
    edges = [0, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30, 50, 100, float("inf")]
    counts, _ = np.histogram(x, bins=edges)
    return {f"{lo:g}-{hi:g} ms": int(c) for lo, hi, c in zip(edges[:-1], edges[1:], counts, strict=True)}


class Graph(NamedTuple):
    """A running ``insgps run --simulate --record`` and where it writes."""

    proc: subprocess.Popen[str]
    run_dir: Path
    bag: Path
    domain: str
    lease: DomainLease  # held until the benchmark process ends


def start_graph(duration_s: float, config_args: list[str], prefix: str) -> Graph:
    """Start the simulated graph on a leased ROS domain; return once the launcher wrote pids.json."""
    root = Path(tempfile.mkdtemp(prefix=prefix))
    run_dir, bag = root / "run", root / "bag"
    lease = lease_domain(121, 150)  # tests lease 1..120
    domain = str(lease.domain_id)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "insgps_ros.cli",
            "run",
            "--simulate",
            "--duration",
            f"{duration_s:g}",
            "--record",
            str(bag),
            "--run-dir",
            str(run_dir),
            "--no-status",
            *config_args,
        ],
        env=dict(os.environ, ROS_DOMAIN_ID=domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    while not (run_dir / "pids.json").is_file() and proc.poll() is None:
        time.sleep(0.2)
    return Graph(proc, run_dir, bag, domain, lease)


def run() -> dict[str, object]:
    config_args: list[str] = []
    if REALTIME_PRIORITY is not None:  # the shipped config with another realtime_priority
        config = Path(tempfile.mkdtemp(prefix="insgps-bench-daemon-config-")) / "config"
        shutil.copytree(Path(__file__).resolve().parent.parent / "config", config)
        for name in ("imu_sampler.yaml", "mechanization.yaml"):
            text = (config / name).read_text()
            (config / name).write_text(
                re.sub(r"(\n\s+realtime_priority:\s*)\d+", rf"\g<1>{REALTIME_PRIORITY}", text)
            )
        config_args = ["--config", str(config)]
    graph = start_graph(DURATION_S, config_args, "insgps-bench-daemon-")
    proc, run_dir, domain = graph.proc, graph.run_dir, graph.domain
    sim_file = run_dir / "simulation.yaml"
    t_start = time.monotonic()  # the graph has started: --duration counts from about here
    probe = LatencyProbe(sim_file, domain)  # (its rclpy start takes seconds on a loaded machine)
    time.sleep(max(40.0 - (time.monotonic() - t_start), 0.0))
    pids = json.loads((run_dir / "pids.json").read_text())
    cpu0 = {name: _cpu_s(pid) for name, pid in pids.items()}
    sim_pid = pids.pop("sim_receivers", None)
    sim0 = _cpu_s(sim_pid) if sim_pid else None
    w0 = time.monotonic()
    loads = []  # the 1-minute load average every 10 s of the measurement
    stop_at = t_start + max(DURATION_S - 10.0, 50.0)  # 10 s before the launcher stops the graph
    while time.monotonic() < stop_at:
        time.sleep(min(10.0, max(stop_at - time.monotonic(), 0.0)))
        loads.append(os.getloadavg()[0])
    pids_end = json.loads((run_dir / "pids.json").read_text())
    pids_end.pop("sim_receivers", None)
    restarted = sorted(n for n in pids if pids_end.get(n) != pids[n])
    cpu1 = {name: _cpu_s(pid) for name, pid in pids.items() if name not in restarted}
    sim1 = _cpu_s(sim_pid) if sim_pid else None
    wall = time.monotonic() - w0
    w_end = time.monotonic()
    load = os.getloadavg()
    output, _ = proc.communicate(timeout=DURATION_S + 300)
    probe.close()
    cpu = {n: round(100.0 * (cpu1[n] - cpu0[n]) / wall, 1) for n in cpu1}
    rows = np.array([r for r in probe.latency_ms if t_start + 40.0 <= r[0] <= w_end]).reshape(-1, 4)
    report = (
        output[output.find("insgps run --simulate: the error table") :]
        if "error table" in output
        else output[-2000:]
    )
    figures: dict[str, object] = {
        "duration_s": DURATION_S,
        "cpu_percent_of_one_core": cpu,
        "cpu_percent_graph_5_nodes": round(sum(cpu.get(n, 0.0) for n in NODES), 1),
        "cpu_percent_simulated_receivers": (
            round(100.0 * (sim1 - sim0) / wall, 1) if sim0 is not None and sim1 is not None else None
        ),
        "restarted_during_measurement": restarted,
        "latency_ms_published": _stats(rows[:, 1]),
        "latency_ms_received_by_dds": _stats(rows[:, 2]),
        "latency_ms_probe_callback": _stats(rows[:, 3]),
        "latency_samples": len(rows),
        "latency_histogram_published": _histogram(rows[:, 1]),
        "load_average_1_5_15": [round(x, 2) for x in load],
        "load_average_1min_during": {
            "mean": round(float(np.mean(loads)), 2) if loads else None,
            "min": round(float(np.min(loads)), 2) if loads else None,
            "max": round(float(np.max(loads)), 2) if loads else None,
        },
        "ekf": probe.ekf_figures(),
        "realtime_priority": REALTIME_PRIORITY if REALTIME_PRIORITY is not None else "shipped config",
        "exit_status": proc.returncode,
        "report": report.strip().splitlines(),
    }
    m = re.search(r"\((\d+) lost\)", output)
    figures["samples_lost"] = int(m.group(1)) if m else None
    return figures
