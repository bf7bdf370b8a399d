"""Inertial core figures: speed of the chain, free-inertial error growth, filter attenuation.

``python benchmarks/run.py ins`` (or ``make bench BENCH=ins``) prints and saves
benchmarks/results/ins.json:

- one hour of raw 640 Hz MotionPak volts (van drive, shipped sensor model, DAQ quantization)
  through compensation (Butterworth + 10:1 average + calibration) and e-frame mechanization on
  one core: seconds and ratio to real time (target < 10 s, >= 360x). Simulating the data is not
  timed.
- the numpy reference step vs the compiled loop, microseconds per 64 Hz step.
- MotionPak errors, no aiding, exact initial state, 2 minutes static after 10 min of warm-up,
  compensated with config/compensation.yaml: position / velocity / attitude errors at 30, 60 and
  120 s (RMS over seeds, and the worst seed): the character of thesis figs. 3.4-3.6.
- attenuation of the fork lines at the 64 Hz output (designed and measured with a tone through
  the streaming chain), passband droop, group delay.
- ideal sensors, 10 min van, full chain: maximum errors; coning/sculling on vs off.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")       # one core: no threaded BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time

import numpy as np
from scipy import signal

from insgps_ros.nav import attitude as att
from insgps_ros.nav import earth
from insgps_ros.nav import strapdown as sd
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.imu import compensation as cp
from insgps_ros.nav.imu import motionpak as mp
from insgps_ros.params import imu_sampler, imu_sim, mechanization

NS = 10**9
START = 2300 * 604_800 * NS + 345_600 * NS


def _initial(traj: tr.Trajectory, t_s: float = 0.0) -> sd.StrapdownState:
    s = traj.sample(np.array([t_s]))
    return sd.StrapdownState(int(s.gps_ns[0]), s.pos_e[0], s.vel_e[0], s.q_e_b[0])


def _run_chain(traj: tr.Trajectory, sim: mp.MotionPakSimulator, comp: mechanization.MechanizationConfig,
               channels: cp.ChannelCalibration, start_s: float, end_s: float,
               config: sd.StrapdownConfig | None = None) -> sd.StateHistory:
    """Simulate from start_s - 2 s (filter lead-in), navigate from start_s to end_s."""
    chain = cp.ImuCompensator(comp.design, comp.compensation, channels)
    mech = sd.Mechanizer(_initial(traj, start_s), config or sd.StrapdownConfig())
    parts = []
    for ns, volts in mp.simulate(traj, sim, max(0.0, start_s - 2.0), end_s):
        out = chain.process(int(ns[0]), volts)
        parts.append(mech.process(out.gps_ns_end, out.omega_ib_b, out.f_b, out.dt_ns))
    return sd.concat_histories(parts)


def _errors_l(traj: tr.Trajectory, hist: sd.StateHistory, at_s: list[float]) -> dict[str, list[float]]:
    """ENU position/velocity errors and roll/pitch/heading errors at the given times after start."""
    t0 = hist.gps_ns[0]
    out: dict[str, list[float]] = {}
    for t in at_s:
        i = int(np.argmin(np.abs(hist.gps_ns - t0 - t * NS)))
        truth = traj.sample_gps(hist.gps_ns[i:i + 1])
        c_l_e = earth.dcm_e_l(truth.lat_rad[0], truth.lon_rad[0]).T
        dp = c_l_e @ (hist.pos_e[i] - truth.pos_e[0])
        dv = c_l_e @ (hist.vel_e[i] - truth.vel_e[0])
        geo = sd.to_geodetic(hist.pos_e[i], hist.vel_e[i], hist.q_e_b[i])
        da = [float(att.wrap_pi(geo.roll_rad - truth.roll_rad[0])),
              float(att.wrap_pi(geo.pitch_rad - truth.pitch_rad[0])),
              float(att.wrap_pi(geo.heading_rad - truth.heading_rad[0]))]
        out[f"{t:g}s"] = [*dp.tolist(), *dv.tolist(), *np.degrees(da).tolist()]
    return out


def bench_hour() -> dict[str, float]:
    model = imu_sim.load_motionpak_model()
    channels, daq = imu_sampler.load_channels()
    comp = mechanization.load_mechanization()
    traj = tr.van_trajectory(60.0, start_gps_ns=START)
    sim = mp.MotionPakSimulator(model, channels, daq, power_on_gps_ns=START)
    t_sim = time.perf_counter()
    blocks = list(mp.simulate(traj, sim, 0.0, 3600.0, block_samples=64_000))
    t_sim = time.perf_counter() - t_sim
    n_raw = sum(len(b[0]) for b in blocks)
    # Warm the compiled loop (a cached compile still costs a load) outside the timing.
    sd.integrate(_initial(traj), np.zeros((2, 3)), np.tile([0, 0, 9.8], (2, 1)), 15_625_000)
    chain = cp.ImuCompensator(comp.design, comp.compensation, channels)
    mech = sd.Mechanizer(_initial(traj))
    t0 = time.perf_counter()
    t_comp = 0.0
    steps = 0
    for ns, volts in blocks:
        a = time.perf_counter()
        out = chain.process(int(ns[0]), volts)
        t_comp += time.perf_counter() - a
        steps += len(mech.process(out.gps_ns_end, out.omega_ib_b, out.f_b, out.dt_ns))
    total = time.perf_counter() - t0
    final = traj.sample_gps(np.array([mech.state.gps_ns]))
    return {
        "hour_raw_samples": n_raw, "hour_64hz_steps": steps,
        "hour_seconds_total": round(total, 3), "hour_seconds_compensation": round(t_comp, 3),
        "hour_seconds_mechanization": round(total - t_comp, 3),
        "hour_ratio_to_real_time": round(3600.0 / total, 1),
        "hour_simulation_seconds_untimed": round(t_sim, 1),
        "hour_free_inertial_final_position_error_km": round(
            float(np.linalg.norm(mech.state.pos_e - final.pos_e[0])) / 1000.0, 1),
    }


def bench_step_speed() -> dict[str, float]:
    traj = tr.static_trajectory(10.0)
    s = traj.sample(np.array([0.0]))
    n = 2000
    w = np.repeat(s.omega_ib_b, n, axis=0)
    f = np.repeat(s.f_b, n, axis=0)
    st = _initial(traj)
    a = time.perf_counter()
    sd.integrate_reference(st, w, f, 15_625_000)
    ref = (time.perf_counter() - a) / n
    sd.integrate(st, w[:2], f[:2], 15_625_000)
    m = 200_000
    w2, f2 = np.repeat(s.omega_ib_b, m, axis=0), np.repeat(s.f_b, m, axis=0)
    a = time.perf_counter()
    sd.integrate(st, w2, f2, 15_625_000)
    fast = (time.perf_counter() - a) / m
    return {"step_reference_us": round(ref * 1e6, 1), "step_compiled_us": round(fast * 1e6, 3),
            "step_speedup": round(ref / fast, 0)}


def bench_free_inertial(seeds: int = 5) -> dict[str, object]:
    channels, daq = imu_sampler.load_channels()
    comp = mechanization.load_mechanization()
    warm_s, span_s = 600.0, 120.0
    at = [30.0, 60.0, 120.0]
    names = ["pos_e_m", "pos_n_m", "pos_u_m", "vel_e_mps", "vel_n_mps", "vel_u_mps", "roll_deg", "pitch_deg",
             "heading_deg"]
    table = np.zeros((seeds, len(at), 9))
    for k in range(seeds):
        model = imu_sim.load_motionpak_model(overrides={"seed": 100 + k})
        traj = tr.static_trajectory(warm_s + span_s + 1.0, start_gps_ns=START)
        sim = mp.MotionPakSimulator(model, channels, daq, power_on_gps_ns=START)
        hist = _run_chain(traj, sim, comp, channels, warm_s, warm_s + span_s)
        err = _errors_l(traj, hist, at)
        table[k] = np.array([err[f"{t:g}s"] for t in at])
    rms = np.sqrt((table**2).mean(axis=0))
    worst = np.abs(table).max(axis=0)
    out: dict[str, object] = {"free_inertial_static_seeds": seeds,
                              "free_inertial_static_after_warmup_s": warm_s}
    for j, t in enumerate(at):
        out[f"free_inertial_static_rms_{t:g}s"] = {n: round(float(v), 4) for n, v in zip(names, rms[j],
                                                                                          strict=True)}
        out[f"free_inertial_static_worst_{t:g}s"] = {n: round(float(v), 4) for n, v in zip(names, worst[j],
                                                                                            strict=True)}
    # One van run for comparison (same sensor, dynamics on).
    model = imu_sim.load_motionpak_model()
    traj = tr.van_trajectory(20.0, start_gps_ns=START)
    sim = mp.MotionPakSimulator(model, channels, daq, power_on_gps_ns=START)
    hist = _run_chain(traj, sim, comp, channels, 660.0, 780.0)
    err = _errors_l(traj, hist, at)
    out["free_inertial_van_120s"] = {n: round(float(v), 4) for n, v in zip(names, err["120s"], strict=True)}
    return out


def bench_filter() -> dict[str, float]:
    design = mechanization.load_mechanization().design
    out: dict[str, float] = {
        "lowpass_cutoff_hz": design.cutoff_hz, "lowpass_order": design.order,
        "group_delay_dc_ms": round(design.delay_ns / 1e6, 4),
        "butterworth_droop_5hz_db": round(float(-20 * np.log10(np.abs(
            signal.sosfreqz(design.sos, worN=[5.0], fs=design.sample_rate_hz)[1][0]))), 5),
        "butterworth_group_delay_5hz_extra_ms": round(float(signal.group_delay(
            signal.sos2tf(design.sos), w=[5.0], fs=design.sample_rate_hz)[1][0]) * 1e3 / design.sample_rate_hz
            - design.delay_ns / 1e6, 3),
        "attenuation_32hz_db": round(cp.attenuation_db(design, 32.0), 2),
    }
    for f in (259.0, 260.0, 261.0, 262.5):
        out[f"attenuation_{f:g}hz_designed_db"] = round(cp.attenuation_db(design, f), 1)
    # Measured: a 0.4 deg/s tone at 259 Hz through the streaming chain, fitted at its 3 Hz alias.
    n = 640 * 20
    t = np.arange(n) / 640.0
    x = np.zeros((n, 7))
    x[:, 0] = np.radians(0.4) * np.sin(2 * np.pi * 259.0 * t)
    res = cp.LowpassAverager(design).process(0, x)
    y, tt = res.values[64:, 0], res.gps_ns_end[64:] / 1e9
    w = 2 * np.pi * 3.0 * tt
    basis = np.column_stack([np.sin(w), np.cos(w), np.ones_like(tt)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    measured = 20 * np.log10(np.radians(0.4) / np.hypot(*coef[:2]))
    out["attenuation_259hz_measured_db"] = round(float(measured), 1)
    return out


def bench_ideal() -> dict[str, float]:
    channels, _ = imu_sampler.load_channels()
    comp = mechanization.MechanizationConfig(cp.LowpassDesign(), cp.SensorCompensation(), 100_000,
                                             sd.StrapdownConfig())
    traj = tr.van_trajectory(10.0, start_gps_ns=START)
    out: dict[str, float] = {}
    hists = {}
    for cs in (True, False):
        sim = mp.MotionPakSimulator(mp.MotionPakModel.ideal(), channels, None, START)
        hist = _run_chain(traj, sim, comp, channels, 0.0, 600.0, sd.StrapdownConfig(cs))
        keep = hist.gps_ns <= START + 600 * NS
        hists[cs] = hist
        truth = traj.sample_gps(hist.gps_ns[keep])
        tag = "on" if cs else "off"
        out[f"ideal_van_10min_max_pos_err_m_coning_{tag}"] = float(
            f"{np.linalg.norm(hist.pos_e[keep] - truth.pos_e, axis=1).max():.3g}")
        out[f"ideal_van_10min_max_vel_err_mps_coning_{tag}"] = float(
            f"{np.linalg.norm(hist.vel_e[keep] - truth.vel_e, axis=1).max():.3g}")
        att_err = att.rotation_angle_between(att.quat_to_dcm(hist.q_e_b[keep]), att.quat_to_dcm(truth.q_e_b))
        out[f"ideal_van_10min_max_att_err_deg_coning_{tag}"] = float(f"{np.degrees(att_err.max()):.3g}")
    out["coning_sculling_effect_max_pos_m"] = float(
        f"{np.linalg.norm(hists[True].pos_e - hists[False].pos_e, axis=1).max():.3g}")
    return out


def run() -> dict[str, object]:
    figures: dict[str, object] = {}
    figures.update(bench_filter())
    figures.update(bench_step_speed())
    figures.update(bench_ideal())
    figures.update(bench_free_inertial())
    figures.update(bench_hour())
    return figures
