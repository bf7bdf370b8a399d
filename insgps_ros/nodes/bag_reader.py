"""A run's outputs for the end-of-run report: from its bag (rosbags) or from the launcher's monitor.

Reading the bag with rosbags (not rclpy) is also the proof that other tools read what the recorder
wrote: the custom messages come from the typestore built from the .msg files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.timing.discipline import ClockEstimate
from insgps_ros.nodes import topics

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
_MODES = {0: "ins-align", 1: "ins-free", 2: "ins-aided"}


@dataclass
class RunData:
    ins_t: IntArray = field(default_factory=lambda: np.empty(0, np.int64))
    ins_pos: FloatArray = field(default_factory=lambda: np.empty((0, 3)))
    ins_vel: FloatArray = field(default_factory=lambda: np.empty((0, 3)))
    ins_q: FloatArray = field(default_factory=lambda: np.empty((0, 4)))
    ins_cov: FloatArray = field(default_factory=lambda: np.empty((0, 17, 17)))
    ins_mode: list[str] = field(default_factory=list)
    clocks: list[ClockEstimate] = field(default_factory=list)
    block_seq: IntArray = field(default_factory=lambda: np.empty(0, np.int64))
    block_index: IntArray = field(default_factory=lambda: np.empty(0, np.int64))
    block_n: IntArray = field(default_factory=lambda: np.empty(0, np.int64))
    counts: dict[str, int] = field(default_factory=dict)


def _clock(m: Any) -> ClockEstimate:
    cov = np.array(
        [
            [m.offset_sigma_ns**2, m.offset_drift_covariance_ns_ppb],
            [m.offset_drift_covariance_ns_ppb, m.drift_sigma_ppb**2],
        ]
    )
    return ClockEstimate(
        int(m.reference_local_ns),
        int(m.offset_ns),
        0.0,
        float(m.drift_ppb),
        cov,
        float(m.white_frequency_noise_ns2_per_s),
        float(m.frequency_random_walk_ppb2_per_s),
    )


def _collect(states: list[Any], clocks: list[Any], blocks: list[tuple[int, int, int]]) -> RunData:
    data = RunData()
    rows = [s for s in states if int(s.state_dim) == 17]
    if rows:
        data.ins_t = np.array([int(s.gps_time_ns) for s in rows], dtype=np.int64)
        data.ins_pos = np.array([[s.position_e_m.x, s.position_e_m.y, s.position_e_m.z] for s in rows])
        data.ins_vel = np.array([[s.vel_e_mps.x, s.vel_e_mps.y, s.vel_e_mps.z] for s in rows])
        data.ins_q = np.array([[s.quat_e_b.w, s.quat_e_b.x, s.quat_e_b.y, s.quat_e_b.z] for s in rows])
        data.ins_cov = np.array([np.asarray(s.covariance, dtype=np.float64).reshape(17, 17) for s in rows])
        data.ins_mode = [_MODES.get(int(s.mode), "?") for s in rows]
        order = np.argsort(data.ins_t, kind="stable")
        _, unique = np.unique(data.ins_t[order], return_index=True)
        keep = order[unique]  # one output per time (a restarted node repeats none)
        data.ins_t, data.ins_pos, data.ins_vel = data.ins_t[keep], data.ins_pos[keep], data.ins_vel[keep]
        data.ins_q, data.ins_cov = data.ins_q[keep], data.ins_cov[keep]
        data.ins_mode = [data.ins_mode[i] for i in keep]
    data.clocks = [_clock(c) for c in clocks]
    if blocks:
        b = np.array(blocks, dtype=np.int64)
        data.block_seq, data.block_index, data.block_n = b[:, 0], b[:, 1], b[:, 2]
    return data


def read_run(bag: Path | None, monitor: Any = None) -> RunData:
    if bag is None:
        return _collect(monitor.states, monitor.clocks, monitor.blocks)
    from insgps_ros.io.bags.reader import open_bag

    # the project's reader: a bag cut short, a hot journal and a message that does not decode give
    # BagError (a DataError the launcher reports) instead of a storage library's own exception
    recorded = open_bag(bag)
    counts = {t: recorded.count(t) for t in recorded.topics}
    states, clocks, blocks = [], [], []
    wanted = {topics.INS_STATE, topics.CLOCK_MODEL, topics.RAW_IMU} & set(recorded.topics)
    for m in recorded.messages(wanted):
        msg: Any = recorded.deserialize(m)
        if m.topic == topics.INS_STATE:
            states.append(msg)
        elif m.topic == topics.CLOCK_MODEL:
            clocks.append(msg)
        else:
            blocks.append((int(msg.sequence), int(msg.first_sample_index), int(msg.num_samples)))
    data = _collect(states, clocks, blocks)
    data.counts = counts
    return data
