"""Node ``ekf``: the centralized integration filter, live (thesis ch. 5; issue 11 item 6).

Subscribes to the raw IMU blocks (it compensates them itself, exactly as the mechanization node
does, so both integrate identical rows), the remote and master observation epochs, the
ephemerides (latched: a restarted ekf gets them at once) and the dual-antenna headings, and runs
:class:`~insgps_ros.nav.live.filter.LiveFilter`: the forward filter of ``insgps process``
(DD pseudorange and Doppler, heading, gate, feedback, yaw alignment), lagging the IMU stream by the
GNSS latency; it initializes by the rule of ``insgps process`` (levelling over the static start,
up to ``levelling_max_s``, decided as the rows arrive), so its first epoch and state are the
post-mission ones, and it publishes the epochs since then in one batch. For each epoch it
publishes a ``FilterCorrection`` (the corrected state at the epoch,
covariance, sensor estimates; the mechanization node applies it with re-integration) and the
filter's ``NavSatFix`` of the IMU point (ENU covariance in m², status from what the position rests
on: DGPS -> GBAS_FIX, single receiver -> FIX, free-inertial / aligning -> NO_FIX).

Restart: from its first raw IMU block the node listens to the mechanization's ``InsState`` for
``live_reinit_wait_s`` (an aligning INS ends the wait: a fresh start has no state to take); if the
INS is running (aided or free-inertial) and its time lies within the rows received since,
the filter starts from that state and covariance instead of re-initializing from GNSS (no new
levelling, no heading alignment). Diagnostics: mode, satellites, updates and gated rows per
measurement type, the last epoch's normalized innovation squared.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.filter.measurements import UndifferencedSettings
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.imu.compensation import ImuCompensator
from insgps_ros.nav.live.filter import EpochResult, LiveFilter, LiveSettings
from insgps_ros.nav.live.outputs import nav_output
from insgps_ros.nav.live.rows import RowBuilder
from insgps_ros.nav.strapdown import StrapdownState
from insgps_ros.nodes import convert, qos, topics
from insgps_ros.nodes.skeleton import (
    DedicatedReader,
    Diagnostics,
    NodeContext,
    ReaderTopic,
    run_node,
    take_waiting,
)
from insgps_ros.params import ekf as spec
from insgps_ros.params.files import config_path
from insgps_ros.params.gnss import load_gnss_settings
from insgps_ros.params.imu_sampler import load_channels
from insgps_ros.params.mechanization import load_mechanization
from insgps_ros.params.spec import build_nav

NAME = "ekf"
_MAX_TAKE = 1000   # per subscription and block: more than any burst (two sets of 32 ephemerides)
# a due block is looked for this many block periods after it should have arrived (the sampler's
# publishing jitter; a block not there yet is looked for again one period later)
_DUE_MARGIN_BLOCKS = 0.25
_ARRIVAL_BLOCKS = 64   # blocks over which the earliest arrival is taken (a second at 64 Hz)


class EkfApp:
    def __init__(self, ctx: NodeContext) -> None:
        from insgps_msgs.msg import (
            DualAntennaHeading,
            FilterCorrection,
            GlonassEphemeris,
            GpsEphemeris,
            InsState,
            KeplerEphemeris,
            ObservationEpoch,
            RawImuBlock,
        )
        from sensor_msgs.msg import NavSatFix

        self.ctx = ctx
        p = ctx.params
        ekf = spec.build_filter(p)
        alignment = spec.build_alignment(p)
        folder = Path(p.text("live_config_dir")) if p.text("live_config_dir") else None

        def cfg(name: str) -> Path:
            return folder / name if folder is not None and (folder / name).is_file() else config_path(name)

        mech = load_mechanization(cfg("mechanization.yaml"))
        channels, _ = load_channels(cfg("imu_sampler.yaml"))
        gnss = load_gnss_settings(cfg("gnss.yaml"))
        self.options = pr.ProcessOptions(
            filter=ekf.filter,
            alignment=alignment,
            strapdown=mech.strapdown,
            levelling_max_s=ekf.levelling_max_s,
            moving_tilt_sigma_rad=ekf.moving_tilt_sigma_rad,
            use_gsf=ekf.gsf_enabled,
            second_pass=False,
            smooth=False,
        )
        s = gnss.solver
        inputs = pr.GnssInputs(
            EphemerisStore(gnss.ephemeris, []),
            s,
            gnss.dd,
            UndifferencedSettings(
                s.signal,
                s.elevation_mask_rad,
                s.atmosphere,
                s.tropo_mapping,
                s.klobuchar_default,
                s.apply_ionosphere,
                s.apply_troposphere,
            ),
            [],
            None,
            None,
        )
        live = build_nav(
            p,
            lambda: LiveSettings(p.number("live_max_master_wait_s"), p.number("live_hold_s")),
        )
        self.rate_hz = mech.design.sample_rate_hz
        rows = RowBuilder(
            ImuCompensator(mech.design, mech.compensation, channels, mech.tolerance_ns),
            p.number("live_history_s"),
        )
        self.filter = LiveFilter(self.options, inputs, rows, live)
        self.fix_frame = p.text("fix_frame_id")
        # a restarted ekf takes the running INS's state: it waits for one from its first raw block
        # on (not from its start: on a loaded machine discovery takes seconds, and a window that had
        # closed before the first InsState arrived made it level again while the vehicle moved)
        self.reinit_wait_s = p.number("live_reinit_wait_s")
        self.block_wait_max_s = p.number("live_block_wait_max_s")
        self.block_period_s = 0.0   # of the last raw block
        self.block_taken_s = 0.0    # monotonic time the last raw block was taken
        self._block_taken_at_last_wake = 0.0
        # monotonic time a row was taken minus its GPS time, s, of the last blocks: their minimum is
        # when a block arrives (the others were taken late, at a later wake-up)
        self.arrival_offsets: deque[float] = deque(maxlen=_ARRIVAL_BLOCKS)
        self.reinit_until: float | None = None
        self.pending_ins: list[Any] = []   # running-INS states of the wait, oldest first
        self.sequence = 0
        self.last: EpochResult | None = None
        self.counts: dict[str, int] = {
            "blocks": 0,
            "remote_epochs": 0,
            "master_epochs": 0,
            "ephemerides": 0,
            "headings": 0,
            "corrections": 0,
            "wrong_rate_blocks": 0,
        }
        self.updates: dict[str, int] = {}
        self.gated: dict[str, int] = {}
        node = ctx.node
        self.pub_corr = node.create_publisher(FilterCorrection, topics.CORRECTION, qos.EPOCH_OUTPUTS)
        self.pub_fix = node.create_publisher(NavSatFix, topics.FIX, qos.EPOCH_OUTPUTS)
        self.ins_sub = node.create_subscription(InsState, topics.INS_STATE, self._on_ins_locked, qos.SENSOR)
        self.diagnostics = Diagnostics(ctx, self._report_locked)
        # the raw blocks and the GNSS inputs in one thread of their own, one wait set
        # (skeleton.DedicatedReader: the executor's ~0.4 ms of CPU per 64 Hz block saved); the InsState
        # of a restart and the diagnostics in the executor's thread, all under one lock. A GNSS
        # message wakes the reader; the raw blocks do not: they are taken at every wake-up and when
        # the filter's next step is due (_after_wake), not one wake-up per 64 Hz block. In a wake-up
        # the GNSS messages are taken before the blocks, and each block takes those that arrived
        # since (_take_waiting_inputs); the filter steps after them.
        self.lock = threading.Lock()
        with self.lock:  # no callback before the reader's subscriptions are known here
            self.reader = DedicatedReader(
                ctx,
                "reader",
                [
                    ReaderTopic(ObservationEpoch, topics.REMOTE_OBS, qos.INPUTS, self._on_remote),
                    ReaderTopic(ObservationEpoch, topics.MASTER_OBS, qos.INPUTS, self._on_master),
                    ReaderTopic(GpsEphemeris, topics.EPHEMERIS, qos.LATCHED_INPUTS, self._on_eph),
                    ReaderTopic(KeplerEphemeris, topics.KEPLER_EPHEMERIS, qos.LATCHED_INPUTS,
                                self._on_kepler_eph),
                    ReaderTopic(GlonassEphemeris, topics.GLONASS_EPHEMERIS, qos.LATCHED_INPUTS,
                                self._on_glonass_eph),
                    ReaderTopic(DualAntennaHeading, topics.HEADING, qos.INPUTS, self._on_heading),
                    ReaderTopic(RawImuBlock, topics.RAW_IMU, qos.RAW, self._on_block, wakes=False),
                ],
                self.lock,
                after_wake=self._after_wake,
            )
            self.input_subs = self.reader.subscriptions[:-1]

    def _on_ins_locked(self, msg: Any) -> None:
        with self.lock:
            self._on_ins(msg)

    def _report_locked(self) -> tuple[int, str, dict[str, Any]]:
        with self.lock:
            return self._report()

    # ----------------------------------------------------------------- inputs
    def _take_waiting_inputs(self) -> None:
        """Every GNSS message already waiting in the DDS queues, before a step. The executor hands
        out one message per subscription per round: a node that is behind (a stall, a bag played
        faster than it keeps up) would take one of a burst of ephemerides or observations per raw
        block and step on blocks whose epochs' messages are already here (measured: 421
        ephemerides at a bag's start reached the ekf over 40 s of data at 20x, the first
        correction 38 s late)."""
        for sub in self.input_subs:
            for msg in take_waiting(sub, _MAX_TAKE):
                sub.callback(msg)

    def _on_block(self, msg: Any) -> None:
        self._take_waiting_inputs()
        if abs(msg.sample_rate_hz - self.rate_hz) > 1e-9:
            self.counts["wrong_rate_blocks"] += 1
            return
        try:
            volts = convert.raw_imu_is_volts(msg)  # volts: the channel calibration; else as they are
        except ValueError as err:
            self.counts["bad_units_blocks"] = self.counts.get("bad_units_blocks", 0) + 1
            self.ctx.log.error(str(err), throttle_duration_sec=10.0)
            return
        self.counts["blocks"] += 1
        times, samples = convert.raw_imu_samples(msg)
        self.filter.add_samples(times, samples, volts)
        self.block_period_s = len(times) / self.rate_hz
        self.block_taken_s = time.monotonic()
        store = self.filter.rows.store
        if len(store.t):  # when the rows of a block are in, against their time: the earliest of late
            self.arrival_offsets.append(self.block_taken_s - store.end_ns / 1e9)
        if self.reinit_until is None:
            self.reinit_until = time.monotonic() + self.reinit_wait_s

    def _after_wake(self) -> float | None:
        """After the blocks and messages of a wake-up (skeleton.DedicatedReader): re-initialize from
        the running INS or step the filter; returns how long the reader may wait for the next
        GNSS message before it takes the blocks in again: until the block that brings the rows to
        the filter's next due time (LiveFilter.due_ns) should be in (the blocks come in real time:
        the row's GPS time plus the earliest offset of arrival seen, plus a quarter block period),
        at most ``live_block_wait_max_s``."""
        if self.reinit_until is None:
            return self.block_wait_max_s  # no raw block yet
        self._reinitialize_if_possible()
        now = time.monotonic()
        if not self.filter.initialized and now < self.reinit_until:
            return min(self.block_wait_max_s, self.reinit_until - now)  # a running INS may still come
        self._step()
        due, store = self.filter.due_ns, self.filter.rows.store
        if due is None or len(store.t) == 0 or not self.arrival_offsets:
            return self.block_wait_max_s
        period, dt_ns = self.block_period_s, store.dt_ns
        rows_ahead = max(-(-(due - store.end_ns) // dt_ns), 1)   # rows until the first at or after due
        due_row_ns = store.end_ns + rows_ahead * dt_ns
        due_in_s = due_row_ns / 1e9 + min(self.arrival_offsets) + _DUE_MARGIN_BLOCKS * period - now
        # a block later than due: looked for again a quarter period later, then once per period
        # (64 Hz at most while the sampler is late or stopped, never a busy loop)
        late = self.block_taken_s == self._block_taken_at_last_wake
        self._block_taken_at_last_wake = self.block_taken_s
        floor = period if late else _DUE_MARGIN_BLOCKS * period
        return min(self.block_wait_max_s, max(due_in_s, floor))

    def _on_remote(self, msg: Any) -> None:
        self.counts["remote_epochs"] += 1
        self.filter.add_remote(convert.observation_epoch_core(msg))

    def _on_master(self, msg: Any) -> None:
        self.counts["master_epochs"] += 1
        self.filter.add_master(convert.observation_epoch_core(msg))

    def _on_eph(self, msg: Any) -> None:
        self.counts["ephemerides"] += 1
        self.filter.add_ephemeris(convert.gps_ephemeris_core(msg))

    def _on_kepler_eph(self, msg: Any) -> None:
        """Galileo / BeiDou sets into the same EphemerisStore; a message of another system is counted."""
        try:
            eph = convert.kepler_ephemeris_core(msg)
        except ValueError:
            self.counts["ephemerides_refused"] = self.counts.get("ephemerides_refused", 0) + 1
            return
        key = f"ephemerides_{eph.system.name.lower()}"
        self.counts[key] = self.counts.get(key, 0) + 1
        self.filter.add_ephemeris(eph)

    def _on_glonass_eph(self, msg: Any) -> None:
        self.counts["ephemerides_glonass"] = self.counts.get("ephemerides_glonass", 0) + 1
        self.filter.add_ephemeris(convert.glonass_ephemeris_core(msg))

    def _on_heading(self, msg: Any) -> None:
        h = convert.dual_antenna_heading_core(msg)
        self.filter.saw_heading(h.gps_ns)   # the GNSS epoch of this time need not wait for it
        if not msg.flags & msg.FLAG_HEADING_VALID:
            return
        sigma = (
            h.heading_sigma_rad if np.isfinite(h.heading_sigma_rad) and h.heading_sigma_rad > 0 else np.nan
        )
        if not np.isfinite(sigma):
            self.counts["headings_without_sigma"] = self.counts.get("headings_without_sigma", 0) + 1
            return  # a heading without a sigma cannot be weighted
        self.counts["headings"] += 1
        self.filter.add_heading(pr.HeadingObservation(h.gps_ns, h.heading_rad, float(sigma)))

    def _on_ins(self, msg: Any) -> None:
        waited_out = self.reinit_until is not None and time.monotonic() > self.reinit_until
        if waited_out or self.filter.initialized:
            self.ctx.node.destroy_subscription(self.ins_sub)
            return
        if msg.mode != msg.MODE_ALIGNING and msg.state_dim == 17:
            self.pending_ins.append(msg)
        elif msg.mode == msg.MODE_ALIGNING and not self.pending_ins:
            # the INS is aligning itself (a fresh start): there is no running state to take
            self.reinit_until = time.monotonic()

    def _reinitialize_if_possible(self) -> None:
        """Start from the newest running-INS state inside the rows received so far. The states are
        kept: the mechanization's latest is usually ahead of this node's rows (a restarted ekf
        catches up through a backlog, more so on a loaded machine), so taking only the latest
        never matched; one older than the rows can never be used and is dropped."""
        if not self.pending_ins or self.filter.initialized:
            return
        store = self.filter.rows.store
        usable = [m for m in self.pending_ins if store.start_ns <= int(m.gps_time_ns) <= store.end_ns]
        self.pending_ins = [m for m in self.pending_ins if int(m.gps_time_ns) > store.end_ns]
        for msg in reversed(usable):
            t, _, pos, vel, q, cov, gyro, accel = convert.ins_state_core(msg)
            if self.filter.initialize_from(StrapdownState(t, pos, vel, q), cov, gyro, accel):
                self.pending_ins = []
                self.ctx.log.info("re-initialized from the running INS (mechanization node)")
                return

    # ----------------------------------------------------------------- filter
    def _step(self) -> None:
        results = self.filter.step()
        for r in results:
            for u in r.updates:
                self.updates[u.kind] = self.updates.get(u.kind, 0) + (1 if u.accepted_rows else 0)
                self.gated[u.kind] = self.gated.get(u.kind, 0) + len(u.rejected_rows)
        # every epoch, also each of a batch (the catch-up after the initialization, which waits for
        # the levelling): the recorded outputs are complete; the mechanization applies the newest
        for r in results:
            self._publish(r)
        if results:
            self.last = results[-1]

    def _publish(self, r: EpochResult) -> None:
        self.sequence += 1
        leap = convert.leap_seconds(r.gps_ns)
        self.pub_corr.publish(convert.filter_correction(r, self.sequence, leap))
        self.counts["corrections"] += 1
        nav = nav_output(
            r.state.pos_e,
            r.state.vel_e,
            r.state.q_e_b,
            r.covariance,
            r.state.prev_omega_ib_b,
            r.state.prev_f_b,
        )
        self.pub_fix.publish(
            convert.nav_sat_fix(
                nav.lat_rad,
                nav.lon_rad,
                nav.height_m,
                nav.pos_cov_enu_m2,
                r.gps_ns,
                leap,
                self.fix_frame,
                convert.FIX_STATUS.get(r.mode, 0),
            )
        )

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        values: dict[str, Any] = {
            **self.counts,
            **{f"updates.{k}": v for k, v in self.updates.items()},
            **{f"gated_rows.{k}": v for k, v in self.gated.items()},
            **{f"stats.{k}": v for k, v in self.filter.stats.items()},
        }
        if self.last is None:
            return Diagnostics.WARN, "initializing (waiting for GNSS and levelling)", values
        r = self.last
        sig = np.sqrt(np.maximum(np.diag(r.covariance)[:3], 0.0))
        values.update(
            {
                "mode": r.mode,
                "satellites": r.num_sats,
                "position_sigma_m": f"{float(np.linalg.norm(sig)):.2f}",
            }
        )
        nis = [u.nis for u in r.updates if u.accepted_rows]
        if nis:
            values["last_nis"] = f"{nis[-1]:.2f}"
        level = Diagnostics.OK if r.mode == "ins-dgps" else Diagnostics.WARN
        return level, f"{r.mode}, {r.num_sats} satellites, sigma {float(np.linalg.norm(sig)):.2f} m", values

    def close(self) -> None:
        self.reader.close()


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, spec.SPECS, EkfApp, argv)


if __name__ == "__main__":
    sys.exit(main())
