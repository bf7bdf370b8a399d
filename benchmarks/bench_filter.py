"""Integration filter on the simulated van tests #1 and #2 (benchmarks/scenarios.yaml) beside the thesis.

For each scenario: the IMU (simulated MotionPak volts, 640 Hz, compensated with the shipped
calibration), the GPS of a remote and a master receiver from the real broadcast file of
2010-07-01 (../shared/data/format_sample/nav.rnx), and 0.2 deg dual-antenna headings are simulated
along the same trajectory; then :func:`insgps_ros.nav.filter.process.process` runs as
``insgps process`` does. The processing uses the scenario's GPS error budget for the DD sigmas (a
user sets them in gnss.yaml for their receivers) and config/ekf.yaml as shipped.

Figures per scenario and heading option: the thesis tables (mean/RMS of E/N/U velocity,
latitude/longitude/height, roll/pitch/heading) for the smoothed solution and for the forward
filter after its heading alignment, the NEES share inside the 95 % band, the counters; DGPS alone
for reference; the roll/pitch floor set by the unestimated accelerometer bias (true horizontal
residual bias / g); and moving-base alignment from initial heading errors of 30, 90, 180 deg with
the yaw GSF and with the EKF alone.

Run: ``.venv/bin/python benchmarks/run.py filter`` (about 10 minutes on the 2-core machine).
``FILTER_BENCH_MINUTES`` shortens the runs for a quick look.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from insgps_ros.io.rinex import read_nav_file
from insgps_ros.nav import scenarios as sc
from insgps_ros.nav.filter import evaluation as ev
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.filter.engine import ImuRows
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.pipeline import dgps_solutions
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.params import imu_sampler, imu_sim, mechanization
from insgps_ros.params.ekf import load_ekf_settings
from insgps_ros.params.gnss import GnssSettings, load_gnss_settings
from insgps_ros.params.gnss_sim import load_simulation_config
from insgps_ros.params.scenarios import load_scenario

SCENARIOS = Path(__file__).resolve().parent / "scenarios.yaml"
NAV = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "format_sample" / "nav.rnx"
MINUTES = float(os.environ.get("FILTER_BENCH_MINUTES", "0") or 0) or None


class Data:
    """One simulated scenario (a plain class: benchmarks/run.py loads this file without a module)."""

    def __init__(
        self,
        cfg: sc.ScenarioConfig,
        traj: Any,
        rows: ImuRows,
        imu: sc.ImuScenario,
        gnss: sc.GnssScenario,
        headings: list[pr.HeadingObservation],
        reference: ev.Reference,
        settings: GnssSettings,
        inputs: pr.GnssInputs,
        seconds: dict[str, float],
    ) -> None:
        self.cfg, self.traj, self.rows, self.imu, self.gnss = cfg, traj, rows, imu, gnss
        self.headings, self.reference, self.settings, self.inputs, self.seconds = (
            headings,
            reference,
            settings,
            inputs,
            seconds,
        )


def scenario_settings(cfg: sc.ScenarioConfig) -> GnssSettings:
    """config/gnss.yaml with the DD sigmas of the scenario's error budget (per receiver)."""
    s = load_gnss_settings()
    dd = dataclasses.replace(
        s.dd,
        pseudorange_sigma_floor_m=cfg.code_sigma_floor_m,
        pseudorange_sigma_elevation_m=math.hypot(cfg.code_sigma_elevation_m, cfg.code_multipath_sigma_m),
        range_rate_sigma_floor_mps=cfg.doppler_sigma_floor_mps,
        range_rate_sigma_elevation_mps=cfg.doppler_sigma_elevation_mps,
    )
    solver = dataclasses.replace(
        s.solver,
        range_rate_sigma_floor_mps=cfg.doppler_sigma_floor_mps,
        range_rate_sigma_elevation_mps=cfg.doppler_sigma_elevation_mps,
    )
    return dataclasses.replace(s, dd=dd, solver=solver)


def make(name: str, minutes: float | None = MINUTES) -> Data:
    cfg = load_scenario(name, SCENARIOS, overrides={"minutes": minutes} if minutes else None)
    settings = scenario_settings(cfg)
    nav = read_nav_file(NAV)
    store = EphemerisStore(settings.ephemeris, nav.ephemerides)
    assert nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None
    iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
    traj = sc.trajectory(cfg)
    t0 = time.perf_counter()
    comp = mechanization.load_mechanization()
    channels, daq = imu_sampler.load_channels()
    imu = sc.simulate_imu(
        cfg,
        traj,
        imu_sim.load_motionpak_model(),
        channels,
        daq,
        comp.compensation,
        comp.design,
        comp.tolerance_ns,
    )
    t1 = time.perf_counter()
    gnss = sc.simulate_gnss(cfg, traj, store, iono, load_simulation_config())
    t2 = time.perf_counter()
    heads = [
        pr.HeadingObservation(h.gps_ns, h.heading_rad, h.sigma_rad) for h in sc.simulate_heading(cfg, traj)
    ]
    grid = np.arange(cfg.start_gps_ns, traj.start_gps_ns + round(traj.duration_s * NS_PER_S) + 1, 15_625_000)
    ts = traj.sample_gps(grid)
    ref = ev.Reference(
        ts.gps_ns, ts.lat_rad, ts.lon_rad, ts.height_m, ts.vel_l, ts.roll_rad, ts.pitch_rad, ts.heading_rad
    )
    ud = meas.UndifferencedSettings(
        settings.solver.signal,
        settings.solver.elevation_mask_rad,
        settings.solver.atmosphere,
        settings.solver.tropo_mapping,
        iono,
    )
    inputs = pr.GnssInputs(
        store, settings.solver, settings.dd, ud, gnss.remote, gnss.master, gnss.master_pos_e
    )
    rows = ImuRows(imu.rows_gps_ns_end, imu.omega_ib_b, imu.f_b, imu.dt_ns)
    return Data(
        cfg,
        traj,
        rows,
        imu,
        gnss,
        heads,
        ref,
        settings,
        inputs,
        {"simulate_imu_s": t1 - t0, "simulate_gnss_s": t2 - t1},
    )


def options(data: Data, **kw: Any) -> pr.ProcessOptions:
    ekf = load_ekf_settings()
    fcfg = dataclasses.replace(ekf.filter, lever_arm_b_m=data.cfg.lever_arm_b_m)
    base: dict[str, Any] = {
        "levelling_max_s": ekf.levelling_max_s,
        "moving_tilt_sigma_rad": ekf.moving_tilt_sigma_rad,
        "use_gsf": ekf.gsf_enabled,
    }
    return pr.ProcessOptions(filter=fcfg, **{**base, **kw})


def _round(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _round(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_round(x) for x in v]
    if isinstance(v, float):
        return round(v, 4)
    return v


def table_figures(sol: Any, ref: ev.Reference, start_ns: int) -> dict[str, Any]:
    err = ev.errors(sol, ref, start_ns=start_ns)
    tab = ev.table(err)
    c = ev.nees(sol, err)
    return _round(
        {
            "rows": tab.n,
            "vel_mean_enu_mps": tab.vel_mean.tolist(),
            "vel_rms_enu_mps": tab.vel_rms.tolist(),
            "pos_mean_lat_lon_h_m": tab.pos_mean.tolist(),
            "pos_rms_lat_lon_h_m": tab.pos_rms.tolist(),
            "att_mean_roll_pitch_heading_deg": tab.att_mean.tolist(),
            "att_rms_roll_pitch_heading_deg": tab.att_rms.tolist(),
            "nees_share_in_95pct_band": c.share_in_band,
            "nees_mean": c.mean_nees,
            "nees_share_by_block": c.share_in_band_by_block,
        }
    )


def dgps_only(data: Data) -> dict[str, Any]:
    sols = list(
        dgps_solutions(
            data.gnss.remote,
            data.gnss.master,
            data.gnss.master_pos_e,
            data.inputs.store,
            data.settings.solver,
            data.settings.dd,
            data.inputs.undifferenced.klobuchar,
        )
    )
    truth = data.gnss.sim.truth
    tags = {t: i for i, t in enumerate(truth.gps_ns)}
    from insgps_ros.nav import earth

    errs = []
    for s in sols:
        i = tags.get(s.gps_ns)
        if i is None or s.mode != "dgps":
            continue
        p = truth.remote_pos_e[i]
        lat, lon, _ = earth.ecef_to_geodetic(p)
        errs.append(earth.dcm_e_l(lat, lon).T @ (s.pos_e - p))
    e = np.array(errs)
    return _round(
        {
            "epochs": len(e),
            "rms_enu_m": np.sqrt((e**2).mean(axis=0)).tolist(),
            "mean_enu_m": e.mean(axis=0).tolist(),
        }
    )


def tilt_floor(data: Data) -> dict[str, Any]:
    """The roll/pitch error an unestimated horizontal accelerometer bias leaves: b_h / g (true residual)."""
    rows = data.rows
    t = (rows.gps_ns_end - rows.dt_ns // 2)[1:]
    ts = data.traj.sample_gps(t)
    df = rows.f_b[1:] - ts.f_b
    dw = rows.omega_ib_b[1:] - ts.omega_ib_b
    minute = 64 * 60
    n = len(df) // minute
    bias = df[: n * minute].reshape(n, minute, 3).mean(axis=1)
    drift = dw[: n * minute].reshape(n, minute, 3).mean(axis=1)
    g = 9.81
    return _round(
        {
            "residual_accel_bias_rms_mg": (np.sqrt((bias**2).mean(axis=0)) / 9.80665e-3).tolist(),
            "residual_gyro_drift_rms_dph": (np.degrees(np.sqrt((drift**2).mean(axis=0))) * 3600).tolist(),
            "roll_floor_deg (b_x/g)": float(np.degrees(np.sqrt((bias[:, 0] ** 2).mean()) / g)),
            "pitch_floor_deg (b_y/g)": float(np.degrees(np.sqrt((bias[:, 1] ** 2).mean()) / g)),
        }
    )


def gyro_z_residual(data: Data) -> dict[str, Any]:
    """What the z gyro's residual (compensated 64 Hz rate minus the trajectory's) holds beyond a
    bias: least-squares scale error, cross-axis coupling and g-sensitivity, none of them in the
    15 states, and the size of that rate-dependent part in 10 s means (the heading's error source
    in turns)."""
    rows = data.rows
    t = (rows.gps_ns_end - rows.dt_ns // 2)[1:]
    ts = data.traj.sample_gps(t)
    dw = rows.omega_ib_b[1:, 2] - ts.omega_ib_b[:, 2]
    w, f = ts.omega_ib_b, ts.f_b
    a = np.c_[np.ones(len(t)), w[:, 2], w[:, 0], w[:, 1], f[:, 0], f[:, 1]]
    coef = np.linalg.lstsq(a[::16], dw[::16], rcond=None)[0]
    part = a[:, 1:] @ coef[1:]
    block = 64 * 10
    n = len(part) // block
    means = part[: n * block].reshape(n, block).mean(axis=1)
    dph = math.degrees(1.0) * 3600.0
    return _round(
        {
            "bias_dph": float(coef[0] * dph),
            "scale_error_percent": float(coef[1] * 100.0),
            "coupling_from_x_y_percent": (coef[2:4] * 100.0).tolist(),
            "g_sensitivity_dph_per_mps2_x_y": (coef[4:6] * dph).tolist(),
            "rate_dependent_10s_means_rms_dph": float(np.sqrt(np.mean(means**2)) * dph),
            "rate_dependent_10s_means_max_dph": float(np.abs(means).max() * dph),
        }
    )


def alignment(data: Data) -> dict[str, Any]:
    """Moving-base alignment from a wrong initial heading (§6.6, fig. 6.10), the van starting to move."""
    start = data.cfg.start_gps_ns + round(data.cfg.static_minutes * 60 * NS_PER_S) - 10 * NS_PER_S
    ts = data.traj.sample_gps(np.array([start]))
    true_heading = float(ts.heading_rad[0])
    out: dict[str, Any] = {}
    for err_deg in (30.0, 90.0, 180.0):
        for gsf in (True, False):
            opt = options(
                data,
                use_gsf=gsf,
                second_pass=False,
                smooth=False,
                start_ns=start,
                initial_heading_rad=(true_heading + math.radians(err_deg)) % (2 * math.pi),
                initial_heading_known=not gsf,
                initial_heading_sigma_rad=math.radians(err_deg),
            )
            res = pr.process(data.rows, opt, data.inputs)
            err = ev.errors(res.forward, data.reference)
            h = err.att[:, 2]
            t = (err.gps_ns - start) / NS_PER_S
            bad = np.flatnonzero(np.abs(h) > 1.0)
            converged = float(t[bad[-1]]) if len(bad) else 0.0
            late = t > t[-1] - 600.0
            out[f"{err_deg:.0f}deg_{'gsf' if gsf else 'ekf_alone'}"] = _round(
                {
                    "time_to_stay_within_1deg_s": converged if len(bad) < len(t) else None,
                    "heading_rms_last_10min_deg": float(np.sqrt((h[late] ** 2).mean())),
                    "max_horizontal_error_m": float(np.hypot(err.pos[:, 0], err.pos[:, 1]).max()),
                    "gsf_resets": res.first.stats.get("gsf: heading reset", 0),
                }
            )
    return out


def run_scenario(name: str) -> dict[str, Any]:
    data = make(name)
    moving_ns = data.cfg.start_gps_ns + round(data.cfg.static_minutes * 60 * NS_PER_S)
    out: dict[str, Any] = {
        "description": data.cfg.description,
        "minutes": data.cfg.minutes,
        **_round(data.seconds),
        "remote_satellites_min_median_max": _round(
            np.percentile([len(e.observations) for e in data.gnss.remote], [0, 50, 100]).tolist()
        ),
        "injected_nlos_epochs": sum(1 for x in data.gnss.injected if x[3] == "nlos"),
        "injected_blunders": sum(1 for x in data.gnss.injected if x[3] == "blunder"),
        "dgps_only": dgps_only(data),
        "tilt_floor": tilt_floor(data),
        "gyro_z_residual": gyro_z_residual(data),
    }
    for with_heading in (False, True):
        t0 = time.perf_counter()
        res = pr.process(
            data.rows, options(data), data.inputs, headings=data.headings if with_heading else ()
        )
        wall = time.perf_counter() - t0
        key = "with_heading" if with_heading else "dd_only"
        aligned = res.first.aligned_ns if res.first.aligned_ns is not None else moving_ns
        c = res.final.engine.counters
        out[key] = {
            "process_s": round(wall, 2),
            "smoothed_after_static": table_figures(res.smoothed, data.reference, moving_ns),
            "forward_after_alignment": table_figures(res.forward, data.reference, max(aligned, moving_ns)),
            "heading_aligned_after_motion_s": round((aligned - moving_ns) / NS_PER_S, 1),
            "updates": c.updates,
            "rejected_rows": c.rejected_rows,
            "rejected_satellites": c.rejected_sources,
            "events": dict(res.final.stats),
        }
    return out


def run() -> dict[str, Any]:
    figures: dict[str, Any] = {"thesis": ev.THESIS}
    for name in ("van1", "van2"):
        figures[name] = run_scenario(name)
    figures["alignment_van1"] = alignment(make("van1", minutes=MINUTES or 30.0))
    return figures
