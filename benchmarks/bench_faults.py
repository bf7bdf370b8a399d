"""Load: the whole graph at 640 Hz for an hour, sampled every minute (issue 14 item 7).

Runs ``insgps run --simulate --record`` for ``INSGPS_BENCH_FAULTS_MIN`` minutes (default 60) on
its own leased ROS domain (``bench_daemon.start_graph``). Every minute it samples, per node process
(the five nodes, the recorder, the simulated receivers): CPU over that minute (user + system time
from /proc/<pid>/stat, % of one core) and resident memory (VmRSS from /proc/<pid>/status); and the
latency of that minute (the probe of ``bench_daemon``: the simulated world's true GPS time when the
mechanization published each 64 Hz InsState minus the time of the newest 640 Hz sample in it),
p50 / p99 / max. After the run, the bag's RawImuBlocks give the samples taken and lost per minute
(sequence and index gaps).

Figures: the per-minute table, the memory slope of each node (least squares over the minutes after
the first two, MB per hour: "memory flat" means near 0), the p99 of the first and the last third
(latency steady), samples lost overall, restarts, the machine's load average.
"""

from __future__ import annotations

import importlib.util
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

MINUTES = float(os.environ.get("INSGPS_BENCH_FAULTS_MIN", "60"))
NODES = ("timebase", "imu_sampler", "gps_parser", "mechanization", "ekf")
HERE = Path(__file__).resolve().parent


def _daemon_bench() -> Any:
    spec = importlib.util.spec_from_file_location("bench_daemon_probe", HERE / "bench_daemon.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _cpu_s(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _blocks_per_minute(bag: Path, t0_ns: int, minutes: int) -> list[dict[str, int]]:
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.nodes import topics

    reader = open_bag(bag)  # also reads a bag cut short (a recorder that died in the run)
    rows = []
    for msg in reader.messages({topics.RAW_IMU}):
        m = reader.deserialize(msg)
        rows.append((msg.log_time_ns, m.sequence, m.first_sample_index, m.num_samples))
    a = np.array(rows, dtype=np.int64)
    out = []
    for k in range(minutes):
        sel = a[(a[:, 0] >= t0_ns + k * 60 * 10**9) & (a[:, 0] < t0_ns + (k + 1) * 60 * 10**9)]
        if len(sel) < 2:
            out.append({"samples": int(sel[:, 3].sum()) if len(sel) else 0, "lost": -1, "sequence_gaps": -1})
            continue
        span = int(sel[-1, 2] + sel[-1, 3] - sel[0, 2])
        out.append(
            {
                "samples": int(sel[:, 3].sum()),
                "lost": span - int(sel[:, 3].sum()),
                "sequence_gaps": int(np.sum(np.diff(sel[:, 1]) != 1)),
            }
        )
    return out


def run() -> dict[str, object]:
    daemon = _daemon_bench()
    graph = daemon.start_graph(MINUTES * 60.0, [], "insgps-bench-faults-")
    proc, run_dir, bag, domain = graph.proc, graph.run_dir, graph.bag, graph.domain
    sim_file = run_dir / "simulation.yaml"
    probe = daemon.LatencyProbe(sim_file, domain)
    t0_wall_ns = time.time_ns()
    t0 = time.monotonic()
    minutes = int(MINUTES)
    table: list[dict[str, Any]] = []
    first_pids = json.loads((run_dir / "pids.json").read_text())
    prev_cpu = {n: _cpu_s(p) for n, p in first_pids.items()}
    for k in range(minutes):
        time.sleep(max(0.0, t0 + 60.0 * (k + 1) - time.monotonic()))
        pids = json.loads((run_dir / "pids.json").read_text())
        cpu_now = {n: _cpu_s(p) for n, p in pids.items()}
        cpu = {}
        for n, c in cpu_now.items():
            before = prev_cpu.get(n)
            if c is not None and before is not None and pids.get(n) == first_pids.get(n):
                cpu[n] = round(100.0 * (c - before) / 60.0, 1)
        prev_cpu = cpu_now
        now = time.monotonic()
        # the daemon's own latency: sample time to the mechanization's publication (bench_daemon)
        lat = np.array([r[1] for r in probe.latency_ms if now - 60.0 <= r[0] <= now])
        table.append(
            {
                "minute": k + 1,
                "cpu_percent": cpu,
                "cpu_percent_graph_5_nodes": round(sum(cpu.get(n, 0.0) for n in NODES), 1),
                "rss_mb": {n: round(r, 1) for n, p in pids.items() if (r := _rss_mb(p)) is not None},
                "latency_ms_p50": round(float(np.percentile(lat, 50)), 2) if len(lat) else None,
                "latency_ms_p99": round(float(np.percentile(lat, 99)), 2) if len(lat) else None,
                "latency_ms_max": round(float(lat.max()), 2) if len(lat) else None,
                "latency_samples": len(lat),
                "load_average_1": round(os.getloadavg()[0], 2),
            }
        )
        print(f"   minute {k + 1}: {json.dumps(table[-1])}", flush=True)
    output, _ = proc.communicate(timeout=600)
    probe.close()
    final_pids = json.loads((run_dir / "pids.json").read_text())
    restarted = sorted(n for n in first_pids if final_pids.get(n) != first_pids[n])
    per_minute_samples = _blocks_per_minute(bag, t0_wall_ns, minutes)
    for row, s in zip(table, per_minute_samples, strict=True):
        row["imu"] = s
    # memory slope per node after the first two minutes (MB per hour)
    slope: dict[str, float] = {}
    for name in (*NODES, "recorder"):
        ys = [r["rss_mb"].get(name) for r in table[2:]]
        xs = [r["minute"] for r in table[2:]]
        pts = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None]
        if len(pts) >= 3:
            px, py = np.array(pts).T
            slope[name] = round(float(np.polyfit(px, py, 1)[0]) * 60.0, 2)
    p99 = [r["latency_ms_p99"] for r in table if r["latency_ms_p99"] is not None]
    third = max(1, len(p99) // 3)
    import re

    m = re.search(r"\((\d+) lost\)", output)
    at = output.find("insgps run --simulate: the error table")
    report = output[at:] if at >= 0 else output
    return {
        "minutes": MINUTES,
        "exit_status": proc.returncode,
        "restarted": restarted,
        "samples_lost_report": int(m.group(1)) if m else None,
        "samples_lost_per_minute_max": max((s["lost"] for s in per_minute_samples), default=None),
        "rss_slope_mb_per_hour": slope,
        # the last minute that sampled the nodes (in the final one the launcher may be stopping them)
        "rss_mb_last_minute": next((r["rss_mb"] for r in reversed(table) if r["rss_mb"]), {}),
        "latency_ms_p99_first_third_median": round(float(np.median(p99[:third])), 2) if p99 else None,
        "latency_ms_p99_last_third_median": round(float(np.median(p99[-third:])), 2) if p99 else None,
        "cpu_percent_graph_5_nodes_median": (
            round(float(np.median([r["cpu_percent_graph_5_nodes"] for r in table])), 1) if table else None
        ),
        "per_minute": table,
        "report": report.strip().splitlines()[-12:],
    }
