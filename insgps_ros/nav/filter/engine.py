"""The step-wise INS/GPS engine: mechanization, covariance between epochs, updates, feedback.

One object holds the nominal (mechanized) state of the IMU point, the filter covariance and the
sensor-error feedback. It is fed 64 Hz compensated rows (interval means ending at ``gps_ns_end``,
*without* the filter's feedback: the engine subtracts its own drift/bias estimates, which is the
last step of :func:`insgps_ros.nav.imu.compensation.compensate`, so this equals feeding the
estimates back into the compensation, end of §5.3.2) and measurement epochs in time order.

Epoch times: a GPS epoch falls between two 64 Hz rows. :meth:`InsEngine.advance_to` integrates the
nominal to exactly the epoch time, the last row split into a partial step
(:func:`insgps_ros.nav.strapdown_fast.run_steps`, the arithmetic of
:func:`insgps_ros.nav.strapdown.step` for any step length), and accumulates the transition matrix
and process noise over the same steps (:mod:`.error_model_fast`). After the update the rest of the
row is integrated with the corrected state and the new sensor estimates, so the correction is
applied exactly at the epoch, not at the next row.

Covariance time: P refers to the time of the last :meth:`propagate_covariance` call; Phi and Q
accumulate from there to the nominal's time. :meth:`update` first brings P to the nominal's time.

A late measurement (live operation, the ekf node) is handled by the caller feeding epochs in time
order and the engine lagging the IMU stream (it only integrates up to the epochs it is given);
:func:`reintegrate` re-runs stored rows from a corrected state for the node that publishes the
real-time state (DESIGN.md, "Feedback across processes").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import strapdown, strapdown_fast
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import error_model, error_model_fast, kalman
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.config import FilterConfig
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.strapdown import StrapdownConfig, StrapdownState

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
DEFAULT_STRAPDOWN = StrapdownConfig()


@dataclass(frozen=True)
class ImuRows:
    """64 Hz compensated rows: interval means over (gps_ns_end - dt_ns, gps_ns_end], body axes, SI."""

    gps_ns_end: IntArray
    omega_ib_b: FloatArray
    f_b: FloatArray
    dt_ns: int

    def __len__(self) -> int:
        return len(self.gps_ns_end)

    @property
    def start_ns(self) -> int:
        return int(self.gps_ns_end[0]) - self.dt_ns

    @property
    def end_ns(self) -> int:
        return int(self.gps_ns_end[-1])


@dataclass
class Steps:
    """Mechanization steps just integrated: end times, end states, the rates used, lengths."""

    gps_ns: IntArray
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray
    omega_ib_b: FloatArray
    f_b: FloatArray
    dt_s: FloatArray

    def __len__(self) -> int:
        return len(self.gps_ns)


def _steps_between(rows: ImuRows, t0: int, t1: int, start_row: int) -> tuple[list[int], list[int]]:
    """Row indices and step end times covering (t0, t1]; searching from ``start_row``."""
    idx: list[int] = []
    ends: list[int] = []
    ends_all = rows.gps_ns_end
    n = len(rows)
    # the first row at or after start_row that ends after t0 (the rows are in time order): a binary
    # search, not a walk from the hint, which the live nodes reset to 0 on every new window of rows
    # (a walk over 30 s of 64 Hz rows for each 64 Hz output, measured 0.3-1.5 ms a call)
    i = max(int(start_row), int(np.searchsorted(ends_all, t0, side="right")))
    t = t0
    while t < t1:
        if i >= n:
            raise NavError(f"IMU rows end at GPS ns {rows.end_ns}; the filter needs data to {t1}")
        end_i = int(ends_all[i])
        start = end_i - rows.dt_ns
        if start > t:
            raise NavError(f"IMU rows have a gap: no data between GPS ns {t} and {start}")
        end = min(end_i, t1)
        idx.append(i)
        ends.append(end)
        t = end
        if end == end_i:
            i += 1
    return idx, ends


@dataclass
class EngineCounters:
    updates: dict[str, int] = field(default_factory=dict)
    rejected_rows: dict[str, int] = field(default_factory=dict)
    rejected_sources: dict[str, int] = field(default_factory=dict)
    offered_rows: dict[str, int] = field(default_factory=dict)


class InsEngine:
    """Nominal state + covariance + feedback, advanced row by row and updated epoch by epoch."""

    def __init__(
        self,
        state: StrapdownState,
        p0: FloatArray,
        config: FilterConfig,
        strapdown_config: StrapdownConfig = DEFAULT_STRAPDOWN,
        gyro_drift_b: FloatArray | None = None,
        accel_bias_b: FloatArray | None = None,
        clock_m: float = 0.0,
        clock_drift_mps: float = 0.0,
    ) -> None:
        p = np.array(p0, dtype=np.float64)
        if p.shape != (ix.N_STATES, ix.N_STATES) or not np.all(np.isfinite(p)):
            raise NavError(f"filter: initial covariance must be a finite {ix.N_STATES}x{ix.N_STATES} matrix")
        self.state = state
        self.p = 0.5 * (p + p.T)
        self.config = config
        self.strapdown_config = strapdown_config
        self.gyro_drift_b = np.zeros(3) if gyro_drift_b is None else np.array(gyro_drift_b, dtype=np.float64)
        self.accel_bias_b = np.zeros(3) if accel_bias_b is None else np.array(accel_bias_b, dtype=np.float64)
        self.clock_m = float(clock_m)
        self.clock_drift_mps = float(clock_drift_mps)
        self.cov_gps_ns = state.gps_ns
        self.phi = np.eye(ix.N_STATES)
        self.q = np.zeros((ix.N_STATES, ix.N_STATES))
        self._rows: ImuRows | None = None
        self._row_hint = 0
        self.last_omega_ib_b = np.array(state.prev_omega_ib_b, dtype=np.float64)
        self.counters = EngineCounters()
        self._use_fast = error_model_fast.AVAILABLE and strapdown_fast.AVAILABLE

    # -- IMU ---------------------------------------------------------------------------------------

    def set_rows(self, rows: ImuRows) -> None:
        """The rows to integrate from (a whole run, or a growing window for live use)."""
        self._rows = rows
        self._row_hint = 0

    def advance_to(self, t_ns: int) -> Steps:
        """Integrate the nominal to ``t_ns`` (partial last step) and accumulate Phi and Q."""
        t_ns = int(t_ns)
        t0 = self.state.gps_ns
        if t_ns < t0:
            raise NavError(f"filter: cannot go back from GPS ns {t0} to {t_ns}")
        if self._rows is None:
            raise NavError("filter: no IMU rows")
        empty = Steps(
            np.empty(0, np.int64),
            np.empty((0, 3)),
            np.empty((0, 3)),
            np.empty((0, 4)),
            np.empty((0, 3)),
            np.empty((0, 3)),
            np.empty(0),
        )
        if t_ns == t0:
            return empty
        rows = self._rows
        idx, ends = _steps_between(rows, t0, t_ns, self._row_hint)
        self._row_hint = max(idx[-1] - 1, 0)
        ii = np.asarray(idx, dtype=np.int64)
        ends_a = np.asarray(ends, dtype=np.int64)
        dt_ns = np.diff(np.concatenate([[t0], ends_a]))
        dt_s = dt_ns / NS_PER_S
        omega = rows.omega_ib_b[ii] - self.gyro_drift_b
        f = rows.f_b[ii] - self.accel_bias_b
        st = self.state
        if self._use_fast:
            pos, vel, q = strapdown_fast.run_steps(
                st.pos_e,
                st.vel_e,
                st.q_e_b,
                st.prev_omega_ib_b,
                st.prev_f_b,
                omega,
                f,
                dt_s,
                self.strapdown_config.coning_sculling,
            )
        else:
            pos, vel, q = np.empty((len(ii), 3)), np.empty((len(ii), 3)), np.empty((len(ii), 4))
            s = st
            for k in range(len(ii)):
                s = strapdown.step(s, omega[k], f[k], int(dt_ns[k]), self.strapdown_config)
                pos[k], vel[k], q[k] = s.pos_e, s.vel_e, s.q_e_b
        pos_start = np.vstack([st.pos_e[None], pos[:-1]])
        q_start = np.vstack([st.q_e_b[None], q[:-1]])
        prop = error_model_fast.propagate if self._use_fast else error_model.propagate
        self.phi, self.q = prop(pos_start, q_start, omega, f, dt_s, self.config, self.phi, self.q)
        self.state = StrapdownState(t_ns, pos[-1], vel[-1], q[-1], omega[-1], f[-1])
        self.last_omega_ib_b = omega[-1]
        span = (t_ns - t0) / NS_PER_S
        self.clock_m += self.clock_drift_mps * span
        return Steps(ends_a, pos, vel, q, omega, f, dt_s)

    # -- covariance ----------------------------------------------------------------------------------

    def propagate_covariance(self) -> FloatArray:
        """P <- Phi P Phi^T + Q up to the nominal's time; returns the Phi used (for the smoother)."""
        phi = self.phi
        p = phi @ self.p @ phi.T + self.q
        self.p = 0.5 * (p + p.T)
        self.cov_gps_ns = self.state.gps_ns
        self.phi = np.eye(ix.N_STATES)
        self.q = np.zeros((ix.N_STATES, ix.N_STATES))
        return phi

    # -- updates -----------------------------------------------------------------------------------

    def update(self, m: kalman.MeasurementSet) -> kalman.UpdateResult:
        """Gate (eq. 5.20) and update with one measurement set at the nominal's time; feed back."""
        return self.update_many([m])[0]

    def update_many(self, sets: list[kalman.MeasurementSet]) -> list[kalman.UpdateResult]:
        """Gate each set with its type's gate, one joint update of what passed, then feed back."""
        if self.cov_gps_ns != self.state.gps_ns:
            self.propagate_covariance()
        cfg = self.config
        dx, p_new, results = kalman.update_many(
            self.p, [(m, cfg.gate(m.kind)) for m in sets], cfg.gate_max_rejected
        )
        c = self.counters
        for res in results:
            k = res.kind
            c.offered_rows[k] = c.offered_rows.get(k, 0) + res.offered_rows
            c.rejected_rows[k] = c.rejected_rows.get(k, 0) + len(res.rejected_rows)
            c.rejected_sources[k] = c.rejected_sources.get(k, 0) + len(res.rejected_sources)
            if res.accepted_rows:
                c.updates[k] = c.updates.get(k, 0) + 1
        if any(r.accepted_rows for r in results):
            self.p = p_new
            self.feed_back(dx)
        return results

    def feed_back(self, dx: FloatArray) -> None:
        """Remove estimated errors from the nominal and the sensor inputs; the error state is reset."""
        d = np.asarray(dx, dtype=np.float64)
        self.state = strapdown.apply_correction(self.state, -d[ix.POS], -d[ix.VEL], -d[ix.ATT])
        self.gyro_drift_b = self.gyro_drift_b + d[ix.GYRO]
        self.accel_bias_b = self.accel_bias_b + d[ix.ACCEL]
        self.clock_m -= float(d[ix.CLOCK])
        self.clock_drift_mps -= float(d[ix.CLOCK_DRIFT])

    # -- resets ------------------------------------------------------------------------------------

    def reset_states(self, idx: slice | list[int], variances: FloatArray) -> None:
        """Forget what the filter knew about some states: zero their cross-covariances, set variances."""
        if self.cov_gps_ns != self.state.gps_ns:
            self.propagate_covariance()
        sel = np.arange(ix.N_STATES)[idx]
        self.p[sel, :] = 0.0
        self.p[:, sel] = 0.0
        self.p[sel, sel] = np.asarray(variances, dtype=np.float64)

    def replace_state(self, state: StrapdownState) -> None:
        """Replace the nominal at the current time (alignment resets); keep the rates history."""
        if state.gps_ns != self.state.gps_ns:
            raise NavError(
                f"filter: replacement state at GPS ns {state.gps_ns}, engine at {self.state.gps_ns}"
            )
        self.state = StrapdownState(
            state.gps_ns,
            state.pos_e,
            state.vel_e,
            state.q_e_b,
            self.state.prev_omega_ib_b,
            self.state.prev_f_b,
        )

    @property
    def sigmas(self) -> FloatArray:
        return np.sqrt(np.maximum(np.diag(self.p), 0.0))


def reintegrate(
    state: StrapdownState,
    rows: ImuRows,
    t_end_ns: int,
    gyro_drift_b: FloatArray,
    accel_bias_b: FloatArray,
    config: StrapdownConfig = DEFAULT_STRAPDOWN,
) -> StrapdownState:
    """Re-run stored rows from a (corrected) state to ``t_end_ns`` with the given sensor feedback.

    What the mechanization node does when a correction stamped at an earlier epoch arrives.
    """
    idx, ends = _steps_between(rows, state.gps_ns, int(t_end_ns), 0)
    if not idx:
        return state
    ii = np.asarray(idx)
    dt_s = np.diff(np.concatenate([[state.gps_ns], ends])) / NS_PER_S
    omega = rows.omega_ib_b[ii] - np.asarray(gyro_drift_b)
    f = rows.f_b[ii] - np.asarray(accel_bias_b)
    pos, vel, q = strapdown_fast.run_steps(
        state.pos_e,
        state.vel_e,
        state.q_e_b,
        state.prev_omega_ib_b,
        state.prev_f_b,
        omega,
        f,
        dt_s,
        config.coning_sculling,
    )
    return StrapdownState(int(t_end_ns), pos[-1], vel[-1], q[-1], omega[-1], f[-1])


def initial_covariance(
    config: FilterConfig,
    pos_sigma_m: float,
    vel_sigma_mps: float,
    tilt_sigma_rad: float,
    heading_sigma_rad: float,
    dcm_e_l: FloatArray,
) -> FloatArray:
    """P0: position/velocity isotropic, attitude tilt and heading in l rotated into e, sensors from config."""
    p = np.zeros((ix.N_STATES, ix.N_STATES))
    p[ix.POS, ix.POS] = np.eye(3) * pos_sigma_m**2
    p[ix.VEL, ix.VEL] = np.eye(3) * vel_sigma_mps**2
    att_l = np.diag([tilt_sigma_rad**2, tilt_sigma_rad**2, heading_sigma_rad**2])
    p[ix.ATT, ix.ATT] = dcm_e_l @ att_l @ dcm_e_l.T
    p[ix.GYRO, ix.GYRO] = np.eye(3) * config.gyro_drift_sigma_radps**2
    p[ix.ACCEL, ix.ACCEL] = np.eye(3) * config.accel_bias_sigma_mps2**2
    p[ix.CLOCK, ix.CLOCK] = config.initial_clock_sigma_m**2
    p[ix.CLOCK_DRIFT, ix.CLOCK_DRIFT] = config.initial_clock_drift_sigma_mps**2
    if not math.isfinite(float(np.trace(p))):
        raise NavError("filter: non-finite initial covariance")
    return p
