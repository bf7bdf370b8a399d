"""The whole graph as separate processes over DDS on simulated hardware (issue 11 items 7, 8).

``insgps run --simulate --record`` for seven minutes of the simulated world at 2x real time (the
session's one shared graph run,
tests/conftest.py ``faulted_graph``, whose simulated receivers also carry the GPS faults that
tests/faults/test_graph_gnss_faults.py asserts on): the bag (read with rosbags) holds sensor_msgs/Imu
at 64 Hz, NavSatFix at 1 Hz except inside the receivers' 10, 30 and 60 s outages, TimeReference, and
RawImuBlocks whose num_samples add up to every sample taken; the report compares with the
simulation's truth. A second, foreign publisher on another ROS domain puts blocks on the same topic
name: none of them reaches this graph's bag. (A killed and restarted ekf that re-initializes from the
running INS: tests/faults/test_graph_faults.py.)
"""

from __future__ import annotations

import re

import numpy as np

from tests.faults.ros import FOREIGN_SEQUENCE, OUTAGES, GraphRun, node_logs


def test_simulated_graph_records_everything(faulted_graph: GraphRun) -> None:
    run = faulted_graph
    log = run.output
    assert run.returncode == 0, log + node_logs(run.run_dir, 3000)
    assert "error table against the simulation's truth" in log
    assert "(0 lost)" in log and "0 sequence gaps" in log, log[-3000:]
    msgs = run.messages
    for topic in (
        "/insgps/imu",
        "/insgps/fix",
        "/insgps/time/reference",
        "/insgps/imu/raw",
        "/insgps/ins/state",
        "/insgps/odometry",
        "/insgps/ekf/correction",
        "/insgps/gps/remote/observations",
        "/insgps/gps/master/observations",
        "/insgps/gps/ephemeris",
        "/insgps/time/clock_model",
        "/diagnostics",
    ):
        assert msgs.get(topic), f"nothing recorded on {topic}"
    # recorded in rolling splits of BAG_SPLIT_S (insgps run --split-duration): several files, one bag
    files = sorted(run.bag.glob("*.mcap"))
    assert len(files) >= 3, [f.name for f in run.bag.iterdir()]
    blocks = [m for _, m in msgs["/insgps/imu/raw"]]
    assert not any(b.sequence == FOREIGN_SEQUENCE for b in blocks), "a foreign domain's message got in"
    seq = np.array([b.sequence for b in blocks])
    first = np.array([b.first_sample_index for b in blocks])
    n = np.array([b.num_samples for b in blocks])
    assert np.all(np.diff(seq) == 1) and np.all(np.diff(first) == n[:-1])
    assert int(n.sum()) == int(first[-1] + n[-1] - first[0])  # every sample taken is in the bag
    # sensor_msgs/Imu at 64 Hz (stamps: times of validity), NavSatFix at >= 1 Hz after initialization
    imu_t = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs["/insgps/imu"]])
    rate = (len(imu_t) - 1) / ((imu_t[-1] - imu_t[0]) / 1e9)
    assert abs(rate - 64.0) < 0.5, rate
    fix_t = np.array([m.header.stamp.sec + m.header.stamp.nanosec / 1e9 for _, m in msgs["/insgps/fix"]])
    gaps = np.diff(fix_t)
    corr = [m for _, m in msgs["/insgps/ekf/correction"] if m.kind in ("gnss", "heading")]
    gnss_s = np.array([round(run.t_s(m.gps_time_ns)) for m in corr])
    # no GNSS epoch inside the outages, 1 Hz elsewhere: the fixes' gaps likewise (one across each
    # outage, as long as it)
    assert len(gnss_s) > 240, len(gnss_s)
    for a, b in OUTAGES:
        assert not np.any((gnss_s >= a) & (gnss_s < b)), (a, b, gnss_s)
    lengths = sorted(b - a for a, b in OUTAGES)
    across = gaps > lengths[0] - 1.5
    assert np.sum(across) == len(OUTAGES), np.sort(gaps)[-5:]
    outage_gaps = np.sort(gaps[across])
    assert np.all(np.abs(outage_gaps - np.array(lengths) - 0.5) < 2.0), (outage_gaps, lengths)
    others = gaps[~across]
    assert len(fix_t) > 240 and np.sum(others > 1.01) <= 1, np.sort(others)[-3:]
    # at the end (20 s after the last fault): DGPS-aided
    late = [m for _, m in msgs["/insgps/ekf/correction"]][-10:]
    assert all(m.mode == "ins-dgps" for m in late), [m.mode for m in late]
    fix = msgs["/insgps/fix"][-1][1]
    assert fix.position_covariance_type == fix.COVARIANCE_TYPE_KNOWN
    assert fix.status.status == fix.status.STATUS_GBAS_FIX  # DGPS-aided
    cov = np.array(fix.position_covariance).reshape(3, 3)
    assert np.all(np.linalg.eigvalsh(cov) > 0) and np.sqrt(cov[0, 0]) < 2.0
    q = msgs["/insgps/imu"][-1][1].orientation
    assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-9


def test_bag_holds_the_run_from_its_start(faulted_graph: GraphRun) -> None:
    """With ``--record`` the sensor nodes hold their first message until the recorder's subscription
    is matched (nodes/recorder_wait.py): the bag starts with the run's first RawImuBlock (sequence 0,
    sample 0) and the first GNSS epoch the gps_parser decoded of both receivers. Before, the recorder
    subscribed after the nodes had started publishing on the volatile raw topics (a quiet 150 s run
    lost 136 blocks and the first epoch, and its offline replay started one epoch after the live ekf)."""
    run = faulted_graph
    assert run.returncode == 0, run.output[-3000:] + node_logs(run.run_dir, 3000)
    for node in ("timebase", "imu_sampler", "gps_parser"):
        text = (run.run_dir / "logs" / f"{node}.log").read_text()
        assert "recorder subscribed to" in text and "recorder_wait_timeout_s" not in text, node + text[-2000:]
    blocks = [m for _, m in run.messages["/insgps/imu/raw"]]
    assert (blocks[0].sequence, blocks[0].first_sample_index) == (0, 0), (blocks[0].sequence,
                                                                          blocks[0].first_sample_index)
    # the first epoch of each receiver the gps_parser decoded is the bag's first: nothing it
    # published went past the recorder (a receiver that streamed before the parser had opened its
    # port, on a slow start, lost those epochs live: not the recorder's, so not asserted here)
    parser_log = (run.run_dir / "logs" / "gps_parser.log").read_text()
    for role in ("remote", "master"):
        topic = f"/insgps/gps/{role}/observations"
        decoded = re.findall(rf"first {role} observation epoch decoded: GPS ns (\d+)", parser_log)
        assert decoded, parser_log[-2000:]
        first = min(int(m.gps_time_ns) for _, m in run.messages[topic])
        assert first == int(decoded[0]), (
            f"{topic}: first epoch in the bag {run.t_s(first):+.3f} s, the parser's first decoded "
            f"{run.t_s(int(decoded[0])):+.3f} s from the simulation's first")
        print(f"{topic}: first epoch {run.t_s(first):+.3f} s from the simulation's first")
