"""A bag recorded live, replayed offline: the live run's forward solution back, and a better smoothed one.

    insgps run --simulate --duration 150 --record live.bag      (the whole graph, separate processes)
    insgps replay live.bag --config <the run's config folder>   (offline: forward filter + smoother)

Then three thesis-style error tables against the simulated drive's truth, after the 30 s the live
report also leaves for initialization and alignment: the real-time INS of the live run (InsState
at 64 Hz, as ``insgps run`` reports it), the offline forward filter and the offline smoother, with
the NEES of the two offline ones, and the live run's recorded corrections against the offline
forward filter's epochs. Run: ``.venv/bin/python benchmarks/run.py live_bag``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from insgps_ros.nodes.domains import lease_domain

DURATION_S = 150.0


def run() -> dict[str, Any]:
    import numpy as np

    from insgps_ros.flows.replay import replay
    from insgps_ros.nav.filter import evaluation as ev
    from insgps_ros.nav.gpstime import NS_PER_S
    from insgps_ros.nav.live import evaluate as live_ev
    from insgps_ros.nodes.bag_reader import read_run
    from insgps_ros.params.simulation import load_drive, load_simulation

    tmp = Path(tempfile.mkdtemp(prefix="bench_live_bag_"))
    try:
        bag = tmp / "live.bag"
        env = dict(os.environ, TMPDIR=str(tmp), ROS_DOMAIN_ID=str(lease_domain(151, 180).domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "insgps_ros.cli", "run", "--simulate", "--duration",
                              str(DURATION_S), "--record", str(bag), "--no-status"], env=env,
                             capture_output=True, text=True, timeout=1800)
        run_s = time.perf_counter() - t0
        if out.returncode != 0:
            raise RuntimeError(f"insgps run: exit {out.returncode}: {out.stderr[-3000:]}")
        run_dir = next(tmp.glob("insgps-run-*"))
        sim = load_simulation(run_dir / "simulation.yaml")
        traj = load_drive(sim).trajectory
        data = read_run(bag)
        live = live_ev.solution_of(data.ins_t, data.ins_pos, data.ins_vel, data.ins_q, data.ins_cov,
                                   data.ins_mode)
        t1 = time.perf_counter()
        res = replay(bag, config_dir=run_dir / "config")
        replay_s = time.perf_counter() - t1
        start = int(live.gps_ns[0]) + round(sim.report_settle_s * NS_PER_S)   # as insgps run reports it
        end = min(int(live.gps_ns[-1]), int(res.forward.gps_ns[-1]),
                  traj.start_gps_ns + round(traj.duration_s * NS_PER_S))
        tables: dict[str, Any] = {}
        for name, sol in (("live real-time INS", live), ("offline forward", res.forward),
                          ("offline smoothed", res.smoothed)):
            if sol is None:
                continue
            keep = (sol.gps_ns >= start) & (sol.gps_ns <= end)
            ref = live_ev.reference_of(traj, sol.gps_ns[keep])
            err = ev.errors(sol, ref, start, end)
            tab = ev.table(err)
            entry: dict[str, Any] = {"epochs": tab.n, **tab.as_dict()}
            if name != "live real-time INS":
                try:
                    c = ev.nees(sol, err)
                    entry["nees_share_in_band"] = round(c.share_in_band, 3)
                except Exception as exc:  # reported, not fatal: the tables are the figure
                    entry["nees"] = str(exc)
            tables[name] = entry
            print(f"   {name}:\n" + ev.markdown_tables(tab, digits=3), flush=True)
        # the live run's own forward solution back: its recorded corrections (every epoch it
        # published) against the offline forward filter's epochs (issue 12 item 2)
        from insgps_ros.flows import live_replay as lr

        live_epochs, offline_epochs = lr.corrections_from_bag(bag), lr.states_of_records(res.forward_epochs)
        agree = lr.compare(live_epochs, offline_epochs)
        print(f"   recorded corrections: {agree.line()}", flush=True)
        # the bag holds the run from its start (nodes/recorder_wait.py): its first block, the first
        # epoch of each, and the samples (lost ones: the tagger's count)
        samples = live_ev.sample_report(data.block_seq, data.block_index, data.block_n)
        start_of_run = {
            "first_raw_imu_sequence": int(data.block_seq.min()),
            "first_raw_imu_sample": int(data.block_index.min()),
            "blocks": samples.blocks, "samples": samples.samples, "lost_samples": samples.lost,
            "sequence_gaps": samples.sequence_gaps,
            "live_first_epoch_gps_ns": int(live_epochs.gps_ns[0]),
            "offline_first_epoch_gps_ns": int(offline_epochs.gps_ns[0]),
            "first_epochs_equal": bool(live_epochs.gps_ns[0] == offline_epochs.gps_ns[0]),
        }
        print(f"   start of the run: {start_of_run}", flush=True)
        live_vs_offline = {k: (round(v, 9) if isinstance(v, float) else v)
                           for k, v in vars(agree).items()}
        size = sum(f.stat().st_size for f in bag.iterdir() if f.is_file()) / 1e6
        return {"duration_s": DURATION_S, "run_wall_s": round(run_s, 1), "bag_mb": round(size, 1),
                "bag_topics": {k: v for k, v in sorted(data.counts.items())},
                "replay_wall_s": round(replay_s, 1), "replay_notes": res.notes, "mode": res.mode,
                "settle_s": sim.report_settle_s, "tables": tables,
                "live_corrections_vs_offline_forward": live_vs_offline, "start_of_run": start_of_run,
                "forward_rows_compared": int(np.count_nonzero((res.forward.gps_ns >= start)
                                                              & (res.forward.gps_ns <= end)))}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
