"""Node ``mechanization``: the real-time INS at 64 Hz, corrected by the ekf (issue 11 item 6).

Subscribes to ``RawImuBlock`` (the imu_sampler) and ``FilterCorrection`` (the ekf); runs
:class:`~insgps_ros.nav.live.realtime.RealtimeIns` (resampling to the GPS grid, compensation §3.2,
e-frame strapdown §3.3, covariance propagation with the filter's own model, late corrections
applied at their epoch with re-integration). Publishes for every 64 Hz row, stamped with its time
of validity: ``InsState`` (e-frame state, attitude, sensor estimates, covariance),
``sensor_msgs/Imu`` (orientation of the ROS body in ENU with covariance, compensated rates and
specific force in ROS body axes, REP-103/145) and ``nav_msgs/Odometry`` (pose in the local ENU
frame at the first corrected position, twist in the body frame). Nothing is published before the
ekf's first correction (there is no state to publish); diagnostics say so.

The real-time outputs come from this node, not from the ekf, because they must be on time: the
ekf's state refers to GPS epochs that arrive late (DESIGN.md's table lists Imu and Odometry under
the ekf; this is the decision, README "Daemon").
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np

from insgps_ros.nav.imu.compensation import ImuCompensator
from insgps_ros.nav.live.outputs import local_enu, nav_output
from insgps_ros.nav.live.realtime import RealtimeIns
from insgps_ros.nodes import convert, qos, topics
from insgps_ros.nodes.skeleton import DedicatedReader, Diagnostics, NodeContext, ReaderTopic, run_node
from insgps_ros.params import ekf as ekf_params
from insgps_ros.params import mechanization as spec
from insgps_ros.params.imu_sampler import load_channels

NAME = "mechanization"


class MechanizationApp:
    def __init__(self, ctx: NodeContext) -> None:
        from insgps_msgs.msg import FilterCorrection, InsState, RawImuBlock
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Imu

        self.ctx = ctx
        p = ctx.params
        mech = spec.build(p)
        filter_file = p.text("filter_config_file")
        ekf = ekf_params.load_ekf_settings(Path(filter_file) if filter_file else None)
        channels, _ = load_channels(Path(filter_file).with_name("imu_sampler.yaml") if filter_file else None)
        self.compensator = ImuCompensator(mech.design, mech.compensation, channels, mech.tolerance_ns)
        self.ins = RealtimeIns(
            self.compensator, ekf.filter, mech.strapdown, p.number("history_s"), p.number("aided_timeout_s")
        )
        self.rate_hz = mech.design.sample_rate_hz
        self.imu_frame = p.text("imu_frame_id")
        self.odom_frame = p.text("odom_frame_id")
        self.odom_child = p.text("odom_child_frame_id")
        self.origin_e: np.ndarray | None = None
        self.counts: dict[str, int] = {
            "blocks": 0,
            "outputs": 0,
            "wrong_rate_blocks": 0,
            "bad_corrections": 0,
            "corrections_superseded": 0,
        }
        self.pending: Any = None
        self.last_block_seq: int | None = None
        node = ctx.node
        self.pub_state = node.create_publisher(InsState, topics.INS_STATE, qos.SENSOR)
        self.pub_imu = node.create_publisher(Imu, topics.IMU, qos.SENSOR)
        self.pub_odom = node.create_publisher(Odometry, topics.ODOMETRY, qos.SENSOR)
        self.msg_state, self.msg_imu, self.msg_odom = InsState(), Imu(), Odometry()
        self._leap_second: int | None = None
        self._leap_value = 0
        # the 64 Hz blocks in a thread of their own (skeleton.DedicatedReader: ~0.4 ms of
        # executor CPU less per block); the corrections and the diagnostics in the executor's thread,
        # all three under one lock
        self.lock = threading.Lock()
        node.create_subscription(FilterCorrection, topics.CORRECTION, self._on_correction_locked,
                                 qos.EPOCH_OUTPUTS)
        self.diagnostics = Diagnostics(ctx, self._report_locked)
        self.block_reader = DedicatedReader(
            ctx, "raw_imu_reader", [ReaderTopic(RawImuBlock, topics.RAW_IMU, qos.RAW, self._on_block)],
            self.lock,
        )

    def _on_block(self, msg: Any) -> None:
        if abs(msg.sample_rate_hz - self.rate_hz) > 1e-9:
            self.counts["wrong_rate_blocks"] += 1  # refused, loudly: the compensation is for one rate
            return
        try:
            volts = convert.raw_imu_is_volts(msg)
        except ValueError as err:
            self.counts["bad_units_blocks"] = self.counts.get("bad_units_blocks", 0) + 1
            self.ctx.log.error(str(err), throttle_duration_sec=10.0)
            return
        self.counts["blocks"] += 1
        if self.last_block_seq is not None and msg.sequence != self.last_block_seq + 1:
            self.counts["block_sequence_jumps"] = self.counts.get("block_sequence_jumps", 0) + 1
        self.last_block_seq = int(msg.sequence)
        if self.pending is not None:
            self.ins.apply(self.pending)
            self.pending = None
        times, samples = convert.raw_imu_samples(msg)
        self.ins.add_samples(times, samples, volts)
        self._publish(self.ins.outputs())

    def _on_correction_locked(self, msg: Any) -> None:
        with self.lock:
            self._on_correction(msg)

    def _report_locked(self) -> tuple[int, str, dict[str, Any]]:
        with self.lock:
            return self._report()

    def _on_correction(self, msg: Any) -> None:
        """Kept until the next block: of a batch (the ekf's catch-up after its initialization, one
        correction per epoch since the first) only the newest is applied, each being the whole
        corrected state, so a minute of epochs is one re-integration, not sixty."""
        try:
            correction = convert.correction_core(msg)
        except ValueError as err:
            self.counts["bad_corrections"] += 1
            self.ctx.log.error(str(err))
            return
        if self.pending is not None:
            self.counts["corrections_superseded"] += 1
            if correction.gps_ns < self.pending.gps_ns:
                return
        self.pending = correction

    def _leap(self, gps_ns: int) -> int:
        """convert.leap_seconds, looked up once per GPS second (not for every 64 Hz row)."""
        second = gps_ns // 1_000_000_000
        if second != self._leap_second:
            self._leap_second, self._leap_value = second, convert.leap_seconds(gps_ns)
        return self._leap_value

    def _publish(self, outputs: list[Any]) -> None:
        # one message object per topic, refilled for every row: publish() serializes it at once
        for out in outputs:
            nav = nav_output(out.pos_e, out.vel_e, out.q_e_b, out.covariance, out.omega_ib_b, out.f_b)
            if self.origin_e is None:
                self.origin_e = np.array(out.pos_e)
            leap = self._leap(int(out.gps_ns))
            self.pub_state.publish(convert.ins_state(out, nav, leap, msg=self.msg_state))
            self.pub_imu.publish(convert.imu(out, nav, leap, self.imu_frame, msg=self.msg_imu))
            self.pub_odom.publish(
                convert.odometry(
                    out, nav, local_enu(out.pos_e, self.origin_e), leap, self.odom_frame, self.odom_child,
                    msg=self.msg_odom,
                )
            )
            self.counts["outputs"] += 1

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        mode = self.ins.mode()
        values: dict[str, Any] = {
            "mode": mode.name,
            **self.counts,
            **dict(self.ins.counts),
            **{f"rows.{k}": v for k, v in self.ins.builder.counts.items()},
        }
        if self.ins.engine is not None:
            sig = np.sqrt(np.maximum(np.diag(self.ins.engine.p)[:3], 0.0))
            values["position_sigma_m"] = f"{float(np.linalg.norm(sig)):.2f}"
        level = Diagnostics.OK if mode.name == "AIDED" else Diagnostics.WARN
        message = {
            "ALIGNING": "waiting for the ekf's first correction",
            "FREE_INERTIAL": "free-inertial",
            "AIDED": "aided",
        }[mode.name]
        return level, message, values

    def close(self) -> None:
        self.block_reader.close()


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, spec.SPECS, MechanizationApp, argv)


if __name__ == "__main__":
    sys.exit(main())
