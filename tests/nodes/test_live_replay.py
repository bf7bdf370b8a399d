"""``insgps replay BAG --live``: the sample bag through the running graph (mechanization + ekf as
processes over DDS on the bag's /clock, the player publishing the raw topics) gives the offline
forward filter's states back at every epoch, to numerical noise; the recorded bag holds the
outputs downstream tools read (NavSatFix per epoch, Imu at 64 Hz)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.flows import live_replay as lr
from insgps_ros.flows.replay import replay
from insgps_ros.io.bags.reader import open_bag
from insgps_ros.nodes import topics
from tests.conftest import SHARED_DATA

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "format_sample_3min"
LEVER = "0.25,1.10,1.35"
# the player's pace (insgps replay --rate): every node works on the bag's /clock and GPS times, and the
# launcher waits until each node has taken every block, so the pace changes how long, not what is
# compared (3x: 68 s of play for the 3-minute bag, 6x: 36 s; at 6x, load 6: 180 of 180 epochs
# matched, 7234 Imu rows against 7551 at 3x)
RATE = "6"


def test_live_replay_matches_the_offline_forward_filter(tmp_path: Path, ros_domain_env: dict[str, str]
                                                        ) -> None:
    out = tmp_path / "live.bag"
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "insgps_ros.cli", "replay", str(SAMPLE), "--live", "--rate", RATE,
         f"--lever-arm={LEVER}", "--record", str(out), "--run-dir", str(run_dir)],
        env=ros_domain_env, capture_output=True, text=True, timeout=400,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "live vs offline forward at" in proc.stdout, proc.stdout
    live = lr.corrections_from_bag(out)
    offline = lr.states_of_records(replay(SAMPLE, run_dir / "config").forward_epochs)
    a = lr.compare(live, offline)
    print(f"\n{a.line()}")
    # every epoch of the offline pass is there: the live filter starts where it starts (one
    # initialization rule), and publishes each epoch of the catch-up batch after the levelling
    assert a.first_gps_ns == int(offline.gps_ns[0])
    assert a.matched >= a.offline_epochs - 3 and a.only_live == 0 and a.only_offline <= 3
    # the same computation: micrometres and microdegrees (float summation order, sequential vs joint
    # update of a heading arriving 60 ns before its GNSS epoch); a wrong unit, a lost or reordered
    # epoch gives centimetres to kilometres
    assert a.pos_max_m < 1e-3 and a.vel_max_mps < 1e-3 and a.att_max_deg < 1e-3
    bag = open_bag(out)
    counts = {t: bag.count(t) for t in bag.topics}
    assert counts[topics.FIX] == len(live)
    assert counts[topics.RAW_IMU] == open_bag(SAMPLE).count(topics.RAW_IMU)
    # Imu at 64 Hz from the first correction the mechanization could apply on: 180 s minus the
    # 60 s levelling, minus what the ekf lags after its catch-up batch (60 epochs at once; at 3x on
    # a 2-core machine at load 16: 89 s of Imu rows, 5698; at 6x, load 6: 7234; a correction older than the
    # mechanization's history_s is refused, it waits for a newer one)
    assert counts[topics.IMU] > 64 * 60


def _states(t_s: list[float], offset_m: float = 0.0, yaw_rad: float = 0.0) -> lr.EpochStates:
    n = len(t_s)
    pos = np.tile([4e6, 3e6, 3e6], (n, 1)) + np.round(np.array(t_s))[:, None] * 10.0
    pos[:, 0] += offset_m
    q = np.tile([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)], (n, 1))
    t_ns = np.round(np.array(t_s) * 1e9).astype(np.int64)
    return lr.EpochStates(t_ns, ["gnss"] * n, pos, np.zeros((n, 3)), q)


def test_compare_measures_what_differs_and_what_is_missing() -> None:
    offline = _states([1.0, 2.0, 3.0, 4.0, 5.0])
    live = _states([2.0 + 40e-9, 3.0, 5.0, 7.0], offset_m=0.002, yaw_rad=np.radians(0.01))
    a = lr.compare(live, offline)
    assert (a.matched, a.only_live, a.only_offline) == (3, 1, 1)      # 7.0 unmatched; 4.0 not published
    assert abs(a.pos_max_m - 0.002) < 1e-9 and abs(a.pos_rms_m - 0.002) < 1e-9
    assert abs(a.att_max_deg - 0.01) < 1e-7
    assert lr.compare(_states([]), offline).matched == 0


def _cut(src: Path, dst: Path, end_tow_s: float) -> Path:
    """The CSV up to a GPS time of week (comments and header kept)."""
    lines = src.read_text().splitlines()
    out, header = [], None
    for line in lines:
        if line.startswith("#") or header is None:
            out.append(line)
            if not line.startswith("#"):
                header = line.split(",").index("gps_tow_s")
            continue
        if float(line.split(",")[header]) < end_tow_s:
            out.append(line)
    dst.write_text("\n".join(out) + "\n")
    return dst


def test_files_played_through_the_graph_match_insgps_process(tmp_path: Path, ros_domain_env: dict[str, str]
                                                             ) -> None:
    """Item 2c: the files insgps process takes, as receivers and DAQ through the running graph: the
    recorded NavSatFix and Imu are insgps process's forward solution (135 s of format_sample: the
    60 s static levelling, then 75 s of the drive)."""
    from insgps_ros.cli import main
    from insgps_ros.io.trajectory.csv import read_trajectory

    d = SHARED_DATA / "format_sample"
    if not (d / "imu.csv").is_file():
        pytest.skip(f"{d} is absent")
    imu = _cut(d / "imu.csv", tmp_path / "imu.csv", 417735.0)
    heading = _cut(d / "heading.csv", tmp_path / "heading.csv", 417735.0)
    files = ["--remote", str(d / "remote.obs"), "--master", str(d / "master.obs"),
             "--master-position=-1640342.2869,-3667321.4890,4938626.0607", "--nav", str(d / "nav.rnx"),
             "--imu", str(imu), "--heading", str(heading), f"--lever-arm={LEVER}"]
    out, run_dir = tmp_path / "live.bag", tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "insgps_ros.cli", "replay", "--live", *files, "--rate", RATE,
                           "--record", str(out), "--run-dir", str(run_dir)],
                          env=ros_domain_env, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # insgps process on the same files; the offline replay of the bag the files became gives its rows
    assert main(["process", *files, "--out", str(tmp_path / "p")]) == 0
    offline = replay(run_dir / "input.bag", run_dir / "config")
    proc_fwd = read_trajectory(tmp_path / "p" / "forward.csv")
    assert np.array_equal(proc_fwd.gps_ns, offline.forward.gps_ns)
    assert np.allclose(proc_fwd.values["lat_deg"], np.degrees(offline.forward.lat_rad), atol=1.5e-9, rtol=0)
    assert np.allclose(proc_fwd.values["heading_deg"], np.degrees(offline.forward.heading_rad), atol=1.5e-5,
                       rtol=0)
    epochs = lr.states_of_records(offline.forward_epochs)
    fix = lr.fixes_against(out, epochs)
    imu_a = lr.imu_against(out, offline.forward)
    print(f"\n{fix.line()}\n{imu_a.line()}")
    assert fix.compared >= 135 - 5 and fix.pos_max_m < 1e-3
    # the recorder keeps every ephemeris of the bursts the player sends (keep-all reader)
    assert open_bag(out).count(topics.EPHEMERIS) == open_bag(run_dir / "input.bag").count(topics.EPHEMERIS)
    # the real-time Imu: rows computed before the latest correction arrived differ by that correction
    # (20-40 % of the rows: the ekf holds 0.2 s of data; one epoch's attitude correction while
    # driving is ~1e-3 deg: measured p50 2.5e-4, p95 1.0e-3, max 1.6e-3 deg over 75 s of driving)
    assert imu_a.compared > 64 * 50 and imu_a.att_p95_deg < 2e-3 and imu_a.att_max_deg < 1e-2
