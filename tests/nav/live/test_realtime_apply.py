"""RealtimeIns.apply (the mechanization node's late correction): the restarted INS carries the
rates of the row that holds the epoch, as the filter's own state does, so re-integrating from a
correction equal to the filter's state reproduces the filter's trajectory exactly."""

from __future__ import annotations

from typing import Any

import numpy as np

from insgps_ros.nav import earth
from insgps_ros.nav.filter.engine import InsEngine
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.compensation import ImuCompensator
from insgps_ros.nav.live.realtime import Correction, RealtimeIns
from insgps_ros.nav.strapdown import StrapdownState
from insgps_ros.params import ekf as ekf_params
from insgps_ros.params.imu_sampler import load_channels
from insgps_ros.params.mechanization import load_mechanization


def _turning_samples(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """640 Hz engineering-unit samples of a vehicle wobbling about all axes (rates change row to row)."""
    period = 1_562_500
    t = 500 * NS_PER_S + np.arange(round(seconds * 640), dtype=np.int64) * period
    s = (t - t[0]) / NS_PER_S
    x = np.empty((len(t), 7))
    x[:, 0] = 0.3 * np.sin(2 * np.pi * 0.7 * s)
    x[:, 1] = 0.2 * np.cos(2 * np.pi * 0.5 * s)
    x[:, 2] = 0.4 * np.sin(2 * np.pi * 0.3 * s + 1.0)
    x[:, 3] = 0.5 * np.sin(2 * np.pi * 0.4 * s)
    x[:, 4] = 1.0 + 0.3 * np.cos(2 * np.pi * 0.6 * s)
    x[:, 5] = 9.81
    x[:, 6] = 30.0
    return t, x


def _realtime_ins(history_s: float, aided_timeout_s: float) -> tuple[RealtimeIns, Any, Any]:
    """The mechanization node's RealtimeIns from the shipped config, with its settings."""
    mech = load_mechanization()
    channels, _ = load_channels()
    cfg = ekf_params.load_ekf_settings().filter
    ins = RealtimeIns(ImuCompensator(mech.design, mech.compensation, channels, mech.tolerance_ns), cfg,
                      mech.strapdown, history_s=history_s, aided_timeout_s=aided_timeout_s)
    return ins, mech, cfg


def test_apply_restarts_with_the_rates_of_the_row_holding_the_epoch() -> None:
    ins, mech, cfg = _realtime_ins(history_s=30.0, aided_timeout_s=3.0)
    t, x = _turning_samples(12.0)
    for k in range(0, len(t), 64):
        ins.add_samples(t[k : k + 64], x[k : k + 64], volts=False)
    rows = ins.rows.rows()
    assert len(rows) > 500
    # the filter: an engine started at a row end, advanced to an epoch inside a later row
    pos = earth.geodetic_to_ecef(np.radians(51.0), np.radians(-114.0), 1100.0)
    q = np.array([0.3, -0.5, 0.6, 0.55])
    start = StrapdownState(int(rows.gps_ns_end[20]), pos, np.array([3.0, -2.0, 1.0]), q / np.linalg.norm(q))
    drift, bias = np.array([1e-5, -2e-5, 3e-5]), np.array([0.01, -0.02, 0.005])
    p0 = np.eye(17) * 1e-4
    filt = InsEngine(start, p0, cfg, mech.strapdown, drift, bias)
    filt.set_rows(rows)
    epoch = int(rows.gps_ns_end[300]) - rows.dt_ns // 3          # inside row 300
    filt.advance_to(epoch)
    s = filt.state
    c = Correction(1, epoch, s.pos_e, s.vel_e, s.q_e_b, p0, drift, bias)
    assert ins.apply(c)
    assert ins.engine is not None
    np.testing.assert_array_equal(s.prev_omega_ib_b, rows.omega_ib_b[300] - drift)  # the filter's own
    filt.advance_to(rows.end_ns)
    got, want = ins.engine.state, filt.state
    assert got.gps_ns == want.gps_ns
    # the same computation: equal to float rounding (the old row i-1 rates: ~1e-5 rad of attitude)
    np.testing.assert_allclose(got.pos_e, want.pos_e, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.vel_e, want.vel_e, rtol=0, atol=1e-10)
    np.testing.assert_allclose(got.q_e_b, want.q_e_b, rtol=0, atol=1e-13)


def test_a_correction_older_than_the_history_is_refused_counted_and_the_sigmas_grow_free_inertial() -> None:
    """The ekf lagging more than ``history_s`` (the loaded machine of README "The daemon"): its
    correction is refused and counted, the INS keeps integrating, reports free-inertial after
    ``aided_timeout_s`` and its published position sigma grows row by row (honest, not frozen)."""
    ins, _, _ = _realtime_ins(history_s=5.0, aided_timeout_s=1.0)
    t, x = _turning_samples(14.0)
    first = 4 * 640
    for k in range(0, first, 64):
        ins.add_samples(t[k : k + 64], x[k : k + 64], volts=False)
    rows = ins.rows.rows()
    pos = earth.geodetic_to_ecef(np.radians(51.0), np.radians(-114.0), 1100.0)
    q = np.array([0.3, -0.5, 0.6, 0.55])
    epoch = int(rows.gps_ns_end[-10])
    old = Correction(1, epoch, pos, np.array([3.0, -2.0, 1.0]), q / np.linalg.norm(q), np.eye(17) * 1e-4,
                     np.zeros(3), np.zeros(3))
    assert ins.apply(old)
    outputs = ins.outputs()
    for k in range(first, len(t), 64):
        ins.add_samples(t[k : k + 64], x[k : k + 64], volts=False)
        outputs += ins.outputs()
    assert ins.rows.start_ns > epoch                      # the epoch has left the 5 s history
    assert not ins.apply(old)
    assert ins.counts["corrections_too_old"] == 1 and ins.counts["corrections_applied"] == 1
    assert ins.engine is not None                         # still integrating, free-inertial
    outputs += ins.outputs()
    assert outputs[-1].mode.name == "FREE_INERTIAL"
    var = np.array([np.trace(o.covariance[:3, :3]) for o in outputs])
    assert len(var) > 500
    assert np.all(np.diff(var) >= 0.0) and var[-1] > 100.0 * var[0]
