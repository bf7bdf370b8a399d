"""The real-time INS of the mechanization node, corrected late by the filter with re-integration.

Input: raw 640 Hz samples with their GPS times (RawImuBlock). Chain: :class:`.resample.GridResampler`
onto the GPS grid -> :class:`~insgps_ros.nav.imu.compensation.ImuCompensator` (low-pass, 10:1
average, calibration, temperature, misalignment; §3.2) -> 64 Hz rows kept for ``history_s`` ->
:class:`~insgps_ros.nav.filter.engine.InsEngine` (e-frame strapdown, §3.3, and the error-state
covariance propagated with the filter's own model, so the published sigmas grow honestly between
corrections).

Corrections (DESIGN.md, "Feedback across processes"). The filter runs in another process and
reaches a GPS epoch t only after its data arrived (receiver and base latency), while this INS is
already past t. A :class:`Correction` carries the filter's corrected state at t (position,
velocity, attitude of the IMU point), its covariance after the update and its sensor-error
estimates. :meth:`RealtimeIns.apply` restarts the engine from that state at t and re-integrates
the stored rows from t to the newest one with the new estimates, so the applied correction is
exact at t, not a late approximation. A correction older than the history is refused and counted
(the filter is lagging more than ``history_s``); one newer than the rows waits until the rows
reach it.

Before the first correction there is no state (the filter initializes from GNSS, §3.4): the INS
reports ``aligning`` and outputs nothing. Without corrections for ``aided_timeout_s`` it reports
``free_inertial``.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter.config import FilterConfig
from insgps_ros.nav.filter.engine import InsEngine
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.compensation import ImuCompensator
from insgps_ros.nav.live.rows import RowBuilder
from insgps_ros.nav.strapdown import StrapdownConfig, StrapdownState

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class InsMode(IntEnum):
    """As ``insgps_msgs/InsState`` MODE_*."""

    ALIGNING = 0
    FREE_INERTIAL = 1
    AIDED = 2


@dataclass(frozen=True)
class Correction:
    """The filter's corrected state at a GPS epoch (see the module docstring)."""

    sequence: int
    gps_ns: int
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray
    covariance: FloatArray
    gyro_drift_b: FloatArray
    accel_bias_b: FloatArray


@dataclass(frozen=True)
class InsOutput:
    """One 64 Hz navigation output: the state at the end of a row, the rates used, the covariance."""

    gps_ns: int
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray
    omega_ib_b: FloatArray          # compensated, filter feedback applied (body axes)
    f_b: FloatArray
    covariance: FloatArray          # error-state covariance at gps_ns (filter state order)
    gyro_drift_b: FloatArray
    accel_bias_b: FloatArray
    mode: InsMode


class RealtimeIns:
    def __init__(self, compensator: ImuCompensator, filter_config: FilterConfig,
                 strapdown_config: StrapdownConfig, history_s: float, aided_timeout_s: float) -> None:
        if history_s <= 0 or aided_timeout_s <= 0:
            raise NavError(f"real-time INS: history_s {history_s} and aided_timeout_s {aided_timeout_s} "
                           "must be > 0")
        self.compensator = compensator
        self.filter_config = filter_config
        self.strapdown_config = strapdown_config
        self.builder = RowBuilder(compensator, history_s)
        self.rows = self.builder.store
        self.aided_timeout_ns = round(aided_timeout_s * NS_PER_S)
        self.engine: InsEngine | None = None
        self.counts: Counter[str] = Counter()
        self._pending: Correction | None = None
        self._last_correction_ns: int | None = None
        self._published_ns: int | None = None

    # ----------------------------------------------------------------- input
    def add_samples(self, times_ns: IntArray, samples: FloatArray, volts: bool = True) -> int:
        """Raw samples (7 channels; volts or engineering units, :mod:`.rows`) with their GPS times;
        returns the number of new 64 Hz rows."""
        new, joined = self.builder.add_samples(times_ns, samples, volts)
        if not joined and self.engine is not None:
            self.engine = None                      # cannot integrate across missing data
            self.counts["state_lost_at_gap"] += 1
        if self._pending is not None and self.rows.end_ns >= self._pending.gps_ns:
            pending, self._pending = self._pending, None
            self.apply(pending)
        return new

    def apply(self, c: Correction) -> bool:
        """Restart from the filter's state at its epoch and re-integrate to the newest row."""
        if len(self.rows.t) == 0 or c.gps_ns < self.rows.start_ns:
            self.counts["corrections_too_old"] += 1
            return False
        if c.gps_ns > self.rows.end_ns:
            self._pending = c                     # rows not here yet
            self.counts["corrections_waiting_for_rows"] += 1
            return True
        rows = self.rows.rows()
        # the rates of the row whose interval holds the epoch, (end[i-1], end[i]]: the filter's state
        # at c.gps_ns carries them as prev_* (InsEngine.advance_to ends in that row), and the next
        # step's coning/sculling terms use them; the filter subtracted its estimates from before the
        # update, this the updated ones (a difference of the drift's update times a coning term)
        i = int(np.searchsorted(rows.gps_ns_end, c.gps_ns, side="left"))
        i = min(i, len(rows) - 1)
        prev_w = rows.omega_ib_b[i] - c.gyro_drift_b
        prev_f = rows.f_b[i] - c.accel_bias_b
        state = StrapdownState(c.gps_ns, c.pos_e, c.vel_e, c.q_e_b, prev_w, prev_f)
        engine = InsEngine(state, c.covariance, self.filter_config, self.strapdown_config,
                           c.gyro_drift_b, c.accel_bias_b)
        engine.set_rows(rows)
        if self.rows.end_ns > c.gps_ns:
            engine.advance_to(self.rows.end_ns)
            engine.propagate_covariance()
        self.engine = engine
        self._last_correction_ns = c.gps_ns
        self.counts["corrections_applied"] += 1
        self.counts["reintegrated_rows"] += int(np.count_nonzero(rows.gps_ns_end > c.gps_ns))
        return True

    # ----------------------------------------------------------------- output
    def mode(self) -> InsMode:
        if self.engine is None:
            return InsMode.ALIGNING
        assert self._last_correction_ns is not None
        if self.engine.state.gps_ns - self._last_correction_ns > self.aided_timeout_ns:
            return InsMode.FREE_INERTIAL
        return InsMode.AIDED

    def outputs(self) -> list[InsOutput]:
        """One output per row not yet published (integrating and propagating row by row)."""
        eng = self.engine
        if eng is None:
            return []
        rows = self.rows.rows()
        eng.set_rows(rows)
        start = eng.state.gps_ns if self._published_ns is None else max(self._published_ns, eng.state.gps_ns)
        out: list[InsOutput] = []
        if self._published_ns is None or eng.state.gps_ns > self._published_ns:
            out.append(self._output(eng))           # the state reached by apply()
        for k in np.flatnonzero(rows.gps_ns_end > start):
            t = int(rows.gps_ns_end[k])
            eng.advance_to(t)
            eng.propagate_covariance()
            out.append(self._output(eng))
        if out:
            self._published_ns = out[-1].gps_ns
        return out

    def _output(self, eng: InsEngine) -> InsOutput:
        s = eng.state
        return InsOutput(s.gps_ns, s.pos_e, s.vel_e, s.q_e_b, s.prev_omega_ib_b, s.prev_f_b, eng.p.copy(),
                         eng.gyro_drift_b.copy(), eng.accel_bias_b.copy(), self.mode())
