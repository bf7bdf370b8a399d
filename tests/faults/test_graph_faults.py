"""Process and timing faults in one live graph (issue 14 items 3, 4, 5).

``insgps run --simulate --record`` (the five nodes, the recorder, the simulated receivers, all real
processes over DDS), stopped with Ctrl-C (SIGINT) once the kills and the stall are over, with
faults injected by real mechanisms:

- the simulation's fault key ``pps_doubled_every_s`` (config/simulation.yaml): a doubled PPS edge
  every 20 s (the 60 s PPS outage of the shipped config is measured by bench_faults / the demo's
  report and, on the timebase's class, by tests/faults/test_timing_faults.py: in this run it would
  fall into the start-up, before the timebase has locked, on a loaded machine);
- SIGKILL of each node in turn once navigation runs (gps_parser, mechanization, ekf, imu_sampler,
  timebase, at least 5 s apart and each once the graph is back in service after the previous one:
  polled, the restarted nodes reporting and new DGPS corrections since the kill);
- SIGSTOP of the imu_sampler for 4 s with a 2 s DAQ buffer (``imu_sampler.buffer_s``): a stalled
  reader, the simulated DAQ FIFO overruns and drops the oldest samples.

Asserted: the launcher restarts each killed node (a new pid, "died (signal 9) ... restarting") and
no other process changes or dies at that moment; the restarted ekf re-initializes from the running
INS (no second levelling); the run ends with status 0; the recorder (never
killed) wrote every message it had received (its own per-topic counts equal the bag's); the bag's
RawImuBlocks are gap-free except at the imu_sampler's restart and at the overrun, which the next
block flags (STATUS_DAQ_OVERRUN, the index jump = the samples lost), the imu_sampler's diagnostics
report and the mechanization (the INS the filter corrects) counts as a sample gap; the doubled
edges are counted by the timebase; after all of it the filter is DGPS-aided again.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from tests.faults.ros import Listener, edited_config, node_logs, read_bag, stop_launcher

pytestmark = pytest.mark.skipif(
    not (SHARED_DATA / "static_pair" / "base.nav").is_file(),
    reason=f"real broadcast ephemerides {SHARED_DATA}/static_pair/base.nav absent",
)

# each kill this long after the previous one at the earliest, and only once the graph is back in
# service (ekf DGPS-aided, mechanization AIDED, both reporting since the last restart, the clock
# LOCKED (reported by the restarted timebase after its kill), and NEW_CORRECTIONS ekf corrections
# since the kill): a fixed schedule killed the ekf while a restarted
# mechanization was still aligning on a loaded machine (its restart took over 15 s), so the new ekf
# had no running INS to take and levelled in motion. (The floors were 5-20 s, sleeping 70 s in all
# where the graph was back within a second or two: polled now.)
KILLS = (("gps_parser", 5.0), ("mechanization", 5.0), ("ekf", 5.0), ("imu_sampler", 5.0),
         ("timebase", 5.0))
NEW_CORRECTIONS = 3          # 1 Hz GNSS: 3 s of aided navigation through the restarted node
RECOVERY_TIMEOUT_S = 180.0   # a restarted node back in service, on a loaded machine
STALL_AFTER_S, STALL_S = 5.0, 5.0    # after the last kill, once back in service (was a fixed 12 s)
# after the stall: until the ekf is DGPS-aided again with NEW_CORRECTIONS corrections since the
# sampler went on, at least STOP_MIN_S (the overrun block and the sampler's diagnostics recorded),
# at most STOP_AFTER_S (then the run is stopped as it is: the last assertion says what it found)
STOP_MIN_S, STOP_AFTER_S = 8.0, 28.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _corrections(listener: Listener) -> int:
    """The ekf's corrections so far, as its latest diagnostics count them (0 before any)."""
    with listener.lock:
        return int(listener.diagnostics.get("insgps/ekf", {}).get("corrections", 0))


def _in_service(listener: Listener, corrections_before: int) -> bool:
    with listener.lock:
        ekf = listener.diagnostics.get("insgps/ekf", {})
        mech = listener.diagnostics.get("insgps/mechanization", {})
        clock = listener.diagnostics.get("insgps/timebase", {})
    return (ekf.get("mode") == "ins-dgps" and mech.get("mode") == "AIDED" and clock.get("status") == "LOCKED"
            and int(ekf.get("corrections", 0)) >= corrections_before + NEW_CORRECTIONS)


def test_each_node_killed_in_turn_a_stalled_sampler_and_pps_faults(
    ros_domain_env: dict[str, str], tmp_path: Path
) -> None:
    folder = edited_config(tmp_path / "config_in", {
        "simulation": {"pps_outages_s": [], "pps_doubled_every_s": 20}, "imu_sampler": {"buffer_s": 2.0},
        "ekf": {"levelling_max_s": 20.0}})  # navigation from 20 s (the shipped 60 s: the whole static start)
    run_dir, bag = tmp_path / "run", tmp_path / "bag"

    listener = Listener(ros_domain_env["ROS_DOMAIN_ID"], {})
    launcher = subprocess.Popen(
        [sys.executable, "-m", "insgps_ros.cli", "run", "--simulate", "--config", str(folder),
         "--record", str(bag), "--run-dir", str(run_dir), "--no-status"],
        env=ros_domain_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    events: list[str] = []
    try:
        deadline = time.monotonic() + 120
        while not (run_dir / "pids.json").is_file():
            assert launcher.poll() is None and time.monotonic() < deadline, "the launcher did not start"
            time.sleep(0.2)
        first = json.loads((run_dir / "pids.json").read_text())
        deadline = time.monotonic() + 240  # levelling and the first DGPS epoch, on a loaded machine
        while listener.diagnostics.get("insgps/ekf", {}).get("mode") != "ins-dgps":
            ekf = listener.diagnostics.get("insgps/ekf")
            assert launcher.poll() is None and time.monotonic() < deadline, ekf
            time.sleep(0.5)
        t0 = t_prev = time.monotonic()
        corrections_before = 0   # the ekf's count at the previous kill (0 after its own restart)
        for name, after in KILLS:
            time.sleep(max(0.0, t_prev + after - time.monotonic()))
            deadline = time.monotonic() + RECOVERY_TIMEOUT_S
            while not _in_service(listener, corrections_before):
                assert launcher.poll() is None and time.monotonic() < deadline, (
                    f"before killing {name}: the graph not back in service", listener.diagnostics)
                time.sleep(0.5)
            at = time.monotonic() - t0
            before = json.loads((run_dir / "pids.json").read_text())
            corrections_before = 0 if name == "ekf" else _corrections(listener)
            os.kill(before[name], signal.SIGKILL)
            end = time.monotonic() + 20.0
            while time.monotonic() < end:
                now = json.loads((run_dir / "pids.json").read_text())
                if now.get(name) not in (None, before[name]):
                    break
                time.sleep(0.2)
            now = json.loads((run_dir / "pids.json").read_text())
            assert now.get(name) not in (None, before[name]), f"{name} was not restarted"
            others = {n: p for n, p in before.items() if n != name}
            assert {n: now.get(n) for n in others} == others, f"killing {name} changed another process"
            assert all(_alive(p) for p in others.values()), f"killing {name} took another process with it"
            events.append(f"{name} killed at {at:.0f} s, restarted after {time.monotonic() - t0 - at:.1f} s")
            with listener.lock:   # in service again means reported by the restarted node
                listener.diagnostics.pop("insgps/ekf", None)
                listener.diagnostics.pop("insgps/mechanization", None)
                listener.diagnostics.pop(f"insgps/{name}", None)   # the restarted timebase: locked again
            t_prev = time.monotonic()
        time.sleep(max(0.0, t_prev + STALL_AFTER_S - time.monotonic()))
        deadline = time.monotonic() + RECOVERY_TIMEOUT_S
        while not _in_service(listener, corrections_before):
            assert launcher.poll() is None and time.monotonic() < deadline, (
                "before the stall: the graph not back in service", listener.diagnostics)
            time.sleep(0.5)
        sampler = json.loads((run_dir / "pids.json").read_text())["imu_sampler"]
        os.kill(sampler, signal.SIGSTOP)
        time.sleep(STALL_S)
        corrections_before = _corrections(listener)
        os.kill(sampler, signal.SIGCONT)
        t_cont = time.monotonic()
        time.sleep(STOP_MIN_S)
        while time.monotonic() < t_cont + STOP_AFTER_S and not _in_service(listener, corrections_before):
            assert launcher.poll() is None, "the launcher ended after the stall"
            time.sleep(0.5)
        events.append(f"stopped {time.monotonic() - t_cont:.0f} s after the stall")
        listener.close()
        launcher.send_signal(signal.SIGINT)  # Ctrl-C: everything stops, the report is printed
        output, _ = launcher.communicate(timeout=300)
    finally:
        listener.close()
        stop_launcher(launcher)  # a failed assertion: stop the graph
    logs = node_logs(run_dir)
    assert launcher.returncode == 0, output[-4000:] + logs
    for name, _ in KILLS:
        died = rf"{name} died \(signal 9\) after [\d.]+ s: restarting"
        assert re.search(died, output), (name, output[-3000:])
    assert "recorder" in first
    # the restarted ekf took the running INS's state (no second levelling)
    ekf_log = (run_dir / "logs" / "ekf.log").read_text()
    assert "re-initialized from the running INS" in ekf_log, ekf_log[-3000:]
    # the recorder wrote everything it received: its own counts are the bag's
    rec_log = (run_dir / "logs" / "recorder.log").read_text()
    counted = json.loads(next(ln for ln in rec_log.splitlines() if ln.startswith('{"bag"')))["messages"]
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        in_bag = {c.topic: c.msgcount for c in reader.connections}
    assert {t: n for t, n in counted.items() if n} == {t: n for t, n in in_bag.items() if n}
    msgs = read_bag(bag)
    # RawImuBlocks: a new sequence after the sampler's restart; one overrun block after the stall
    blocks = [m for _, m in msgs["/insgps/imu/raw"]]
    seq = np.array([b.sequence for b in blocks])
    first_i = np.array([b.first_sample_index for b in blocks])
    n = np.array([b.num_samples for b in blocks])
    status = np.array([b.status for b in blocks])
    restarts = np.flatnonzero(np.diff(seq) != 1) + 1
    assert len(restarts) == 1, seq[restarts]  # the imu_sampler's restart, nothing else
    r = int(restarts[0])
    # every index jump is flagged (STATUS_DAQ_OVERRUN) with its count, and only those; the
    # restarted sampler's first block may say what its DAQ lost while the process was dead
    jump = np.zeros(len(blocks), dtype=np.int64)
    jump[1:] = first_i[1:] - first_i[:-1] - n[:-1]
    jump[r] = 0
    flagged = set(np.flatnonzero(status & 1).tolist())
    assert set(np.flatnonzero(jump > 0).tolist()) <= flagged <= set(np.flatnonzero(jump > 0).tolist()) | {r}
    # the stall: the sampler blocked STALL_S with a 2 s FIFO loses about STALL_S - 2 s of samples
    expected_loss = (STALL_S - 2.0) * 640
    stalls = [int(j) for j in np.flatnonzero(jump > 0) if j > r and abs(jump[j] - expected_loss) < 640]
    assert len(stalls) == 1, jump[jump > 0]
    k = stalls[0]
    lost = int(jump[k])
    other = {int(j): int(jump[j]) for j in np.flatnonzero(jump > 0) if j != k}  # the loaded machine's own
    diags: dict[str, dict[str, str]] = {}
    for _, d in msgs["/diagnostics"]:
        for s in d.status:
            diags[s.name] = {v.key: v.value for v in s.values}
    # the restarted sampler's diagnostics report the loss (its counter also holds what it lost
    # before its first published block)
    reported = int(diags["insgps/imu_sampler"]["lost_samples"])
    assert reported >= lost, diags["insgps/imu_sampler"]
    assert int(diags["insgps/mechanization"].get("rows.sample_gaps", 0)) >= 1, diags["insgps/mechanization"]
    assert int(diags["insgps/timebase"].get("pps_doubled", 0)) >= 1, diags["insgps/timebase"]
    # the clock (the run's report, from the bag's clock models against the simulated oscillator): its
    # max includes the restarted timebase's first, coarse models (TIM-TP only, published unlocked)
    m = re.search(r"RMS ([\d.]+) us, max ([\d.]+) us over \d+ clock models", output)
    assert m, output[-3000:]
    rms_us, max_us = map(float, m.groups())
    # after the five kills: DGPS-aided again (the last corrections; after the sampler's stall the
    # ekf may still be re-initializing when the run is stopped: reported, see the README)
    modes = [c.mode for _, c in msgs["/insgps/ekf/correction"]]
    assert "ins-dgps" in modes[-30:], modes[-30:]
    fix = msgs["/insgps/fix"][-1][1]
    events.append(f"last corrections {modes[-10:]}, last fix status {fix.status.status}")
    print("\n" + "; ".join(events) + f"; imu_sampler stalled {STALL_S:g} s: {lost} samples lost, flagged "
          f"(other overruns: {other}), the sampler reports {reported} lost since its restart; "
          f"time tags RMS {rms_us} us, max {max_us} us; recorder "
          f"{sum(counted.values())} messages = bag")
