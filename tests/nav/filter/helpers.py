"""A short simulated run for the filter tests that needs no real data: synthetic GPS-like orbits,
a van trajectory, 64 Hz rates with MotionPak-grade residual errors, simulated master/remote GPS.

The IMU rows are exact interval means of the true rates plus constant residual biases
(10 deg/h, 1 mg class) and white noise of the MotionPak densities, on the 1/64 s grid (no
low-pass delay: the compensation chain is tested elsewhere).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from insgps_ros.nav import earth
from insgps_ros.nav import scenarios as sc
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.filter import evaluation as ev
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.filter.config import FilterConfig
from insgps_ros.nav.filter.engine import ImuRows
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.simulate import SimulationConfig
from insgps_ros.nav.gpstime import from_week_tow
from insgps_ros.params.gnss import GnssSettings, load_gnss_settings
from insgps_ros.params.gnss_sim import load_simulation_config

START_NS = from_week_tow(2300, 345_600.0)
LEVER_ARM = np.array([0.3, 1.2, 1.4])
GYRO_BIAS_RADPS = np.radians([8.0, -6.0, 9.0]) / 3600.0
ACCEL_BIAS_MPS2 = np.array([0.8, -0.6, 0.9]) * 9.80665e-3


def segments() -> list[tr.Segment]:
    return [
        tr.stop(60.0),
        tr.accelerate(10.0, 12.0),
        tr.cruise(20.0),
        tr.turn(12.0, 90.0),
        tr.cruise(15.0),
        tr.accelerate(8.0, 18.0),
        tr.turn(16.0, -120.0, 4.0),
        tr.cruise(40.0),
        tr.climb(30.0, 3.0, 6.0),
        tr.turn(14.0, 150.0, 4.0),
        tr.cruise(35.0),
        tr.accelerate(10.0, 6.0),
        tr.turn(10.0, -90.0),
        tr.accelerate(10.0, 0.0),
        tr.stop(20.0),
    ]


def scenario(**overrides: object) -> sc.ScenarioConfig:
    base = sc.ScenarioConfig(
        name="test",
        description="filter test drive",
        minutes=5.0,
        static_minutes=1.0,
        start_gps_ns=START_NS,
        lat_rad=math.radians(51.08),
        lon_rad=math.radians(-114.13),
        height_m=1100.0,
        heading_rad=math.radians(45.0),
        master_offset_enu_m=np.array([1500.0, -2000.0, -20.0]),
        lever_arm_b_m=LEVER_ARM,
        elevation_mask_rad=math.radians(10.0),
        code_sigma_floor_m=0.2,
        code_sigma_elevation_m=0.2,
        code_multipath_sigma_m=0.0,
        multipath_correlation_s=30.0,
        doppler_sigma_floor_mps=0.01,
        doppler_sigma_elevation_mps=0.01,
        building_mask=(),
        outages_s=(),
        nlos_rate_per_s=0.0,
        nlos_delay_m=(10.0, 40.0),
        nlos_duration_s=(2.0, 5.0),
        blunders=(),
        heading_sigma_rad=math.radians(0.2),
        imu_seed=11,
        gnss_seed=12,
        power_on_before_start_s=0.0,
        segments=tuple(segments()),
    )
    return dataclasses.replace(base, **overrides)  # type: ignore[arg-type]


@dataclass
class Run:
    cfg: sc.ScenarioConfig
    traj: tr.Trajectory
    rows: ImuRows
    gnss: sc.GnssScenario
    inputs: pr.GnssInputs
    settings: GnssSettings
    reference: ev.Reference
    headings: list[pr.HeadingObservation]


def imu_rows(traj: tr.Trajectory, seed: int) -> ImuRows:
    n = int(traj.duration_s * 64)
    cells = (np.arange(n * 10) + 0.5) / 640.0
    s = traj.sample(cells)
    omega = s.omega_ib_b.reshape(-1, 10, 3).mean(axis=1)
    f = s.f_b.reshape(-1, 10, 3).mean(axis=1)
    rng = np.random.default_rng(seed)
    dt = 1.0 / 64.0
    omega = omega + GYRO_BIAS_RADPS + rng.normal(0, math.radians(0.0075) / math.sqrt(dt), omega.shape)
    f = f + ACCEL_BIAS_MPS2 + rng.normal(0, 60e-6 * 9.80665 / math.sqrt(dt), f.shape)
    ends = traj.start_gps_ns + 15_625_000 * np.arange(1, n + 1, dtype=np.int64)
    return ImuRows(ends, omega, f, 15_625_000)


def sim_config(cfg: sc.ScenarioConfig) -> SimulationConfig:
    base = load_simulation_config()
    quiet = dataclasses.replace(
        base,
        iono_scale=1.0,
        true_atmosphere=load_gnss_settings().solver.atmosphere,
        phase_multipath_sigma_m=0.0,
    )
    return sc.gnss_simulation_config(quiet, cfg)


def make_run(**overrides: object) -> Run:
    cfg = scenario(**overrides)
    traj = sc.trajectory(cfg)
    store_settings = load_gnss_settings()
    ephemerides = sc.synthetic_constellation(START_NS)
    store = EphemerisStore(store_settings.ephemeris, ephemerides)
    iono = KlobucharCoefficients.from_sequence([0.0] * 8)
    gnss = sc.simulate_gnss(cfg, traj, store, iono, sim_config(cfg))
    s = load_gnss_settings()
    # the processing's code and Doppler sigmas are the simulated receivers' (one value each, the
    # scenario's): the DD sigmas and the single-receiver (solver) ones alike
    receiver_sigmas = {
        "pseudorange_sigma_floor_m": cfg.code_sigma_floor_m,
        "pseudorange_sigma_elevation_m": cfg.code_sigma_elevation_m,
        "range_rate_sigma_floor_mps": cfg.doppler_sigma_floor_mps,
        "range_rate_sigma_elevation_mps": cfg.doppler_sigma_elevation_mps,
    }
    dd = dataclasses.replace(s.dd, **receiver_sigmas)  # type: ignore[arg-type]
    solver = dataclasses.replace(s.solver, **receiver_sigmas)  # type: ignore[arg-type]
    settings = dataclasses.replace(s, dd=dd, solver=solver)
    ud = meas.UndifferencedSettings(
        s.solver.signal, s.solver.elevation_mask_rad, s.solver.atmosphere, s.solver.tropo_mapping, iono
    )
    inputs = pr.GnssInputs(
        store, settings.solver, settings.dd, ud, gnss.remote, gnss.master, gnss.master_pos_e
    )
    grid = np.arange(START_NS, START_NS + int(traj.duration_s * 1e9) + 1, 15_625_000)
    ts = traj.sample_gps(grid)
    ref = ev.Reference(
        ts.gps_ns, ts.lat_rad, ts.lon_rad, ts.height_m, ts.vel_l, ts.roll_rad, ts.pitch_rad, ts.heading_rad
    )
    heads = [
        pr.HeadingObservation(h.gps_ns, h.heading_rad, h.sigma_rad) for h in sc.simulate_heading(cfg, traj)
    ]
    return Run(cfg, traj, imu_rows(traj, cfg.imu_seed), gnss, inputs, settings, ref, heads)


def options(**kw: object) -> pr.ProcessOptions:
    cfg = FilterConfig(lever_arm_b_m=LEVER_ARM, dd_pseudorange_sigma_scale=1.0)
    return pr.ProcessOptions(filter=cfg, **kw)  # type: ignore[arg-type]


def horizontal_error(sol: object, ref: ev.Reference) -> np.ndarray:
    err = ev.errors(sol, ref)  # type: ignore[arg-type]
    return np.hypot(err.pos[:, 0], err.pos[:, 1])


def enu(pos_e: np.ndarray) -> np.ndarray:
    lat, lon, _ = earth.ecef_to_geodetic(pos_e)
    return earth.dcm_e_l(lat, lon)
