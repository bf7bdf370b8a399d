"""Speed and memory of ``insgps process`` on a simulated 30-minute van test from raw 640 Hz volts.

The files are what a user brings (DESIGN.md formats): a 640 Hz IMU CSV of raw DAQ volts (the
simulated MotionPak, about 115 MB), RINEX 3.04 observation files of the remote and master
receivers (GPS L1 C/A, 1 Hz), the real broadcast navigation file of 2010-07-01, and (second run)
a 1 Hz dual-antenna heading CSV. The command runs as a user runs it, in its own process:

    insgps process --remote remote.obs --master master.obs --master-position X,Y,Z --nav nav.rnx
        --imu imu.csv [--heading heading.csv] --lever-arm 0.3,1.2,1.4
        --imu-calibration config/mechanization.yaml --config DIR --out out

(DIR holds a gnss.yaml with the simulated receivers' error budget.) Reported: wall and CPU
seconds (best of ``RUNS``: the two cores are shared with other work), the ratio to real time,
the peak resident memory of the process, and the same for a 20-minute run: the memory that grows
with the run is the stored solution (64 Hz states and the per-epoch matrices the smoother keeps),
measured as the difference (20 and 30 minutes: both align the heading 364 s in and run the second
pass over the same first 434 s, so the difference is the run's length alone; a 10-minute van does
not align before its end and has no second pass; each peak is the median of ``RSS_RUNS`` runs in
fresh children). Each timing has the load average of the shared machine beside it
(``os.getloadavg`` before and after the run). Run:
``.venv/bin/python benchmarks/run.py process``.
"""

from __future__ import annotations

import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from insgps_ros.io.imu.csv import ImuCsvWriter
from insgps_ros.io.rinex.write import ObsHeaderInfo, write_obs
from insgps_ros.nav import scenarios as sc
from insgps_ros.nav.gpstime import NS_PER_S, to_week_tow
from insgps_ros.params import imu_sampler, imu_sim, mechanization
from insgps_ros.params.scenarios import load_scenario

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENARIOS = Path(__file__).resolve().parent / "scenarios.yaml"
NAV = ROOT.parent / "shared" / "data" / "format_sample" / "nav.rnx"
RUNS = 2
RSS_RUNS = 3    # a run's peak varies by +-5 MB (allocator): the median of three fresh children


def _load_bench_filter() -> Any:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_filter_for_process", HERE / "bench_filter.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_filter_for_process"] = module
    spec.loader.exec_module(module)
    return module


def make_files(folder: Path, minutes: float) -> dict[str, Any]:
    """Simulate the van test and write the user's files into ``folder``."""
    bf = _load_bench_filter()
    cfg = load_scenario("van1", SCENARIOS, overrides={"minutes": minutes})
    traj = sc.trajectory(cfg)
    comp = mechanization.load_mechanization()
    channels, daq = imu_sampler.load_channels()
    t0 = time.perf_counter()
    with open(folder / "imu.csv", "w") as fh:
        writer = ImuCsvWriter(
            fh, "volts", [f"simulated MotionPak volts, van1 {minutes} min, seed {cfg.imu_seed}"]
        )
        imu = sc.simulate_imu(
            cfg,
            traj,
            imu_sim.load_motionpak_model(),
            channels,
            daq,
            comp.compensation,
            comp.design,
            comp.tolerance_ns,
            sink=writer.write,
        )
    settings = bf.scenario_settings(cfg)
    from insgps_ros.io.rinex import read_nav_file
    from insgps_ros.nav.gnss.ephemeris import EphemerisStore
    from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
    from insgps_ros.params.gnss_sim import load_simulation_config

    nav = read_nav_file(NAV)
    assert nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None
    store = EphemerisStore(settings.ephemeris, nav.ephemerides)
    gnss = sc.simulate_gnss(
        cfg,
        traj,
        store,
        KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta),
        load_simulation_config(),
    )
    write_obs(
        folder / "remote.obs", gnss.remote, ObsHeaderInfo(marker_name="REMOTE", program="bench_process")
    )
    write_obs(
        folder / "master.obs",
        gnss.master,
        ObsHeaderInfo(
            marker_name="MASTER",
            program="bench_process",
            approx_position_e_m=tuple(float(v) for v in gnss.master_pos_e),
        ),
    )
    shutil.copy(NAV, folder / "nav.rnx")
    with open(folder / "heading.csv", "w") as fh:
        fh.write("# simulated dual-antenna heading, 0.2 deg white noise\n")
        fh.write("gps_week,gps_tow_s,heading_deg,sigma_deg\n")
        for h in sc.simulate_heading(cfg, traj):
            w, tow = to_week_tow(h.gps_ns)
            fh.write(f"{w},{tow:.6f},{math.degrees(h.heading_rad):.4f},{math.degrees(h.sigma_rad):.3f}\n")
    conf = folder / "config"
    conf.mkdir(exist_ok=True)
    doc = yaml.safe_load((ROOT / "config" / "gnss.yaml").read_text())
    p = doc["gnss"]["ros__parameters"]
    p["pseudorange_sigma_floor_m"] = cfg.code_sigma_floor_m
    p["pseudorange_sigma_elevation_m"] = math.hypot(cfg.code_sigma_elevation_m, cfg.code_multipath_sigma_m)
    p["range_rate_sigma_floor_mps"] = cfg.doppler_sigma_floor_mps
    p["range_rate_sigma_elevation_mps"] = cfg.doppler_sigma_elevation_mps
    (conf / "gnss.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    return {
        "samples": imu.samples,
        "imu_csv_mb": round((folder / "imu.csv").stat().st_size / 1e6, 1),
        "master_position": ",".join(f"{v:.4f}" for v in gnss.master_pos_e),
        "lever_arm": ",".join(f"{v:g}" for v in cfg.lever_arm_b_m),
        "setup_s": round(time.perf_counter() - t0, 1),
        "span_s": (imu.rows_gps_ns_end[-1] - imu.rows_gps_ns_end[0]) / NS_PER_S,
    }


def run_command(folder: Path, files: dict[str, Any], heading: bool) -> dict[str, Any]:
    insgps = Path(sys.executable).parent / "insgps"
    cmd = [
        str(insgps),
        "process",
        "--remote",
        "remote.obs",
        "--master",
        "master.obs",
        f"--master-position={files['master_position']}",
        "--nav",
        "nav.rnx",
        "--imu",
        "imu.csv",
        f"--lever-arm={files['lever_arm']}",
        "--imu-calibration",
        str(ROOT / "config" / "mechanization.yaml"),
        "--config",
        "config",
        "--out",
        "out",
    ]
    if heading:
        cmd += ["--heading", "heading.csv"]
    best: dict[str, Any] | None = None
    for _ in range(RUNS):
        load_before = os.getloadavg()[0]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise RuntimeError(f"insgps process failed: {proc.stderr[-2000:]}")
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        rec = {
            "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2),
            "real_time_ratio": round(files["span_s"] / wall, 0),
            "peak_rss_mb": round(after.ru_maxrss / 1024.0, 0),
            "load_average_1min_before_after": [round(load_before, 2), round(os.getloadavg()[0], 2)],
            "stdout": proc.stdout.strip(),
        }
        if best is None or rec["wall_s"] < best["wall_s"]:
            best = rec
    assert best is not None
    report = (folder / "out" / "report.md").read_text()
    best["report_times"] = next((line for line in report.splitlines() if line.startswith("- time:")), "")
    return best


def _peak_rss_of(folder: Path, files: dict[str, Any], heading: bool) -> float:
    """Peak RSS (MB) of one run in a fresh child (ru_maxrss of RUSAGE_CHILDREN is a running maximum)."""
    code = (
        "import resource, subprocess, sys, json; r = subprocess.run(sys.argv[1:]); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    insgps = Path(sys.executable).parent / "insgps"
    cmd = [
        sys.executable,
        "-c",
        code,
        str(insgps),
        "process",
        "--remote",
        "remote.obs",
        "--master",
        "master.obs",
        f"--master-position={files['master_position']}",
        "--nav",
        "nav.rnx",
        "--imu",
        "imu.csv",
        f"--lever-arm={files['lever_arm']}",
        "--imu-calibration",
        str(ROOT / "config" / "mechanization.yaml"),
        "--config",
        "config",
        "--out",
        "out",
    ] + (["--heading", "heading.csv"] if heading else [])
    out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1]) / 1024.0


def run() -> dict[str, Any]:
    figures: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for minutes in (30.0, 20.0):
            folder = Path(tmp) / f"van{minutes:g}"
            folder.mkdir()
            files = make_files(folder, minutes)
            entry: dict[str, Any] = {
                "files": {k: v for k, v in files.items() if k not in ("master_position",)}
            }
            if minutes == 30.0:
                entry["dd_only"] = run_command(folder, files, heading=False)
                entry["with_heading"] = run_command(folder, files, heading=True)
            peaks = sorted(_peak_rss_of(folder, files, heading=False) for _ in range(RSS_RUNS))
            entry["peak_rss_mb_dd_only_runs"] = [round(p, 1) for p in peaks]
            entry["peak_rss_mb_dd_only"] = round(peaks[len(peaks) // 2], 0)
            figures[f"van1_{minutes:g}min"] = entry
    grow = figures["van1_30min"]["peak_rss_mb_dd_only"] - figures["van1_20min"]["peak_rss_mb_dd_only"]
    figures["peak_rss_growth_mb_per_min"] = round(grow / 10.0, 2)
    # what the run must keep per minute (3840 rows at 64 Hz, 60 GNSS epochs at 1 Hz):
    rows, epochs, n = 64 * 60, 60, 17
    solution_row = 8 + 3 * 8 + 3 * 8 + 3 * 8 + 32 + 8 + 3 * 3 * 8 + 3 * 8 + 3 * 8 + 4 * 8 + 81 * 8 / 64
    stored = {
        "two_output_solutions (forward, smoothed) per 64 Hz row B": solution_row,
        "forward nominal per 64 Hz row B (t, pos, vel, q, segment)": 12 * 8,
        "imu rows per 64 Hz row B (t, omega, f)": 7 * 8,
        "epoch per GNSS epoch B (phi, P-, P+, dx)": 3 * n * n * 8 + n * 8,
        "smoothed per GNSS epoch B (Ps, s, end)": n * n * 8 + 2 * n * 8,
    }
    per_min = (rows * (2 * solution_row + 12 * 8 + 7 * 8) + epochs * (4 * n * n * 8 + 3 * n * 8)) / 1e6
    figures["stored_solution_bytes"] = {k: round(v, 1) for k, v in stored.items()}
    figures["stored_solution_mb_per_min"] = round(per_min, 2)
    return figures


if __name__ == "__main__":
    print(run())
    np.set_printoptions()
