"""Helpers of the live-graph tests: a listener on the test's ROS domain (counts messages per topic,
keeps the latest diagnostics), bags, config folders, and the one shared simulated graph run with GPS
faults in its simulated receivers (tests/conftest.py's ``faulted_graph``)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml


class Listener:
    def __init__(self, domain: str, topics: dict[str, Any]) -> None:
        """``topics``: topic -> (message class, QoS profile)."""
        os.environ["ROS_DOMAIN_ID"] = domain
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        self.context: Any = rclpy.Context()  # type: ignore[attr-defined]
        # pytest keeps its own SIGINT handling: no rclpy signal handlers (and their C++ thread) in
        # the test process (a CI run's pytest aborted at exit, "terminate called without an active
        # exception", after a test with a Listener had failed)
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.closed = False
        self.node: Any = Node("fault_listener", context=self.context)
        self.lock = threading.Lock()
        self.counts: dict[str, int] = {t: 0 for t in topics}
        self.messages: dict[str, list[Any]] = {t: [] for t in topics}
        self.diagnostics: dict[str, dict[str, str]] = {}
        for topic, (cls, profile) in topics.items():
            self.node.create_subscription(cls, topic, lambda m, t=topic: self._on(t, m), profile)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on(self, topic: str, msg: Any) -> None:
        with self.lock:
            self.counts[topic] += 1
            self.messages[topic].append(msg)

    def _on_diag(self, msg: Any) -> None:
        with self.lock:
            for s in msg.status:
                self.diagnostics[s.name] = {v.key: v.value for v in s.values} | {"_message": s.message}

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except Exception:
            return

    def close(self) -> None:
        """Idempotent: also called from a test's ``finally``."""
        import rclpy

        if self.closed:
            return
        self.closed = True
        rclpy.try_shutdown(context=self.context)  # type: ignore[attr-defined]
        self.thread.join(timeout=30.0)   # the spin loop sees the context end within its 0.1 s timeout
        self.executor.shutdown()
        self.node.destroy_node()


# --- shared by the live-graph tests (tests/nodes/test_graph.py, tests/faults/test_graph_*.py)


def read_bag(bag: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message of a bag, deserialized, by topic: (receive time ns, message)."""
    from rosbags.rosbag2 import Reader

    from insgps_ros.io.bags.typestore import typestore

    store = typestore()
    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(bag) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    return out


def edited_config(folder: Path, edits: dict[str, dict[str, object]]) -> Path:
    """A copy of the shipped config folder in ``folder`` with ``{file: {key: value}}`` edited."""
    from insgps_ros.nodes.launch import RunOptions, _copy_config

    folder.mkdir(parents=True)
    for f in _copy_config(RunOptions(), folder.parent / f"{folder.name}_shipped").iterdir():
        shutil.copy(f, folder / f.name)
    for name, values in edits.items():
        doc = yaml.safe_load((folder / f"{name}.yaml").read_text())
        doc[name]["ros__parameters"].update(values)
        (folder / f"{name}.yaml").write_text(yaml.safe_dump(doc))
    return folder


def stop_launcher(launcher: subprocess.Popen[str], timeout_s: float = 90.0) -> None:
    """Ctrl-C for a launcher (or node) still running (a failed assertion): SIGKILL would orphan its
    graph; SIGKILL only if it has not ended after ``timeout_s``."""
    if launcher.poll() is None:
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            launcher.kill()
            launcher.wait()


def node_logs(run_dir: Path, tail: int = 2500) -> str:
    logs = sorted((run_dir / "logs").glob("*.log"))
    return "".join(f"\n--- {p.name}\n{p.read_text()[-tail:]}" for p in logs)


def graph_env(domain: int) -> dict[str, str]:
    """As tests/conftest.py's ros_domain_env, for a domain leased by a wider-scoped fixture."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


FOREIGN = r"""
import sys, time, rclpy
from insgps_msgs.msg import RawImuBlock
from insgps_ros.nodes import qos, topics
rclpy.init(); n = rclpy.create_node("foreign")
pub = n.create_publisher(RawImuBlock, topics.RAW_IMU, qos.RAW)
m = RawImuBlock(); m.sequence = 987654321; m.num_samples = 0
end = time.time() + float(sys.argv[1])
while time.time() < end:
    pub.publish(m); time.sleep(0.05)
"""
FOREIGN_SEQUENCE = 987654321

# The GPS faults of the one shared simulated graph run (config/gnss_sim.yaml keys; seconds of the
# simulated world from the first epoch; with a 20 s levelling the filter is DGPS-aided from about
# 22 s): each fault with time to settle after it. The offline twin, tests/faults/test_gnss_faults.py,
# has the same faults in the same order on the filter objects.
OUTAGES = ((60.0, 70.0), (85.0, 115.0), (135.0, 195.0))  # remote_outages_s: 10, 30, 60 s tunnels
FEW_SATS = (215.0, 335.0, 3)     # satellite_limit_s_s_n: the 3 strongest for two minutes
BLUNDER = (345.0, 2, 50.0)       # pseudorange_blunders_s_rank_m: +50 m on the second strongest
SET_AT = (355.0, 1)              # satellite_sets_s_rank: the strongest (the DD reference) sets
BASE_LOST = (365.0, 385.0)       # master_outages_s: no RTCM for 20 s (last: a bad clock accepted in
                                 # single-receiver mode spoiled a minute after it, before main 9c06ee8)
BAD_CLOCK = (355.0, 3, 150.0)    # bad_clocks_s_rank_m: the third strongest when the reference sets
                                 # (so neither the setting nor the blunder's satellite), 150 m, healthy
LAST_FAULT_S = BASE_LOST[1]
# The simulated world runs REALTIME_FACTOR times as fast as the wall clock (simulation.yaml
# realtime_factor: the simulated DAQ, PPS and receivers; every node works on the data's GPS times),
# so the 7 minutes of faults take GRAPH_DURATION_S of wall time (insgps run --duration), with 35 s
# of the world after the last fault
REALTIME_FACTOR = 2.0
GRAPH_DURATION_S = 210.0
# the simulated DAQ's buffer in seconds of the world (the shipped 10 s would be 5 s of wall time at
# 2x: a node stalled that long by a loaded 2-core machine would lose samples)
DAQ_BUFFER_S = 30.0


@dataclass
class GraphRun:
    """One ``insgps run --simulate --record`` with the GPS faults above, and what it left."""

    returncode: int
    output: str = field(repr=False)
    run_dir: Path
    bag: Path
    first_epoch_ns: int
    drive: Any = field(repr=False)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict, repr=False)

    def t_s(self, gps_ns: int) -> float:
        """Seconds from the first epoch (the faults' time scale)."""
        return (gps_ns - self.first_epoch_ns) / 1e9


BAG_SPLIT_S = 60.0   # the run's bag in rolling splits (a long mission's), read back as one bag


def run_faulted_graph(tmp: Path, domain: int, foreign_domain: int) -> GraphRun:
    """The simulated graph for GRAPH_DURATION_S with the GPS faults in its simulated receivers, a
    foreign publisher on another ROS domain putting RawImuBlocks on the same topic name."""
    from insgps_ros.nav.gpstime import NS_PER_S
    from insgps_ros.params.gnss_sim import load_simulation_config
    from insgps_ros.params.simulation import load_drive, load_simulation

    # a 20 s levelling (the shipped 60 s is the whole static start): the filter aided before the faults
    folder = edited_config(tmp / "config_in", {
        "ekf": {"levelling_max_s": 20.0}, "simulation": {"realtime_factor": REALTIME_FACTOR},
        "imu_sampler": {"buffer_s": DAQ_BUFFER_S}, "gnss_sim": {
        "remote_outages_s": [t for w in OUTAGES for t in w], "master_outages_s": list(BASE_LOST),
        "satellite_limit_s_s_n": list(FEW_SATS), "pseudorange_blunders_s_rank_m": list(BLUNDER),
        "satellite_sets_s_rank": list(SET_AT), "bad_clocks_s_rank_m": list(BAD_CLOCK)}})
    bag, run_dir = tmp / "run.bag", tmp / "run"
    foreign = subprocess.Popen([sys.executable, "-c", FOREIGN, str(GRAPH_DURATION_S + 60)],
                               env=graph_env(foreign_domain))
    try:
        result = subprocess.run(
            [sys.executable, "-m", "insgps_ros.cli", "run", "--simulate", "--config", str(folder),
             "--duration", f"{GRAPH_DURATION_S:g}", "--record", str(bag), "--run-dir", str(run_dir),
             "--split-duration", f"{BAG_SPLIT_S:g}", "--no-status"],
            env=graph_env(domain), capture_output=True, text=True, timeout=GRAPH_DURATION_S + 400,
        )
    finally:
        foreign.terminate()
        foreign.wait(timeout=10)
    sim = load_simulation(run_dir / "simulation.yaml")
    interval_ns = round(load_simulation_config(sim.config_file("gnss_sim.yaml")).interval_s * NS_PER_S)
    drive = load_drive(sim)
    run = GraphRun(result.returncode, result.stdout + result.stderr, run_dir, bag,
                   drive.start_gps_ns + interval_ns, drive)
    if bag.exists():
        run.messages = read_bag(bag)
    return run
