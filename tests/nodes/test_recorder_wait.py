"""A sensor node's first messages wait for the recorder (nodes/recorder_wait.py, issue 12).

The gps_parser node on a ``file:`` source (the first 10 epochs of a real u-blox log, read and
decoded at once) with ``wait_for_recorder:=true``: the real recorder process started seconds
later still gets every epoch from the first (the topics are volatile: without the wait they would
be gone); and without a recorder the node publishes after ``recorder_wait_timeout_s`` with a
warning naming the topics. The whole graph: tests/nodes/test_graph.py
(``test_bag_holds_the_run_from_its_start``).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from insgps_ros.io.receivers.decoder import ReceiverDecoder
from insgps_ros.nav.gnss.types import ObservationEpoch, ReceiverRole
from insgps_ros.nodes import topics
from insgps_ros.params.files import config_path
from tests.conftest import SHARED_DATA
from tests.faults.ros import read_bag, stop_launcher

UBX = SHARED_DATA / "receivers" / "ubx" / "ubx_20080526.ubx"
PREFIX_BYTES = 10_000  # the log's first 10 observation epochs

_LISTEN = r"""
import sys, time, rclpy
from rclpy.node import Node
from insgps_msgs.msg import ObservationEpoch
from insgps_ros.nodes import qos, topics
rclpy.init(); node = Node("not_the_recorder")
got = []
node.create_subscription(ObservationEpoch, topics.REMOTE_OBS, lambda m: got.append(m.gps_time_ns), qos.EVENTS)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end and len(got) < int(sys.argv[2]):
    rclpy.spin_once(node, timeout_sec=0.05)
print(len(got), flush=True)
"""


def _parser(tmp: Path, env: dict[str, str], timeout_s: float) -> tuple[subprocess.Popen[str], Path]:
    log = tmp / "gps_parser.log"
    proc = subprocess.Popen(
        [sys.executable, "-m", "insgps_ros.nodes.gps_parser", "--ros-args", "--params-file",
         str(config_path("gps_parser.yaml")), "-p", f"remote_source:=file:{tmp / 'remote.ubx'}",
         "-p", "master_source:=''", "-p", "wait_for_recorder:=true",
         "-p", f"recorder_wait_timeout_s:={timeout_s}"],
        env=env, stdout=log.open("w"), stderr=subprocess.STDOUT, text=True)
    return proc, log


def _wait_for(log: Path, text: str, proc: subprocess.Popen[str], within_s: float) -> None:
    deadline = time.monotonic() + within_s
    while text not in log.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()[-3000:]
        time.sleep(0.2)


def _expected(tmp: Path) -> list[int]:
    data = UBX.read_bytes()[:PREFIX_BYTES]
    (tmp / "remote.ubx").write_bytes(data)
    dec = ReceiverDecoder(ReceiverRole.REMOTE, "remote")
    records = [*dec.feed(data), *dec.flush()]
    return [r.gps_ns for r in records if isinstance(r, ObservationEpoch)]


def test_first_epochs_wait_for_a_late_recorder(tmp_path: Path, ros_domain_env: dict[str, str]) -> None:
    if not UBX.is_file():
        pytest.skip(f"real receiver log {UBX} absent")
    epochs = _expected(tmp_path)
    assert len(epochs) >= 5
    parser, log = _parser(tmp_path, ros_domain_env, 120.0)
    recorder = None
    try:
        _wait_for(log, "end of file:", parser, 90.0)   # every epoch read and decoded, none sent yet
        time.sleep(2.0)
        bag = tmp_path / "bag"
        # sqlite3 in size splits: the recorder node's other storage and rolling splits (insgps run --storage)
        recorder = subprocess.Popen([sys.executable, "-m", "insgps_ros.nodes.recorder", "--out", str(bag),
                                     "--storage", "sqlite3", "--split-size-bytes", "4096"],
                                    env=ros_domain_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    text=True)
        _wait_for(log, "recorder subscribed to", parser, 90.0)
        time.sleep(2.0)  # the burst reaches the recorder
    finally:
        if recorder is not None:
            stop_launcher(recorder, timeout_s=30.0)
        stop_launcher(parser, timeout_s=30.0)
    text = log.read_text()
    assert "recorder_wait_timeout_s" not in text, text[-3000:]
    got = [int(m.gps_time_ns) for _, m in read_bag(bag).get(topics.REMOTE_OBS, [])]
    assert got == epochs, (got[:3], epochs[:3], text[-2000:])
    assert len(list(bag.glob("*.db3"))) >= 2, [f.name for f in bag.iterdir()]


def test_without_a_recorder_the_node_goes_on_after_the_timeout(
    tmp_path: Path, ros_domain_env: dict[str, str]
) -> None:
    if not UBX.is_file():
        pytest.skip(f"real receiver log {UBX} absent")
    epochs = _expected(tmp_path)
    listener = subprocess.Popen([sys.executable, "-c", _LISTEN, "120", str(len(epochs))], env=ros_domain_env,
                                stdout=subprocess.PIPE, text=True)
    parser, log = _parser(tmp_path, ros_domain_env, 3.0)
    try:
        out, _ = listener.communicate(timeout=150)
    finally:
        stop_launcher(parser, timeout_s=30.0)
        if listener.poll() is None:
            listener.kill()
    text = log.read_text()
    assert "after 3 s (recorder_wait_timeout_s): publishing anyway" in text, text[-3000:]
    assert topics.REMOTE_OBS in text.split("recorder_wait_timeout_s")[0].splitlines()[-1]
    assert int(out.split()[-1]) == len(epochs), (out, text[-2000:])
