"""GPS observable simulation for master and remote receivers (issue 4 item 6).

From a trajectory (a function of GPS time giving the remote antenna ``pos_e``, ``vel_e``; ECEF
metres, m/s), a static master position and real broadcast ephemerides, produce the
:class:`ObservationEpoch` streams both receivers would record: L1 C/A pseudorange (m), carrier
phase (cycles) and Doppler (Hz, RINEX sign), with C/N0.

Error model (every magnitude from config/gnss_sim.yaml):

- Receiver clocks: two-state model (bias, drift) driven by white noise of the given spectral
  densities; epochs are tagged on the receiver's own clock at round times, so the true reception
  time is tag - bias; optional millisecond steering (the clock is stepped by 1 ms whenever its
  bias exceeds 0.5 ms, as many receivers do) and a fixed tag offset of the master (tags of the
  two receivers then differ by milliseconds).
- Ionosphere: Klobuchar with the navigation file's coefficients times ``iono_scale`` (group delay
  on code, advance on phase), along each receiver's own line of sight.
- Troposphere: Saastamoinen zenith delays of the *true* atmosphere (its own humidity) mapped with
  Niell; the solvers model it with the configured standard atmosphere, so a model error remains.
- Multipath: first-order Gauss-Markov per receiver and satellite (code and carrier separately),
  sigma scaled by 1 / sin(el), correlation time from config; the Doppler sees the carrier
  multipath rate.
- Noise: white, sigma^2 = a^2 + (b / sin el)^2 for code, carrier and Doppler.
- Visibility: elevation mask for both receivers; for the remote, building masks (azimuth sectors
  with a minimum elevation) and outages (time windows with no satellite at all); a satellite that
  reappears gets a new carrier ambiguity and its loss-of-lock flag set.
- Reflections (urban canyons, remote only): a satellite is received by a reflection alone (NLOS)
  in episodes of a two-state Markov chain whose stationary probability falls from
  ``nlos_probability_horizon`` at the horizon to ``nlos_probability_zenith`` at the zenith (linear
  in cos el: low satellites are the ones buildings hide) and whose episodes last
  ``nlos_mean_duration_s`` on average (exponential). During an episode the code and the carrier
  carry the extra path length, uniform in ``nlos_delay_m`` (tens of metres, always positive: a
  reflection is a longer path), and the C/N0 loses a reflection loss uniform in
  ``nlos_cn0_loss_dbhz`` -- a few dB, so that the C/N0 stays in the range of direct signals and
  cannot simply screen them. The carrier loses lock where an episode starts and ends.
  ``truth.remote_nlos_m`` lists the extra paths of every epoch.

The Doppler is the exact rate of the simulated carrier phase (central difference of the exact
light-time solution), not the first-order model of :mod:`observables`, so the models are tested
against the physics rather than against themselves.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import (
    KlobucharCoefficients,
    StandardAtmosphere,
    day_of_year,
    elevation_sigma,
    klobuchar_delay_m,
    path_from_light_time,
    tropo_delay_m,
)
from insgps_ros.nav.gnss.types import (
    GPS_L1_HZ,
    SPEED_OF_LIGHT_MPS,
    FloatArray,
    GnssSystem,
    ObservationEpoch,
    ReceiverRole,
    SignalObservation,
)
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS, NS_PER_S

Trajectory = Callable[[int], tuple[FloatArray, FloatArray]]
L1_WAVELENGTH_M = SPEED_OF_LIGHT_MPS / GPS_L1_HZ
_RATE_STEP_NS = 10_000_000        # +-10 ms central difference for the phase rate
_MS_STEP_S = 1.0e-3


@dataclass(frozen=True, slots=True)
class ClockConfig:
    initial_bias_s: float
    initial_drift_sps: float
    bias_psd_s2ps: float             # white frequency noise spectral density (s^2/s)
    drift_psd_s2ps3: float           # random-walk frequency noise spectral density (s^2/s^3)
    ms_steering: bool


@dataclass(frozen=True, slots=True)
class SimulationConfig:
    """Magnitudes of the simulated errors (config/gnss_sim.yaml)."""

    seed: int
    interval_s: float
    elevation_mask_rad: float
    remote_clock: ClockConfig
    master_clock: ClockConfig
    master_tag_offset_s: float
    iono_scale: float
    true_atmosphere: StandardAtmosphere
    code_sigma_floor_m: float
    code_sigma_elevation_m: float
    phase_sigma_floor_m: float
    phase_sigma_elevation_m: float
    doppler_sigma_floor_mps: float
    doppler_sigma_elevation_mps: float
    code_multipath_sigma_m: float
    phase_multipath_sigma_m: float
    multipath_correlation_s: float
    cn0_zenith_dbhz: float
    cn0_horizon_dbhz: float
    building_mask: tuple[tuple[float, float, float], ...] = ()   # (az_from, az_to, min_el) rad
    remote_outages_s: tuple[tuple[float, float], ...] = ()       # (start, end) from the first epoch
    nlos_probability_zenith: float = 0.0                          # reflections (remote), see module doc
    nlos_probability_horizon: float = 0.0
    nlos_mean_duration_s: float = 30.0
    nlos_delay_m: tuple[float, float] = (10.0, 60.0)
    nlos_cn0_loss_dbhz: tuple[float, float] = (0.0, 6.0)

    def nlos_probability(self, elevation_rad: float) -> float:
        """Stationary probability that a satellite at this elevation is received by reflection only."""
        c = math.cos(max(elevation_rad, 0.0))
        low, high = self.nlos_probability_zenith, self.nlos_probability_horizon
        return low + (high - low) * c


@dataclass
class SimulationTruth:
    """What the simulator knows and the solvers must estimate."""

    gps_ns: list[int] = field(default_factory=list)             # remote tags
    remote_pos_e: list[FloatArray] = field(default_factory=list)
    remote_vel_e: list[FloatArray] = field(default_factory=list)
    remote_clock_bias_s: list[float] = field(default_factory=list)
    remote_clock_drift_sps: list[float] = field(default_factory=list)
    master_clock_bias_s: list[float] = field(default_factory=list)
    visible_remote: list[int] = field(default_factory=list)
    remote_nlos_m: list[dict[int, float]] = field(default_factory=list)   # PRN -> extra path (m)


@dataclass
class SimulationResult:
    remote: list[ObservationEpoch]
    master: list[ObservationEpoch]
    truth: SimulationTruth
    master_pos_e: FloatArray


def static_trajectory(pos_e: FloatArray) -> Trajectory:
    pos = np.asarray(pos_e, dtype=np.float64)

    def at(_gps_ns: int) -> tuple[FloatArray, FloatArray]:
        return pos, np.zeros(3)

    return at


class _Clock:
    """Receiver clock: bias and drift with white-noise inputs, optional ms steering."""

    def __init__(self, cfg: ClockConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.bias_s = cfg.initial_bias_s
        self.drift_sps = cfg.initial_drift_sps

    def step(self, dt_s: float) -> None:
        q_b, q_d = self.cfg.bias_psd_s2ps, self.cfg.drift_psd_s2ps3
        # exact discretisation of the two-state clock model
        cov = np.array([[q_b * dt_s + q_d * dt_s**3 / 3, q_d * dt_s**2 / 2],
                        [q_d * dt_s**2 / 2, q_d * dt_s]])
        noise = self.rng.multivariate_normal(np.zeros(2), cov) if q_b > 0 or q_d > 0 else np.zeros(2)
        self.bias_s += self.drift_sps * dt_s + float(noise[0])
        self.drift_sps += float(noise[1])
        if self.cfg.ms_steering and abs(self.bias_s) > _MS_STEP_S / 2:
            self.bias_s -= math.copysign(_MS_STEP_S, self.bias_s)


class _GaussMarkov:
    """First-order Gauss-Markov processes keyed by satellite."""

    def __init__(self, sigma: float, tau_s: float, rng: np.random.Generator) -> None:
        self.sigma, self.tau_s, self.rng = sigma, tau_s, rng
        self.state: dict[int, float] = {}

    def reset(self, prn: int) -> None:
        self.state.pop(prn, None)

    def step(self, prn: int, dt_s: float) -> float:
        if self.sigma <= 0.0:
            return 0.0
        if prn not in self.state:
            self.state[prn] = float(self.rng.normal(0.0, self.sigma))
        else:
            phi = math.exp(-dt_s / self.tau_s)
            self.state[prn] = phi * self.state[prn] + float(
                self.rng.normal(0.0, self.sigma * math.sqrt(1.0 - phi * phi)))
        return self.state[prn]


def _blocked(az: float, el: float, mask: Sequence[tuple[float, float, float]]) -> bool:
    for az_from, az_to, min_el in mask:
        inside = az_from <= az <= az_to if az_from <= az_to else (az >= az_from or az <= az_to)
        if inside and el < min_el:
            return True
    return False


@dataclass
class _ReceiverSim:
    role: ReceiverRole
    receiver_id: str
    clock: _Clock
    code_mp: _GaussMarkov
    phase_mp: _GaussMarkov
    ambiguity: dict[int, int] = field(default_factory=dict)
    lock_start_ns: dict[int, int] = field(default_factory=dict)
    last_phase_mp: dict[int, float] = field(default_factory=dict)
    nlos: dict[int, tuple[float, float]] = field(default_factory=dict)   # PRN -> (extra path m, C/N0 loss)


class _Geometry:
    """Exact observables of one satellite at one receiver (light time, clocks, atmosphere)."""

    def __init__(self, cfg: SimulationConfig, iono: KlobucharCoefficients) -> None:
        self.cfg, self.iono = cfg, iono

    def at(self, store: EphemerisStore, prn: int, t_ns: int,
           pos_e: FloatArray) -> tuple[float, float, float, float, float, float] | None:
        """(range, sat clock bias s, iono m, tropo m, elevation, azimuth) for reception at t_ns."""
        eph = store.select(prn, t_ns)
        if eph is None:
            return None
        path = path_from_light_time(eph, t_ns, pos_e)
        lat, lon, h = earth.ecef_to_geodetic(pos_e)
        iono_m = self.cfg.iono_scale * klobuchar_delay_m(self.iono, lat, lon, path.elevation_rad,
                                                         path.azimuth_rad, t_ns)
        tropo_m = tropo_delay_m(lat, h, path.elevation_rad, day_of_year(t_ns, DEFAULT_LEAP_SECONDS),
                                self.cfg.true_atmosphere)
        return (path.range_m, path.sat.clock_bias_s, iono_m, tropo_m, path.elevation_rad,
                path.azimuth_rad)


def simulate(store: EphemerisStore, iono: KlobucharCoefficients, config: SimulationConfig,
             start_ns: int, n_epochs: int, remote: Trajectory, master_pos_e: FloatArray,
             prns: Sequence[int] | None = None) -> SimulationResult:
    """Simulate ``n_epochs`` epochs every ``config.interval_s`` from GPS time ``start_ns``."""
    if n_epochs < 1:
        raise NavError(f"n_epochs must be positive, got {n_epochs}")
    rng = np.random.default_rng(config.seed)
    geometry = _Geometry(config, iono)
    receivers = {
        ReceiverRole.REMOTE: _ReceiverSim(ReceiverRole.REMOTE, "sim-remote",
                                          _Clock(config.remote_clock, rng),
                                          _GaussMarkov(config.code_multipath_sigma_m,
                                                       config.multipath_correlation_s, rng),
                                          _GaussMarkov(config.phase_multipath_sigma_m,
                                                       config.multipath_correlation_s, rng)),
        ReceiverRole.MASTER: _ReceiverSim(ReceiverRole.MASTER, "sim-master",
                                          _Clock(config.master_clock, rng),
                                          _GaussMarkov(config.code_multipath_sigma_m,
                                                       config.multipath_correlation_s, rng),
                                          _GaussMarkov(config.phase_multipath_sigma_m,
                                                       config.multipath_correlation_s, rng)),
    }
    master_traj = static_trajectory(master_pos_e)
    sats = sorted(prns) if prns is not None else store.prns
    interval_ns = round(config.interval_s * NS_PER_S)
    result = SimulationResult([], [], SimulationTruth(), np.asarray(master_pos_e, dtype=np.float64))
    for k in range(n_epochs):
        tag_ns = start_ns + k * interval_ns
        elapsed = k * config.interval_s
        outage = any(a <= elapsed < b for a, b in config.remote_outages_s)
        for role, rx in receivers.items():
            if k > 0:
                rx.clock.step(config.interval_s)
            traj = remote if role == ReceiverRole.REMOTE else master_traj
            offset_ns = round(config.master_tag_offset_s * NS_PER_S) if role == ReceiverRole.MASTER else 0
            epoch, visible = _epoch(store, geometry, config, rx, sats, tag_ns + offset_ns, traj,
                                    outage and role == ReceiverRole.REMOTE, rng)
            if role == ReceiverRole.REMOTE:
                true_ns = tag_ns - round(rx.clock.bias_s * NS_PER_S)
                pos, vel = remote(true_ns)
                truth = result.truth
                truth.gps_ns.append(tag_ns)
                truth.remote_pos_e.append(pos)
                truth.remote_vel_e.append(vel)
                truth.remote_clock_bias_s.append(rx.clock.bias_s)
                truth.remote_clock_drift_sps.append(rx.clock.drift_sps)
                truth.visible_remote.append(visible)
                truth.remote_nlos_m.append({p: d for p, (d, _) in rx.nlos.items()
                                            if any(o.prn == p for o in epoch.observations)})
                result.remote.append(epoch)
            else:
                result.truth.master_clock_bias_s.append(rx.clock.bias_s)
                epoch.station_position_e_m = np.asarray(master_pos_e, dtype=np.float64)
                result.master.append(epoch)
    return result


def _nlos_step(cfg: SimulationConfig, rx: _ReceiverSim, prn: int, el: float,
               rng: np.random.Generator) -> bool:
    """Advance the reflection state of one remote satellite by one interval; True at a transition
    (start or end of an episode, or a first epoch received by reflection)."""
    p = cfg.nlos_probability(el)
    if p <= 0.0 and prn not in rx.nlos:
        return False
    p = min(p, 0.99)
    if prn not in rx.ambiguity:                  # newly tracked: the stationary distribution
        start = rng.random() < p
    elif prn in rx.nlos:
        if rng.random() < min(1.0, cfg.interval_s / cfg.nlos_mean_duration_s):
            del rx.nlos[prn]
            return True
        return False
    else:                                        # on -> off rate x p / (1 - p) keeps p stationary
        start = rng.random() < min(1.0, cfg.interval_s / cfg.nlos_mean_duration_s * p / (1.0 - p))
    if start:
        rx.nlos[prn] = (float(rng.uniform(*cfg.nlos_delay_m)), float(rng.uniform(*cfg.nlos_cn0_loss_dbhz)))
    return start


def _epoch(store: EphemerisStore, geometry: _Geometry, cfg: SimulationConfig, rx: _ReceiverSim,
           sats: Sequence[int], tag_ns: int, traj: Trajectory, outage: bool,
           rng: np.random.Generator) -> tuple[ObservationEpoch, int]:
    bias_s, drift_sps = rx.clock.bias_s, rx.clock.drift_sps
    t_ns = tag_ns - round(bias_s * NS_PER_S)          # true GPS time of reception
    pos, _ = traj(t_ns)
    around: list[FloatArray] = []   # the antenna at t -/+ _RATE_STEP_NS: one for every satellite
    observations: list[SignalObservation] = []
    for prn in sats:
        now = geometry.at(store, prn, t_ns, pos)
        visible = now is not None and now[4] >= cfg.elevation_mask_rad and not outage
        if visible and rx.role == ReceiverRole.REMOTE and now is not None:
            visible = not _blocked(now[5], now[4], cfg.building_mask)
        if not visible or now is None:
            rx.ambiguity.pop(prn, None)
            rx.lock_start_ns.pop(prn, None)
            rx.code_mp.reset(prn)
            rx.phase_mp.reset(prn)
            rx.last_phase_mp.pop(prn, None)
            rx.nlos.pop(prn, None)
            continue
        if not around:
            around = [traj(t_ns - _RATE_STEP_NS)[0], traj(t_ns + _RATE_STEP_NS)[0]]
        before = geometry.at(store, prn, t_ns - _RATE_STEP_NS, around[0])
        after = geometry.at(store, prn, t_ns + _RATE_STEP_NS, around[1])
        if before is None or after is None:
            continue
        rng_m, sat_clk, iono_m, tropo_m, el, _ = now
        sin_el = max(math.sin(el), 0.05)
        if rx.role == ReceiverRole.REMOTE and _nlos_step(cfg, rx, prn, el, rng):
            rx.ambiguity.pop(prn, None)          # the tracking loop loses lock at the transition
        slip = prn not in rx.ambiguity
        nlos_m, cn0_loss = rx.nlos.get(prn, (0.0, 0.0))
        if slip:
            rx.ambiguity[prn] = int(rng.integers(-1_000_000, 1_000_000))
            rx.lock_start_ns[prn] = tag_ns
        code_mp = rx.code_mp.step(prn, cfg.interval_s) / sin_el
        phase_mp = rx.phase_mp.step(prn, cfg.interval_s) / sin_el
        phase_mp_rate = 0.0 if slip or prn not in rx.last_phase_mp else (
            (phase_mp - rx.last_phase_mp[prn]) / cfg.interval_s)
        rx.last_phase_mp[prn] = phase_mp
        clock_m = SPEED_OF_LIGHT_MPS * (bias_s - sat_clk)
        pseudorange = (rng_m + clock_m + iono_m + tropo_m + code_mp + nlos_m
                       + rng.normal(0.0, elevation_sigma(el, cfg.code_sigma_floor_m,
                                                         cfg.code_sigma_elevation_m)))
        phase_m = (rng_m + clock_m - iono_m + tropo_m + phase_mp + nlos_m
                   + rx.ambiguity[prn] * L1_WAVELENGTH_M
                   + rng.normal(0.0, elevation_sigma(el, cfg.phase_sigma_floor_m,
                                                     cfg.phase_sigma_elevation_m)))
        h = 2 * _RATE_STEP_NS / NS_PER_S
        # d/dt of range - c dt^s - I + T along the true signal (receiver clock drift added below)
        geo_rate = ((after[0] - before[0]) - SPEED_OF_LIGHT_MPS * (after[1] - before[1])
                    - (after[2] - before[2]) + (after[3] - before[3])) / h
        rate = (geo_rate + SPEED_OF_LIGHT_MPS * drift_sps + phase_mp_rate
                + rng.normal(0.0, elevation_sigma(el, cfg.doppler_sigma_floor_mps,
                                                  cfg.doppler_sigma_elevation_mps)))
        cn0 = cfg.cn0_horizon_dbhz + (cfg.cn0_zenith_dbhz - cfg.cn0_horizon_dbhz) * math.sin(el) - cn0_loss
        observations.append(SignalObservation(
            system=GnssSystem.GPS, prn=prn, signal="1C", pseudorange_m=pseudorange,
            carrier_phase_cycles=phase_m / L1_WAVELENGTH_M, doppler_hz=-rate / L1_WAVELENGTH_M,
            cn0_dbhz=cn0, lock_time_s=(tag_ns - rx.lock_start_ns[prn]) / NS_PER_S,
            frequency_hz=GPS_L1_HZ, cycle_slip=slip))
    epoch = ObservationEpoch(gps_ns=tag_ns, observations=observations, receiver_id=rx.receiver_id,
                             role=rx.role)
    return epoch, len(observations)
