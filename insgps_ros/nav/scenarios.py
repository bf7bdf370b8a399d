"""Simulated van tests for the integration filter: trajectory, IMU, GPS and dual-antenna heading.

Everything is simulated from one segment trajectory (:mod:`insgps_ros.nav.trajectory`, the INS
oracle), so the truth of every quantity is known: the IMU point's trajectory, the antenna's
(lever arm, eqs. 5.16, 5.17), the sensor errors. Scenario parameters live in benchmarks/scenarios.yaml
(:class:`ScenarioConfig`); the GPS error budget is documented there.

- IMU: the MotionPak model (:mod:`insgps_ros.nav.imu.motionpak`) along the IMU point, 640 Hz.
- GPS: :func:`insgps_ros.nav.gnss.simulate.simulate` for the antenna and a static master, real
  broadcast ephemerides (or :func:`synthetic_constellation` for tests that must not need real data),
  with the scenario's tracking mask, building mask and outages; then reflected-signal (NLOS) bursts
  (a positive delay on one low satellite's pseudorange for a few seconds, Doppler unaffected) and
  single blunders (one satellite's pseudorange at one epoch).
- Heading: the body forward axis' heading plus white noise, at the GPS epochs' nominal times.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.attitude import quat_to_dcm
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.simulate import SimulationConfig, SimulationResult, simulate
from insgps_ros.nav.gnss.types import GpsEphemeris, ObservationEpoch
from insgps_ros.nav.gpstime import NS_PER_S, from_week_tow, to_week_tow
from insgps_ros.nav.imu.compensation import (
    ChannelCalibration,
    ImuCompensator,
    LowpassDesign,
    SensorCompensation,
)
from insgps_ros.nav.imu.motionpak import DaqConfig, MotionPakModel, MotionPakSimulator
from insgps_ros.nav.imu.motionpak import simulate as simulate_motionpak

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class ScenarioConfig:
    """One simulated test (benchmarks/scenarios.yaml; SI units and radians here)."""

    name: str
    description: str
    minutes: float
    static_minutes: float
    start_gps_ns: int
    lat_rad: float
    lon_rad: float
    height_m: float
    heading_rad: float
    master_offset_enu_m: FloatArray
    lever_arm_b_m: FloatArray
    elevation_mask_rad: float
    code_sigma_floor_m: float
    code_sigma_elevation_m: float
    code_multipath_sigma_m: float
    multipath_correlation_s: float
    doppler_sigma_floor_mps: float
    doppler_sigma_elevation_mps: float
    building_mask: tuple[tuple[float, float, float], ...]
    outages_s: tuple[tuple[float, float], ...]
    nlos_rate_per_s: float
    nlos_delay_m: tuple[float, float]
    nlos_duration_s: tuple[float, float]
    blunders: tuple[tuple[float, float], ...]
    heading_sigma_rad: float
    imu_seed: int
    gnss_seed: int
    power_on_before_start_s: float
    segments: tuple[tr.Segment, ...] = field(default=())


def van_segments(minutes: float, static_minutes: float) -> list[tr.Segment]:
    """A static start, then the van cycle of :func:`insgps_ros.nav.trajectory.van_segments`."""
    drive = minutes - static_minutes
    if drive <= 0:
        raise NavError(f"scenario: {minutes} min with {static_minutes} min static leaves no drive")
    return [tr.stop(static_minutes * 60.0), *tr.van_segments(drive)]


def trajectory(cfg: ScenarioConfig) -> tr.Trajectory:
    segs = list(cfg.segments) if cfg.segments else van_segments(cfg.minutes, cfg.static_minutes)
    return tr.Trajectory(
        segs,
        math.degrees(cfg.lat_rad),
        math.degrees(cfg.lon_rad),
        cfg.height_m,
        math.degrees(cfg.heading_rad),
        start_gps_ns=cfg.start_gps_ns,
    )


def master_position(cfg: ScenarioConfig) -> FloatArray:
    c_e_l = earth.dcm_e_l(cfg.lat_rad, cfg.lon_rad)
    base = earth.geodetic_to_ecef(cfg.lat_rad, cfg.lon_rad, cfg.height_m)
    return np.asarray(base + c_e_l @ cfg.master_offset_enu_m, dtype=np.float64)


def antenna_function(
    traj: tr.Trajectory, lever_arm_b: FloatArray
) -> Callable[[int], tuple[FloatArray, FloatArray]]:
    """gps_ns -> (antenna pos_e, vel_e): eqs. 5.16, 5.17 on the truth (cached per time)."""
    arm = np.asarray(lever_arm_b, dtype=np.float64)
    t_end = traj.start_gps_ns + round(traj.duration_s * NS_PER_S)

    @lru_cache(maxsize=64)
    def at(gps_ns: int) -> tuple[FloatArray, FloatArray]:
        t = min(max(int(gps_ns), traj.start_gps_ns), t_end)
        s = traj.sample_gps(np.array([t]))
        c = quat_to_dcm(s.q_e_b[0])
        omega_eb = s.omega_ib_b[0] - c.T @ earth.OMEGA_IE_E
        return s.pos_e[0] + c @ arm, s.vel_e[0] + c @ np.cross(omega_eb, arm)

    return at


def gnss_simulation_config(base: SimulationConfig, cfg: ScenarioConfig) -> SimulationConfig:
    return replace(
        base,
        seed=cfg.gnss_seed,
        elevation_mask_rad=cfg.elevation_mask_rad,
        code_sigma_floor_m=cfg.code_sigma_floor_m,
        code_sigma_elevation_m=cfg.code_sigma_elevation_m,
        code_multipath_sigma_m=cfg.code_multipath_sigma_m,
        multipath_correlation_s=cfg.multipath_correlation_s,
        doppler_sigma_floor_mps=cfg.doppler_sigma_floor_mps,
        doppler_sigma_elevation_mps=cfg.doppler_sigma_elevation_mps,
        building_mask=cfg.building_mask,
        remote_outages_s=cfg.outages_s,
    )


@dataclass
class GnssScenario:
    remote: list[ObservationEpoch]
    master: list[ObservationEpoch]
    master_pos_e: FloatArray
    sim: SimulationResult
    injected: list[tuple[int, int, float, str]]  # (tag ns, prn, metres, kind)


def simulate_gnss(
    cfg: ScenarioConfig,
    traj: tr.Trajectory,
    store: EphemerisStore,
    iono: KlobucharCoefficients,
    base: SimulationConfig,
) -> GnssScenario:
    sim_cfg = gnss_simulation_config(base, cfg)
    n = math.floor(traj.duration_s / sim_cfg.interval_s) + 1
    master = master_position(cfg)
    res = simulate(
        store, iono, sim_cfg, cfg.start_gps_ns, n, antenna_function(traj, cfg.lever_arm_b_m), master
    )
    injected = inject_faults(res.remote, cfg, np.random.default_rng(cfg.gnss_seed + 1000))
    return GnssScenario(res.remote, res.master, master, res, injected)


def inject_faults(
    remote: Sequence[ObservationEpoch], cfg: ScenarioConfig, rng: np.random.Generator
) -> list[tuple[int, int, float, str]]:
    """Reflected-signal bursts and blunders on the remote pseudoranges (in place); what was done."""
    out: list[tuple[int, int, float, str]] = []
    if not remote:
        return out
    t0 = remote[0].gps_ns
    burst: dict[int, tuple[int, float]] = {}  # prn -> (until ns, delay m)
    dt_s = (remote[1].gps_ns - t0) / NS_PER_S if len(remote) > 1 else 1.0
    for ep in remote:
        obs = {o.prn: o for o in ep.observations if math.isfinite(o.pseudorange_m)}
        if cfg.nlos_rate_per_s > 0 and obs and rng.random() < cfg.nlos_rate_per_s * dt_s:
            # a low satellite is the one a building reflects
            prn = min(obs, key=lambda p: obs[p].cn0_dbhz if math.isfinite(obs[p].cn0_dbhz) else 0.0)
            dur = rng.uniform(*cfg.nlos_duration_s)
            burst[prn] = (ep.gps_ns + round(dur * NS_PER_S), float(rng.uniform(*cfg.nlos_delay_m)))
        for prn, (until, delay) in list(burst.items()):
            if ep.gps_ns > until:
                del burst[prn]
                continue
            if prn in obs:
                obs[prn].pseudorange_m += delay
                out.append((ep.gps_ns, prn, delay, "nlos"))
        for t_s, size in cfg.blunders:
            if abs((ep.gps_ns - t0) / NS_PER_S - t_s) < 0.5 * dt_s and obs:
                prn = sorted(obs)[len(obs) // 2]
                obs[prn].pseudorange_m += size
                out.append((ep.gps_ns, prn, size, "blunder"))
    return out


@dataclass(frozen=True)
class HeadingSample:
    gps_ns: int
    heading_rad: float
    sigma_rad: float


def simulate_heading(
    cfg: ScenarioConfig, traj: tr.Trajectory, interval_s: float = 1.0
) -> list[HeadingSample]:
    rng = np.random.default_rng(cfg.gnss_seed + 2000)
    t = traj.sample_times_ns(1.0 / interval_s)
    s = traj.sample_gps(t)
    noise = rng.normal(0.0, cfg.heading_sigma_rad, len(t))
    h = np.mod(s.heading_rad + noise, 2 * math.pi)
    return [HeadingSample(int(a), float(b), cfg.heading_sigma_rad) for a, b in zip(t, h, strict=True)]


def synthetic_constellation(gps_ns: int, n_planes: int = 6, per_plane: int = 4) -> list[GpsEphemeris]:
    """Circular GPS-like orbits (55 deg, 26 560 km) with toe at ``gps_ns``: ephemerides for tests
    that must not depend on a real navigation file. Clocks zero; all healthy."""
    week, tow = to_week_tow(gps_ns)
    sqrt_a = math.sqrt(26_560_000.0)
    out = []
    prn = 1
    for p in range(n_planes):
        for k in range(per_plane):
            out.append(
                GpsEphemeris(
                    prn=prn,
                    week=week,
                    toe_s=float(round(tow)),
                    toc_s=float(round(tow)),
                    sqrt_a_sqrtm=sqrt_a,
                    eccentricity=0.001,
                    i0_rad=math.radians(55.0),
                    omega0_rad=math.radians(60.0 * p - 120.0),
                    omega_rad=0.0,
                    m0_rad=math.radians(90.0 * k + 15.0 * p),
                    delta_n_radps=0.0,
                    idot_radps=0.0,
                    omega_dot_radps=-8.0e-9,
                    cuc_rad=0.0,
                    cus_rad=0.0,
                    crc_m=0.0,
                    crs_m=0.0,
                    cic_rad=0.0,
                    cis_rad=0.0,
                    af0_s=0.0,
                    af1_sps=0.0,
                    af2_sps2=0.0,
                    tgd_s=0.0,
                    iode=prn,
                    iodc=prn,
                    fit_interval_h=6.0,
                )
            )
            prn += 1
    return out


def start_ns(week: int, tow_s: float) -> int:
    return from_week_tow(week, tow_s)


@dataclass
class ImuScenario:
    """The simulated IMU: the sensor's 640 Hz output blocks (volts) and its compensated 64 Hz rows."""

    rows_gps_ns_end: IntArray
    omega_ib_b: FloatArray
    f_b: FloatArray
    dt_ns: int
    samples: int
    simulator: MotionPakSimulator


def simulate_imu(
    cfg: ScenarioConfig,
    traj: tr.Trajectory,
    model: MotionPakModel,
    channels: ChannelCalibration,
    daq: DaqConfig | None,
    compensation: SensorCompensation,
    design: LowpassDesign,
    tolerance_ns: int,
    sink: Callable[[IntArray, FloatArray], None] | None = None,
) -> ImuScenario:
    """MotionPak volts along the IMU point, compensated as the mechanization would (64 Hz rows).

    ``sink(gps_ns, volts)`` receives the raw blocks (e.g. to write the IMU CSV a user would have).
    """
    sim = MotionPakSimulator(
        replace(model, seed=cfg.imu_seed),
        channels,
        daq,
        cfg.start_gps_ns - round(cfg.power_on_before_start_s * NS_PER_S),
    )
    chain = ImuCompensator(design, compensation, channels, tolerance_ns)
    ends, omega, f = [], [], []
    n = 0
    for ns, volts in simulate_motionpak(traj, sim):
        if sink is not None:
            sink(ns, volts)
        out = chain.process(int(ns[0]), volts)
        ends.append(out.gps_ns_end)
        omega.append(out.omega_ib_b)
        f.append(out.f_b)
        n += len(ns)
    return ImuScenario(
        np.concatenate(ends), np.concatenate(omega), np.concatenate(f), design.output_period_ns, n, sim
    )
