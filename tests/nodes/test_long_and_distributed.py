"""Ten minutes at 640 Hz without a lost sample, and the graph split over two network namespaces.

Both use the simulated hardware and real node processes over DDS.

- 10 minutes of samples in 75 s: the simulated world runs 8x real time (simulation.yaml
  ``realtime_factor``; the simulated DAQ then makes 5120 samples/s, and its 10 s buffer would be
  1.25 s of wall time, so it is raised to 96 simulated seconds, 12 s of wall time: the test is
  about the pipeline losing nothing, not about how long a shared 2-core test machine stalls a
  process). The
  timebase disciplines the simulated clock from the simulated PPS and the receiver's TIM-TP, the
  imu_sampler publishes RawImuBlocks, the recorder writes them; the bag then holds 384 000
  consecutive samples, none lost, the sequence without gaps.
- Distributed path: two network namespaces joined by a veth pair (``ip netns``); the "sensor box"
  (simulated hardware, timebase, imu_sampler, gps_parser) in one, the "navigation computer"
  (mechanization, ekf, recorder) in the other. The navigation outputs recorded in the second prove
  the topics crossed. Skipped, with the reason, where namespaces cannot be made.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml

from insgps_ros.nodes.launch import RunOptions, _copy_config, _node_argv, prepare_simulation
from tests.conftest import SHARED_DATA

pytestmark = pytest.mark.skipif(
    not (SHARED_DATA / "static_pair" / "base.nav").is_file(),
    reason=f"real broadcast ephemerides {SHARED_DATA}/static_pair/base.nav absent",
)


def _config(tmp_path: Path, **simulation: object) -> Path:
    folder = tmp_path / "config_in"
    folder.mkdir()
    cfg = _copy_config(RunOptions(), tmp_path / "shipped")
    for f in cfg.iterdir():
        shutil.copy(f, folder / f.name)
    doc = yaml.safe_load((folder / "simulation.yaml").read_text())
    doc["simulation"]["ros__parameters"].update(simulation)
    (folder / "simulation.yaml").write_text(yaml.safe_dump(doc))
    return folder


def _start_sim(
    sim_file: Path, env: dict[str, str], wrap: list[str], log: Path
) -> tuple[subprocess.Popen[str], dict]:  # type: ignore[type-arg]
    proc = subprocess.Popen(
        [*wrap, sys.executable, "-m", "insgps_ros.nodes.sim_receivers", "--simulation", str(sim_file)],
        stdout=subprocess.PIPE,
        stderr=log.open("w"),
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line, log.read_text()
    return proc, json.loads(line)


def _stop(procs: list[subprocess.Popen]) -> None:  # type: ignore[type-arg]
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()


def _recorded_samples(bag: Path) -> int:
    """Samples in the bag so far (the recorder's open split, read up to its last whole message)."""
    from insgps_ros.io.bags.reader import open_bag

    try:
        reader = open_bag(bag)
        return sum(int(reader.deserialize(m).num_samples) for m in reader.messages({"/insgps/imu/raw"}))
    except Exception:  # not written yet, or caught mid-split
        return 0


# thresholds far below the nominal rates: a loaded test machine slows the graph, the test is
# whether the topics cross between the namespaces
CROSSED = {"/insgps/imu/raw": 200, "/insgps/imu": 64, "/insgps/fix": 3}


def _enough(counts: dict[str, int]) -> bool:
    return all(counts.get(topic, 0) > n for topic, n in CROSSED.items())


def _recorded_counts(bag: Path, topics: dict[str, int]) -> dict[str, int]:
    """Messages per topic in the bag so far (the recorder's open split, up to its last whole message)."""
    from insgps_ros.io.bags.reader import open_bag

    counts = dict.fromkeys(topics, 0)
    try:
        for m in open_bag(bag).messages(set(topics)):
            counts[m.topic] += 1
    except Exception:  # not written yet, or caught mid-split
        pass
    return counts


def _bag_blocks(bag: Path) -> np.ndarray:
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.nodes import topics

    reader = open_bag(bag)
    rows = []
    for msg in reader.messages({topics.RAW_IMU}):
        m = reader.deserialize(msg)
        rows.append((m.sequence, m.first_sample_index, m.num_samples, m.status))
    return np.array(rows, dtype=np.int64)


TEN_MIN_FACTOR = 8.0   # simulation.yaml realtime_factor of the ten-minute run (was 5: 120 s of wall time)


def test_ten_minutes_at_640_hz_lose_no_sample(ros_domain_env: dict[str, str], tmp_path: Path) -> None:
    folder = _config(tmp_path, realtime_factor=TEN_MIN_FACTOR, pps_outages_s=[], drive_minutes=12.0)
    run = tmp_path / "run"
    (run / "logs").mkdir(parents=True)
    # 600 s of the world = 75 s of wall time (RunOptions' duration, as insgps run --duration)
    sim_file = prepare_simulation(RunOptions(folder, True, 600.0 / TEN_MIN_FACTOR, startup_lead_s=8.0), run)
    cfg = _copy_config(RunOptions(folder), run)
    env = ros_domain_env
    sim, ports = _start_sim(sim_file, env, [], run / "logs" / "sim.log")
    bag = tmp_path / "long.bag"
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "insgps_ros.nodes.recorder",
                "--out",
                str(bag),
                "--topics",
                "/insgps/imu/raw",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=(run / "logs" / "recorder.log").open("w"),
        )
    ]
    nodes = {
        "timebase": {
            "pps_source": "simulated",
            "time_source": f"serial:{ports['timing']}",
            "simulation_file": str(sim_file),
        },
        "imu_sampler": {
            "backend": "simulated",
            "timing_mode": "local_clock",
            "simulation_file": str(sim_file),
            "block_samples": 64,
            "buffer_s": 12.0 * TEN_MIN_FACTOR,
            # at 8x real time the simulated MotionPak keeps the sampler busy for long stretches;
            # a SCHED_FIFO thread that never blocks is ended by the realtime_max_burst_s guard
            # (tests/nodes/test_realtime.py). This test is about the data path: normal class.
            "realtime_priority": 0,
        },
    }
    for name, over in nodes.items():
        procs.append(
            subprocess.Popen(
                _node_argv(name, cfg / f"{name}.yaml", over),
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=(run / "logs" / f"{name}.log").open("w"),
            )
        )
    try:
        time.sleep(8.0 + 600.0 / TEN_MIN_FACTOR)  # lead + 10 simulated minutes
        # a loaded machine runs the 8x simulation late (the DAQ buffer holds what the sampler has
        # not published yet, and an overrun is flagged): wait for the recorded samples, not the
        # wall clock, to reach 10 minutes
        deadline = time.monotonic() + 195.0
        while _recorded_samples(bag) < 600 * 640 and time.monotonic() < deadline:
            time.sleep(1.0)
        dead = {p.args[2] if len(p.args) > 2 else "?": p.returncode for p in procs if p.poll() is not None}
        assert not dead, f"processes ended during the run (exit status): {dead}"
    finally:
        _stop(procs[1:])
        _stop(procs[:1])
        _stop([sim])
    blocks = _bag_blocks(bag)
    assert len(blocks), (run / "logs" / "imu_sampler.log").read_text()[-3000:]
    seq, first, n = blocks[:, 0], blocks[:, 1], blocks[:, 2]
    span = int(first[-1] + n[-1] - first[0])
    assert np.all(np.diff(seq) == 1), "a block is missing"
    assert np.all(np.diff(first) == n[:-1]), "samples missing between blocks"
    assert int(n.sum()) == span and span >= 600 * 640, (span, int(n.sum()))
    assert not np.any(blocks[:, 3] & 1), "a block says the DAQ overran"
    print(f"\n{span} samples ({span / 640 / 60:.1f} min at 640 Hz) in {len(blocks)} blocks, 0 lost")


def _netns_or_skip() -> tuple[str, str]:
    if shutil.which("ip") is None:
        pytest.skip("no 'ip' command: network namespaces cannot be made here")
    tag = uuid.uuid4().hex[:6]
    a, b = f"insgps_a_{tag}", f"insgps_b_{tag}"
    va, vb = f"va{tag}", f"vb{tag}"
    cmds = [
        ["ip", "netns", "add", a],
        ["ip", "netns", "add", b],
        ["ip", "link", "add", va, "type", "veth", "peer", "name", vb],
        ["ip", "link", "set", va, "netns", a],
        ["ip", "link", "set", vb, "netns", b],
        ["ip", "-n", a, "addr", "add", "10.233.7.1/24", "dev", va],
        ["ip", "-n", b, "addr", "add", "10.233.7.2/24", "dev", vb],
        ["ip", "-n", a, "link", "set", va, "up"],
        ["ip", "-n", b, "link", "set", vb, "up"],
        ["ip", "-n", a, "link", "set", "lo", "up"],
        ["ip", "-n", b, "link", "set", "lo", "up"],
        ["ip", "-n", a, "route", "add", "224.0.0.0/4", "dev", va],
        ["ip", "-n", b, "route", "add", "224.0.0.0/4", "dev", vb],
    ]
    for cmd in cmds:
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode != 0:
            for ns in (a, b):
                subprocess.run(["ip", "netns", "del", ns], capture_output=True)
            pytest.skip(f"network namespaces cannot be made here: {' '.join(cmd)}: {result.stderr.strip()}")
    return a, b


def test_graph_split_over_two_network_namespaces(ros_domain_env: dict[str, str], tmp_path: Path) -> None:
    ns_a, ns_b = _netns_or_skip()
    try:
        # the world at 2x (the nodes work on its GPS times): the levelling and the first fixes sooner
        folder = _config(tmp_path, pps_outages_s=[], drive_minutes=5.0, realtime_factor=2.0)
        run = tmp_path / "run"
        (run / "logs").mkdir(parents=True)
        sim_file = prepare_simulation(RunOptions(folder, True, 120.0, startup_lead_s=4.0), run)
        cfg = _copy_config(RunOptions(folder), run)
        env = dict(ros_domain_env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
        in_a, in_b = ["ip", "netns", "exec", ns_a], ["ip", "netns", "exec", ns_b]
        sim, ports = _start_sim(sim_file, env, in_a, run / "logs" / "sim.log")
        bag = tmp_path / "nav.bag"
        procs = [
            subprocess.Popen(
                [
                    *in_b,
                    sys.executable,
                    "-m",
                    "insgps_ros.nodes.recorder",
                    "--out",
                    str(bag),
                    "--topics",
                    "/insgps/imu/raw",
                    "/insgps/fix",
                    "/insgps/imu",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=(run / "logs" / "recorder.log").open("w"),
            )
        ]
        nodes = {
            "timebase": (
                in_a,
                {
                    "pps_source": "simulated",
                    "time_source": f"serial:{ports['timing']}",
                    "simulation_file": str(sim_file),
                },
            ),
            "imu_sampler": (
                in_a,
                {"backend": "simulated", "timing_mode": "local_clock", "simulation_file": str(sim_file)},
            ),
            "gps_parser": (
                in_a,
                {
                    "remote_source": f"serial:{ports['vehicle']}",
                    "master_source": f"tcp:127.0.0.1:{ports['base_tcp']}",
                    "heading_source": "",
                },
            ),
            "mechanization": (in_b, {"filter_config_file": str(cfg / "ekf.yaml")}),
            # a 20 s levelling (the drive stands 60 s): the ekf starts inside the 50 s the test runs
            "ekf": (in_b, {"live_config_dir": str(cfg), "levelling_max_s": 20.0}),
        }
        for name, (wrap, over) in nodes.items():
            procs.append(
                subprocess.Popen(
                    [*wrap, *_node_argv(name, cfg / f"{name}.yaml", over)],
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=(run / "logs" / f"{name}.log").open("w"),
                )
            )
        try:
            # until the navigation outputs made in B from A's data are in the bag (processes start
            # slowly on a loaded machine; the deadline is the old fixed wait: 180 s to start, 50 s)
            deadline = time.monotonic() + 230.0
            while time.monotonic() < deadline and not _enough(_recorded_counts(bag, CROSSED)):
                time.sleep(2.0)
        finally:
            _stop(procs[1:])
            _stop(procs[:1])
            _stop([sim])
        from rosbags.rosbag2 import Reader

        with Reader(bag) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        logs = "".join(
            f"\n--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted((run / "logs").glob("*.log"))
        )
        # raw blocks from namespace A, Imu made in B from A's samples, B's filter on A's receivers
        assert _enough(counts), (counts, logs)
    finally:
        for ns in (ns_a, ns_b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
