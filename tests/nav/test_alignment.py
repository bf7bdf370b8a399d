"""Levelling (eq. 3.6), heading from GPS velocity, static detection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from insgps_ros.nav import alignment as al
from insgps_ros.nav import attitude as att
from insgps_ros.nav import earth
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu import compensation as cp
from insgps_ros.nav.imu import motionpak as mp
from insgps_ros.params import ekf, imu_sim

MG = 9.80665e-3


def _chain_output(traj: tr.Trajectory, model: mp.MotionPakModel) -> cp.CompensatedBlock:
    unity = cp.ChannelCalibration(np.ones(7), np.zeros(7))
    sim = mp.MotionPakSimulator(model, unity)
    chain = cp.ImuCompensator(cp.LowpassDesign(), cp.SensorCompensation())
    parts = [chain.process(int(ns[0]), x) for ns, x in mp.simulate(traj, sim, volts=False)]
    return cp.CompensatedBlock(np.concatenate([p.gps_ns_end for p in parts]),
                               np.concatenate([p.omega_ib_b for p in parts]),
                               np.concatenate([p.f_b for p in parts]),
                               np.concatenate([p.temp_C for p in parts]), parts[0].dt_ns)


@pytest.mark.parametrize(("roll_deg", "pitch_deg"), [(0.0, 0.0), (3.0, -2.0), (-40.0, 25.0), (170.0, 10.0)])
def test_level_inverts_eq_3_3_exactly(roll_deg: float, pitch_deg: float) -> None:
    dcm = att.dcm_l_b_from_euler(math.radians(roll_deg), math.radians(pitch_deg), 0.7)
    f_b = dcm.T @ np.array([0.0, 0.0, 9.81])
    roll, pitch = al.level(f_b)
    assert roll == pytest.approx(math.radians(roll_deg), abs=1e-12)
    assert pitch == pytest.approx(math.radians(pitch_deg), abs=1e-12)


def test_levelling_error_from_60_s_static_is_bias_over_g() -> None:
    """60 s static, MotionPak noise, fork lines, an uncompensated accelerometer bias b:
    roll error = -b_x/g, pitch error = b_y/g (small angles), to the noise of a 60 s mean."""
    bias = np.array([3.0, -2.0, 5.0]) * MG
    model = mp.MotionPakModel(accel_bias_poly=bias[:, None], seed=9,
                              gyro_noise_radps_per_rthz=np.full(3, math.radians(0.0075)),
                              accel_noise_mps2_per_rthz=np.full(3, 60e-6 * 9.80665),
                              fork_amplitude_radps=np.radians([0.4, 0.2, 0.3]),
                              fork_frequency_hz=np.array([259.0, 261.0, 262.5]))
    traj = tr.static_trajectory(75.0, heading_deg=30.0)
    out = _chain_output(traj, model)
    lev = al.level_static(out.gps_ns_end, out.omega_ib_b, out.f_b,
                          al.AlignmentConfig(static_min_duration_s=60.0))
    assert lev.period.duration_s >= 60.0
    g = float(np.linalg.norm(earth.normal_gravity_l(math.radians(51.08), 1100.0)))
    # The static trajectory is level at the IMU; the north gravity component tilts f by 1e-6 rad.
    truth = traj.sample(np.array([1.0]))
    true_roll, true_pitch = al.level(truth.f_b[0])
    noise = 3 * 60e-6 * 9.80665 / math.sqrt(60.0) / g  # 3 sigma of the 60 s mean, rad
    assert lev.roll_rad - true_roll == pytest.approx(-bias[0] / g, abs=noise + 1e-6)
    assert lev.pitch_rad - true_pitch == pytest.approx(bias[1] / g, abs=noise + 1e-6)


def test_static_periods_of_the_van_with_motionpak_noise() -> None:
    """With GPS speed, exactly the stops; from the IMU alone, the stops plus smooth cruising (the
    simulated road has no vibration: the documented limit of IMU-only detection)."""
    model = imu_sim.load_motionpak_model()
    traj = tr.van_trajectory(10.0)
    out = _chain_output(traj, model)
    config = ekf.load_alignment()
    t = (out.gps_ns_end - out.dt_ns // 2) / 1e9
    speed = np.linalg.norm(traj.sample(np.clip(t, 0.0, 600.0)).vel_l[:, :2], axis=1)
    periods = al.static_periods(out.gps_ns_end, out.omega_ib_b, out.f_b, config, gps_speed_mps=speed)
    found = [(p.start_ns / 1e9, p.end_ns / 1e9) for p in periods]
    # The drive stops at 0-60 s, 305-335 s, 518-538 s and 590-600 s (van_segments).
    expected = [(0.0, 60.0), (305.0, 335.0), (518.0, 538.0), (590.0, 600.0)]
    assert len(found) == len(expected), found
    for (s0, e0), (s, e) in zip(expected, found, strict=True):
        assert s0 - 0.1 <= s <= s0 + 2.0 and e0 - 2.0 <= e <= e0 + 0.1, (s, e)
    imu_only = al.static_periods(out.gps_ns_end, out.omega_ib_b, out.f_b, config)
    assert len(imu_only) > len(found)
    for s, e in found:  # every stop is inside an IMU-only period
        assert any(p.start_ns / 1e9 <= s + 1.0 and p.end_ns / 1e9 >= e - 1.0 for p in imu_only)
    with pytest.raises(NavError, match=r"no static period of at least 10\.0 s"):
        al.level_static(out.gps_ns_end[3900:5000], out.omega_ib_b[3900:5000], out.f_b[3900:5000],
                        config, speed[3900:5000])


def test_gps_speed_vetoes_static() -> None:
    n = 64 * 30
    ns = np.arange(n, dtype=np.int64) * 15_625_000
    w, f = np.zeros((n, 3)), np.tile([0.0, 0.0, 9.81], (n, 1))
    assert len(al.static_periods(ns, w, f)) == 1  # a smooth straight road looks static to an IMU
    speed = np.full(n, 15.0)
    assert al.static_periods(ns, w, f, gps_speed_mps=speed) == []
    assert len(al.static_periods(ns, w, f, gps_speed_mps=np.full(n, np.nan))) == 1


def test_heading_from_gps_velocity_eq_3_6() -> None:
    fix = al.heading_from_velocity(5.0, 5.0)
    assert fix.heading_rad == pytest.approx(math.radians(45.0))
    assert fix.sigma_rad == pytest.approx(0.1 / math.hypot(5, 5))
    assert al.heading_from_velocity(-3.0, 0.0).heading_rad == pytest.approx(math.radians(270.0))
    assert al.heading_from_velocity(0.0, -3.0).heading_rad == pytest.approx(math.pi)
    # eq. 3.6 yaw = -atan(V_E / V_N) for northward motion
    assert float(att.yaw_from_heading(al.heading_from_velocity(2.0, 4.0).heading_rad)) == pytest.approx(
        -math.atan(2.0 / 4.0))
    with pytest.raises(NavError, match=r"speed 1\.414 m/s below heading_min_speed_mps 2\.0 m/s"):
        al.heading_from_velocity(1.0, 1.0)


def test_level_refuses_nonsense() -> None:
    with pytest.raises(NavError, match="far from gravity"):
        al.level(np.array([0.1, 0.0, 0.2]))
    with pytest.raises(NavError, match="3 finite accelerometer means"):
        al.level(np.array([np.nan, 0.0, 9.8]))


@pytest.mark.parametrize("start_s", [0.0, 20.0, 50.0, 55.0, 100.0, 300.0])
def test_start_levelling_is_causal_live_decides_what_post_mission_decides(start_s: float) -> None:
    """The one initialization rule (live ekf and post-mission): fed the rows after a start one at a
    time, as the live filter gets them, the first decision it returns is the one made on all of
    them, and it comes at the end of the static period (or at once when moving), not later."""
    model = imu_sim.load_motionpak_model()
    out = _chain_output(tr.van_trajectory(10.0), model)
    config = ekf.load_alignment()
    i0 = int(start_s * 64)
    max_rows, one_s = 60 * 64, 64
    seg = slice(i0, i0 + max_rows)
    t, w, f = out.gps_ns_end[seg], out.omega_ib_b[seg], out.f_b[seg]
    full = al.start_levelling(t, w, f, config, max_rows, one_s, False, True)
    assert full is not None
    decided_at = None
    for n in [*range(1, len(t), 16), len(t)]:
        lev = al.start_levelling(t[:n], w[:n], f[:n], config, max_rows, one_s, False, False)
        if lev is not None:
            decided_at = n
            assert lev == full, (n, lev, full)
            break
    assert decided_at is not None
    if full.static:
        assert full.period is not None and full.period.first == 0
        # decided one detector window after the period's end, or at levelling_max_s
        assert decided_at <= min(full.period.stop + 2 * one_s, max_rows)
    else:  # moving at once, or a short quiet spell (< static_min_duration_s) that ended
        assert decided_at <= round(config.static_min_duration_s) * one_s + 2 * one_s + 16
    # the van: static 0-60 s (levelled over the whole 60 s), moving at 100 s
    if start_s == 0.0:
        assert full.static and full.rows == max_rows
    if start_s == 100.0:
        assert not full.static and full.rows == one_s
    # the GPS speed says moving: one second, decided after one second
    moving = al.start_levelling(t[:one_s], w[:one_s], f[:one_s], config, max_rows, one_s, True, False)
    assert moving == al.StartLevelling(False, None, one_s)
    assert al.start_levelling(t[:10], w[:10], f[:10], config, max_rows, one_s, True, False) is None
