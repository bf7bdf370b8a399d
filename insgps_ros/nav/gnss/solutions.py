"""Stand-alone GPS solutions: single-point positioning, DGPS by DD pseudorange, DD-Doppler velocity.

For initialisation and comparison (issue 4 item 5). Frames and units: ECEF metres and m/s;
covariances and DOPs also given in the local level frame (ENU) at the solution; clocks as range
(m) and range rate (m/s).

- SPP: iterated weighted least squares on (r_r, c dT_r) with eq. 4.1, broadcast clock, Klobuchar
  ionosphere and Saastamoinen/Niell troposphere; velocity and clock drift from the Doppler (eqs.
  4.4, 4.5) at the SPP position.
- DGPS: generalised least squares on the remote position with the DD pseudoranges and their full
  covariance (eqs. 4.6, 4.9, 5.18); DD-Doppler velocity likewise (eqs. 4.8, 4.10, 5.19).
- Fault detection and exclusion (RAIM): the weighted sum of squared residuals is chi-square with
  n - u degrees of freedom when the error model holds; it is tested at the false-alarm probability
  of config. On failure every single-satellite exclusion is tried (for DD, excluding the reference
  satellite re-references the set) and the one with the smallest statistic kept if it passes;
  repeated up to ``max_exclusions``. With zero redundancy nothing can be tested and the solution
  says so (``fde.tested`` False).
- DOPs: SPP from the unit-weight geometry (GDOP, PDOP, HDOP, VDOP, TDOP); for DGPS the same
  definitions applied to (H^T Q^-1 H)^-1 with Q the DD cofactor matrix of unit-weight single
  differences, so that they scale the single-difference sigma to position sigma.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss import batch, observables, signals
from insgps_ros.nav.gnss.chi_square import chi2_isf
from insgps_ros.nav.gnss.double_difference import DoubleDifferenceEpoch, system_of
from insgps_ros.nav.gnss.ephemeris import EphemerisStore, for_signal
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients, StandardAtmosphere, day_of_year
from insgps_ros.nav.gnss.types import (
    GPS_L1_HZ,
    SPEED_OF_LIGHT_MPS,
    FloatArray,
    GlonassEphemeris,
    GnssSystem,
    ObservationEpoch,
    SignalObservation,
    SystemSignal,
    sat_key,
)
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS, to_week_tow

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class SolverConfig:
    """Settings of the stand-alone solutions (config/gnss.yaml, node ``gnss``)."""

    elevation_mask_rad: float
    pseudorange_sigma_floor_m: float
    pseudorange_sigma_elevation_m: float
    range_rate_sigma_floor_mps: float
    range_rate_sigma_elevation_mps: float
    max_iterations: int
    convergence_m: float
    false_alarm_probability: float
    max_exclusions: int
    apply_ionosphere: bool
    apply_troposphere: bool
    atmosphere: StandardAtmosphere
    tropo_mapping: str
    klobuchar_default: KlobucharCoefficients
    signal: str = "1C"
    # SPP error budget beyond receiver noise (see spp_variances)
    broadcast_sigma_m: float = 0.0
    ura_scale: float = 0.0
    ionosphere_residual_fraction: float = 0.0
    ionosphere_vertical_sigma_without_broadcast_m: float = 0.0
    troposphere_residual_fraction: float = 0.0
    ionosphere_correlation_m: float = 0.0    # correlation length of the residual between pierce points
    # constellations SPP uses, each with its signal and broadcast orbit/clock sigma; empty: GPS
    # with ``signal`` and ``broadcast_sigma_m``
    constellations: tuple[SystemSignal, ...] = ()
    # C/N0 weighting (receiver type's tracking noise): sigma^2 += cn0_sigma^2 10^((C0 - C/N0)/10);
    # 0: elevation weights alone (see pseudorange_noise_variances)
    cn0_sigma_m: float = 0.0
    cn0_reference_dbhz: float = 45.0
    # robust estimation: "fde" (chi-square exclusion alone) or "m_estimator" (MSAC start, Tukey
    # IRLS, then the chi-square FDE on what is left); see _m_estimator_exclusions
    robust: str = "fde"
    robust_tukey_c: float = 4.685
    robust_subsets: int = 200
    robust_negative_truncation: float = 3.0
    robust_max_iterations: int = 20

    def systems(self) -> tuple[SystemSignal, ...]:
        return self.constellations or (SystemSignal(GnssSystem.GPS, self.signal, self.broadcast_sigma_m),)


@dataclass
class FdeReport:
    """Outcome of the global test and of the exclusions."""

    tested: bool = False
    statistic: float = math.nan
    threshold: float = math.nan
    dof: int = 0
    passed: bool = True
    excluded: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Dops:
    gdop: float
    pdop: float
    hdop: float
    vdop: float
    tdop: float


def _dops_from_cofactor(q_e: FloatArray, pos_e: FloatArray) -> Dops:
    lat, lon, _ = earth.ecef_to_geodetic(pos_e)
    r = earth.dcm_e_l(lat, lon)
    q_l = r.T @ q_e[:3, :3] @ r
    tdop = math.sqrt(q_e[3, 3]) if q_e.shape[0] > 3 else math.nan
    pdop = math.sqrt(float(np.trace(q_l)))
    gdop = math.sqrt(pdop**2 + tdop**2) if math.isfinite(tdop) else pdop
    return Dops(gdop, pdop, math.sqrt(q_l[0, 0] + q_l[1, 1]), math.sqrt(q_l[2, 2]), tdop)


def cov_enu(cov_e: FloatArray, pos_e: FloatArray) -> FloatArray:
    """3x3 ECEF covariance -> ENU at pos_e."""
    lat, lon, _ = earth.ecef_to_geodetic(pos_e)
    r = earth.dcm_e_l(lat, lon)
    return np.asarray(r.T @ cov_e[:3, :3] @ r, dtype=np.float64)


def _inv(matrix: FloatArray) -> FloatArray:
    return np.asarray(np.linalg.inv(matrix), dtype=np.float64)


def chi2_threshold(false_alarm_probability: float, dof: int) -> float:
    return chi2_isf(false_alarm_probability, dof)


_S = TypeVar("_S")


def _with_fde(solve: Callable[[frozenset[str]], tuple[_S, float, int]], candidates: Sequence[str],
              pfa: float, max_exclusions: int,
              initial: frozenset[str] = frozenset()) -> tuple[_S, FdeReport]:
    """Run ``solve(excluded)`` -> (solution, statistic, dof) with chi-square FDE on top;
    ``initial``: satellites excluded before the test (a robust estimator's), up to
    ``max_exclusions`` more after it."""
    excluded: frozenset[str] = initial
    sol, stat, dof = solve(excluded)
    report = FdeReport()
    for _ in range(max_exclusions + 1):
        report.dof = dof
        report.statistic = stat
        if dof < 1:
            report.tested = False
            report.passed = True
            break
        report.tested = True
        report.threshold = chi2_threshold(pfa, dof)
        report.passed = stat <= report.threshold
        if report.passed or len(excluded) - len(initial) >= max_exclusions:
            break
        best: tuple[float, frozenset[str], _S, float, int] | None = None
        for prn in candidates:
            if prn in excluded:
                continue
            trial = excluded | {prn}
            try:
                t_sol, t_stat, t_dof = solve(trial)
            except NavError:
                continue
            if t_dof < 1:
                continue
            # compare statistics normalised by their own threshold (dof may differ)
            score = t_stat / chi2_threshold(pfa, t_dof)
            if best is None or score < best[0]:
                best = (score, trial, t_sol, t_stat, t_dof)
        if best is None:
            break
        _, excluded, sol, stat, dof = best
    report.excluded = {p: "robust: no weight in the M-estimator" if p in initial else
                       "FDE: largest contribution to the chi-square test" for p in sorted(excluded)}
    return sol, report


pseudorange_noise_variances = batch.pseudorange_noise_variances   # shared with the double differences


def robust_weights(normalised: FloatArray, kind: str, constant: float) -> FloatArray:
    """IRLS weights of normalised residuals u = r / (sigma s): Huber (1 inside |u| <= k, k / |u|
    outside: convex, one minimum whatever the start) or Tukey's biweight ((1 - (u/c)^2)^2 inside
    |u| < c, 0 outside: redescending, a reflected signal far out gets no weight at all). Huber
    first, from the least-squares start, then Tukey from Huber's answer (Maronna et al. 2006,
    Robust Statistics, 4.4-4.5: a redescending M-estimator needs a good start)."""
    a = np.abs(normalised)
    if kind == "huber":
        return np.asarray(np.where(a <= constant, 1.0, constant / np.maximum(a, 1e-300)), dtype=np.float64)
    return np.asarray(np.where(a < constant, (1.0 - (a / constant) ** 2) ** 2, 0.0), dtype=np.float64)


# --- single point positioning ------------------------------------------------------------------

@dataclass
class SppSolution:
    gps_ns: int
    pos_e: FloatArray
    clock_bias_m: float                  # of the first system used (GPS when present)
    cov_e: FloatArray                    # (3 + systems)^2: position (m^2), clocks (m^2)
    prns: tuple[str, ...]                # satellite keys (sat_key), e.g. "G05"
    residuals_m: dict[str, float]
    test_statistic: float
    dof: int
    dops: Dops
    iterations: int
    elevation_rad: dict[str, float]      # at the last linearisation point
    azimuth_rad: dict[str, float]
    transmissions: batch.Transmissions   # the satellites used, at transmission
    vel_e: FloatArray | None = None
    clock_drift_mps: float = math.nan
    vel_cov_e: FloatArray | None = None
    range_rate_residuals_mps: dict[str, float] = field(default_factory=dict)
    fde: FdeReport = field(default_factory=FdeReport)
    velocity_fde: FdeReport = field(default_factory=FdeReport)
    skipped: Counter[str] = field(default_factory=Counter)
    clock_biases_m: dict[str, float] = field(default_factory=dict)   # by system letter
    state: FloatArray = field(default_factory=lambda: np.zeros(0))   # (pos_e, one clock per system)
    weights: dict[str, float] = field(default_factory=dict)          # 1 / m^2, robust factors included
    variance_factor: float = 1.0          # covariance scaled by it when the test failed
    design: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))   # H at the last iteration
    design_columns: npt.NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    base_weights: FloatArray = field(default_factory=lambda: np.zeros(0))  # without robust factors


def _atmosphere_m(site: batch.Site, el: FloatArray, az: FloatArray, gps_ns: int,
                  config: SolverConfig, iono: KlobucharCoefficients) -> tuple[FloatArray, FloatArray]:
    """(Klobuchar ionosphere, Saastamoinen troposphere) slant delays (m) of every satellite seen
    from ``site``, whether or not the solution applies them (their size sets the error model)."""
    if site.near_centre:
        return np.zeros(len(el)), np.zeros(len(el))
    ionosphere = batch.klobuchar_delays(iono, site.lat_rad, site.lon_rad, el, az, to_week_tow(gps_ns)[1])
    troposphere = batch.tropo_delays(site.lat_rad, site.height_m, el,
                                     day_of_year(gps_ns, DEFAULT_LEAP_SECONDS), config.atmosphere,
                                     config.tropo_mapping)
    return ionosphere, troposphere


def spp_error_covariance(el: FloatArray, az: FloatArray, site: batch.Site, ura_m: FloatArray,
                         ionosphere_m: FloatArray, troposphere_m: FloatArray, config: SolverConfig,
                         broadcast_ionosphere: bool,
                         broadcast_sigma_m: FloatArray | None = None,
                         noise_variance_m2: FloatArray | None = None,
                         pierce_distances_m: FloatArray | None = None) -> FloatArray:
    """Covariance (n x n, m^2) of the undifferenced SPP pseudorange errors of one epoch:

    - receiver noise and multipath: a^2 + (b / sin el)^2, independent (``noise_variance_m2``
      instead when given: :func:`pseudorange_noise_variances` with C/N0);
    - broadcast orbit and clock: max(broadcast_sigma, ura_scale * URA)^2, independent
      (broadcast_sigma per satellite's system, default ``config.broadcast_sigma_m``). The URA
      (2.0-2.4 m nominal) bounds the signal-in-space error; its RMS today is about 0.6 m for GPS
      (Montenbruck et al. 2015, GPS Solutions 19:321), so the URA counts only where it says worse;
    - ionosphere: sigma_i = f * I_Klobuchar with the day's broadcast coefficients (Klobuchar
      removes about half, IS-GPS-200 20.3.3.5.2.5); without them (config defaults, or the model
      off) sigma_v * F, F the Klobuchar obliquity factor (RTKLIB's ERR_ION does the same without a
      model). The residual is one smooth field over the sky: satellites whose pierce points are
      close share it, correlation exp(-d_ij / L) over the pierce-point distance d_ij
      (``ionosphere_correlation_m``; 0: independent). Without it, more satellites shrank the sigma
      while the error, common to them, stayed. Without broadcast coefficients nothing is known of
      the error's shape (the walk's differ by 13 m between satellites 20 deg apart): independent;
    - troposphere: (f * T_Saastamoinen)^2 (the whole delay when the model is off), independent.

    These errors persist for minutes, so they do not average out over epochs: without them the
    static pair's SPP sigmas were 4-9 times smaller than its errors. They set the covariance
    (S in N^-1 H^T W S W H N^-1) while the weights W and the chi-square test keep the errors
    independent between satellites (receiver noise, broadcast orbit/clock): the ionosphere and
    troposphere residuals, common to neighbouring satellites, would otherwise make the test blind.
    """
    if config.apply_ionosphere and broadcast_ionosphere:
        iono_sigma = config.ionosphere_residual_fraction * ionosphere_m
    else:
        iono_sigma = config.ionosphere_vertical_sigma_without_broadcast_m * batch.klobuchar_obliquity(el)
    f_tropo = config.troposphere_residual_fraction if config.apply_troposphere else 1.0
    brdc = config.broadcast_sigma_m if broadcast_sigma_m is None else broadcast_sigma_m
    noise = (batch.elevation_sigmas(el, config.pseudorange_sigma_floor_m,
                                    config.pseudorange_sigma_elevation_m) ** 2
             if noise_variance_m2 is None else noise_variance_m2)
    independent = (noise + np.maximum(brdc, config.ura_scale * ura_m) ** 2 + (f_tropo * troposphere_m) ** 2)
    if config.ionosphere_correlation_m > 0.0 and broadcast_ionosphere and not site.near_centre:
        if pierce_distances_m is None:       # (given: batch.pierce_point_distances_m of el, az)
            pierce_distances_m = batch.pierce_point_distances_m(site.lat_rad, site.lon_rad, el, az)
        corr = np.exp(-pierce_distances_m / config.ionosphere_correlation_m)
    else:
        corr = np.eye(len(el))
    return np.asarray(np.diag(independent) + corr * np.outer(iono_sigma, iono_sigma), dtype=np.float64)


@dataclass
class _SppInput:
    """The usable satellites of one epoch, rows in ``sats.keys`` order."""

    sats: batch.Transmissions
    pseudoranges_m: FloatArray
    system_index: npt.NDArray[np.intp]       # row -> index into ``systems``
    systems: tuple[SystemSignal, ...]
    iono_scale: FloatArray                   # (f_L1 / f)^2 of each row's signal
    frequency_hz: FloatArray
    observations: dict[str, SignalObservation]
    cn0_dbhz: FloatArray
    _geometry: dict[bytes, _Linearisation] = field(default_factory=dict, repr=False)

    def linearisation(self, pos_e: FloatArray, config: SolverConfig, iono: KlobucharCoefficients,
                      gps_ns: int) -> _Linearisation:
        """The model of every satellite at ``pos_e`` (cached per epoch by the exact position: FDE
        trials and IRLS steps start from the same solution, and each of their first iterations
        would compute the same geometry and atmosphere again)."""
        key = np.asarray(pos_e, dtype=np.float64).tobytes()
        hit = self._geometry.get(key)
        if hit is None:
            hit = self._geometry[key] = _Linearisation(self, np.array(pos_e, dtype=np.float64), config, iono,
                                                       gps_ns)
        return hit


class _Linearisation:
    """Geometry (ranges, Jacobians, look angles) of every satellite of one epoch at one position,
    and, computed when first asked for, the atmosphere and the ionospheric pierce-point distances
    of the satellites above the mask. Every quantity is elementwise in the satellites, so a
    subset of rows is the same doubles as the subset computed alone (what :func:`_spp_once` did)."""

    def __init__(self, data: _SppInput, pos_e: FloatArray, config: SolverConfig,
                 iono: KlobucharCoefficients, gps_ns: int) -> None:
        self.site = batch.Site.at(pos_e)
        self.geo = batch.geometric_ranges(data.sats.states.pos_e, pos_e)
        self.el, self.az = batch.look_angles(self.site, self.geo.sat_pos_e)
        self._config, self._iono, self._gps_ns = config, iono, gps_ns
        self._above: npt.NDArray[np.intp] | None = None
        self._slot = np.zeros(0, dtype=np.intp)
        self._atmosphere: tuple[FloatArray, FloatArray] | None = None
        self._pierce: FloatArray | None = None

    def _rows_above(self) -> npt.NDArray[np.intp]:
        if self._above is None:
            above = (np.arange(len(self.el)) if self.site.near_centre
                     else np.flatnonzero(self.el >= self._config.elevation_mask_rad))
            self._slot = np.full(len(self.el), -1, dtype=np.intp)
            self._slot[above] = np.arange(len(above))
            self._above = above
        return self._above

    def _slots(self, rows: npt.NDArray[np.intp]) -> npt.NDArray[np.intp] | None:
        """Where ``rows`` (sorted, above the mask) sit among the satellites above the mask; None
        when they are all of them (no copy needed: the open-sky case)."""
        if len(rows) == len(self._rows_above()):
            return None
        slots = self._slot[rows]
        if np.any(slots < 0):
            raise ValueError("rows below the elevation mask")
        return slots

    def atmosphere(self, rows: npt.NDArray[np.intp]) -> tuple[FloatArray, FloatArray]:
        """:func:`_atmosphere_m` of ``rows`` (sorted satellites above the mask; read-only arrays)."""
        if self._atmosphere is None:
            above = self._rows_above()
            self._atmosphere = _atmosphere_m(self.site, self.el[above], self.az[above], self._gps_ns,
                                             self._config, self._iono)
        slots = self._slots(rows)
        if slots is None:
            return self._atmosphere
        return self._atmosphere[0][slots], self._atmosphere[1][slots]

    def pierce_distances(self, rows: npt.NDArray[np.intp]) -> FloatArray:
        """batch.pierce_point_distances_m of ``rows`` (sorted satellites above the mask; read-only)."""
        if self._pierce is None:
            above = self._rows_above()
            self._pierce = batch.pierce_point_distances_m(self.site.lat_rad, self.site.lon_rad,
                                                          self.el[above], self.az[above])
        slots = self._slots(rows)
        return self._pierce if slots is None else self._pierce[np.ix_(slots, slots)]


def _spp_once(epoch: ObservationEpoch, data: _SppInput, excluded: frozenset[str], config: SolverConfig,
              iono: KlobucharCoefficients, initial_e: FloatArray,
              robust_w: FloatArray | None = None,
              initial_clocks_m: FloatArray | None = None) -> SppSolution:
    """One weighted least-squares SPP on the satellites not ``excluded``; ``robust_w``: IRLS
    factors of the weights (one per row of ``data``), ``initial_clocks_m`` the clocks to start from."""
    sats = data.sats
    n_sys = len(data.systems)
    x = np.zeros(3 + n_sys)
    x[:3] = initial_e
    if initial_clocks_m is not None:
        x[3:] = initial_clocks_m
    keep = np.array([k not in excluded for k in sats.keys], dtype=bool)
    if robust_w is not None:
        keep &= robust_w > 0.0
    # a system needs two satellites: one is spent on its clock
    for j in range(n_sys):
        mine = keep & (data.system_index == j)
        if mine.sum() == 1:
            keep &= ~mine
    sat_clock_m = SPEED_OF_LIGHT_MPS * sats.states.clock_bias_s
    broadcast = np.array([data.systems[j].broadcast_sigma_m for j in data.system_index])
    h = np.zeros((0, 3 + n_sys))
    w = np.zeros(0)
    resid = np.zeros(0)
    rows = np.zeros(0, dtype=np.intp)
    el = az = np.zeros(0)
    budget = np.zeros(0)
    columns = np.zeros(0, dtype=np.intp)
    dx = np.zeros(3 + n_sys)
    correlated = config.ionosphere_correlation_m > 0.0 and iono != config.klobuchar_default
    for iteration in range(1, config.max_iterations + 1):  # noqa: B007 -- reported below
        lin = data.linearisation(x[:3], config, iono, epoch.gps_ns)
        site, geo, el_all, az_all = lin.site, lin.geo, lin.el, lin.az
        use = keep if site.near_centre else keep & (el_all >= config.elevation_mask_rad)
        rows = np.flatnonzero(use)
        present = sorted(set(data.system_index[rows].tolist()))
        columns = np.array([0, 1, 2, *(3 + j for j in present)], dtype=np.intp)
        if len(rows) < len(columns):
            raise NavError(f"epoch {epoch.gps_ns}: {len(rows)} satellites above the mask, SPP with "
                           f"{len(present)} system(s) needs {len(columns)}")
        el, az = el_all[rows], az_all[rows]
        ionosphere, troposphere = lin.atmosphere(rows)
        ionosphere = ionosphere * data.iono_scale[rows]
        clocks = x[3 + data.system_index[rows]]
        pred = geo.range_m[rows] + clocks - sat_clock_m[rows]
        if config.apply_ionosphere:
            pred = pred + ionosphere
        if config.apply_troposphere:
            pred = pred + troposphere
        clock_part = (data.system_index[rows][:, None] == np.array(present)[None, :]).astype(np.float64)
        h = np.hstack([geo.grad_e[rows], clock_part])
        resid = data.pseudoranges_m[rows] - pred
        # weights and the residual test: what is independent between satellites (receiver noise,
        # each system's broadcast orbit/clock error); covariance: the whole error budget (below)
        noise_var = pseudorange_noise_variances(el, data.cn0_dbhz[rows], config.pseudorange_sigma_floor_m,
                                                config.pseudorange_sigma_elevation_m, config.cn0_sigma_m,
                                                config.cn0_reference_dbhz)
        w = 1.0 / (noise_var + np.maximum(broadcast[rows], config.ura_scale * sats.ura_m[rows]) ** 2)
        if robust_w is not None:
            w = w * robust_w[rows]
        budget = spp_error_covariance(el, az, site, sats.ura_m[rows], ionosphere, troposphere, config,
                                      iono != config.klobuchar_default, broadcast[rows], noise_var,
                                      lin.pierce_distances(rows) if correlated and not site.near_centre
                                      else None)
        normal = h.T @ (h * w[:, None])
        try:
            step = np.linalg.solve(normal, h.T @ (w * resid))
        except np.linalg.LinAlgError as err:
            raise NavError(f"epoch {epoch.gps_ns}: singular SPP geometry with "
                           f"{[sats.keys[i] for i in rows]}") from err
        dx = np.zeros(3 + n_sys)
        dx[columns] = step
        x += dx
        if float(np.linalg.norm(dx[:3])) < config.convergence_m and not site.near_centre:
            break
    else:
        raise NavError(f"epoch {epoch.gps_ns}: SPP did not converge in {config.max_iterations} iterations")
    # residuals at the final estimate (one more linearisation is below convergence_m)
    resid = resid - h @ dx[columns]
    n_inv = _inv(h.T @ (h * w[:, None]))
    hw = h * w[:, None]
    cov = n_inv @ (hw.T @ budget @ hw) @ n_inv      # Cov = N^-1 H^T W S W H N^-1
    q = _inv(h.T @ h)
    used = tuple(sats.keys[i] for i in rows)
    clocks_m = {data.systems[int(c) - 3].system.rinex_letter: float(x[c]) for c in columns[3:]}
    sol = SppSolution(epoch.gps_ns, x[:3].copy(), float(x[columns[3]]), cov, used,
                       dict(zip(used, resid.tolist(), strict=True)), float(resid @ (w * resid)),
                       len(used) - len(columns), _dops_from_cofactor(q, x[:3]), iteration,
                       dict(zip(used, el.tolist(), strict=True)), dict(zip(used, az.tolist(), strict=True)),
                       sats.take(rows), clock_biases_m=clocks_m)
    sol.state = x.copy()
    sol.weights = dict(zip(used, w.tolist(), strict=True))
    sol.design = h
    sol.design_columns = columns
    sol.base_weights = w if robust_w is None else w / robust_w[rows]
    return sol


def _spp_input(epoch: ObservationEpoch, store: EphemerisStore, config: SolverConfig,
               skipped: Counter[str]) -> _SppInput:
    keys: list[str] = []
    ephemerides = []
    pseudoranges: list[float] = []
    system_index: list[int] = []
    frequencies: list[float] = []
    observations: dict[str, SignalObservation] = {}
    systems = config.systems()
    for j, sysig in enumerate(systems):
        signal = sysig.choose(epoch)
        for prn, obs in epoch.signals(sysig.system, signal).items():
            key = sat_key(sysig.system, prn)
            if not math.isfinite(obs.pseudorange_m):
                skipped["no pseudorange"] += 1
                continue
            eph = store.select(prn, epoch.gps_ns, sysig.system, signal)
            if eph is None:
                skipped["no valid ephemeris"] += 1
                continue
            eph = for_signal(eph, signal)
            if isinstance(eph, GlonassEphemeris):
                signals.fill_glonass_frequency(obs, eph.frequency_channel)
            if not batch.pseudorange_plausible(obs.pseudorange_m):
                skipped["bad pseudorange"] += 1
                log.debug("epoch %d: %s: pseudorange %r m out of range", epoch.gps_ns, key, obs.pseudorange_m)
                continue
            keys.append(key)
            ephemerides.append(eph)
            pseudoranges.append(obs.pseudorange_m)
            system_index.append(j)
            frequencies.append(signal_frequency_hz(obs))
            observations[key] = obs
    sats = batch.transmissions_from_pseudoranges(keys, ephemerides, epoch.gps_ns, pseudoranges)
    freq = np.array(frequencies)
    return _SppInput(sats, np.array(pseudoranges), np.array(system_index, dtype=np.intp), systems,
                     (GPS_L1_HZ / freq) ** 2 if len(freq) else freq, freq, observations,
                     np.array([observations[k].cn0_dbhz for k in keys], dtype=np.float64))


def signal_frequency_hz(obs: SignalObservation) -> float:
    """The carrier of an observation (:func:`signals.observation_frequency_hz`); NavError when
    neither the observation nor the table knows it."""
    freq = signals.observation_frequency_hz(obs)
    if not math.isfinite(freq):
        raise NavError(f"{obs.sat_id} signal {obs.signal!r}: unknown carrier frequency")
    return freq


def single_point_position(epoch: ObservationEpoch, store: EphemerisStore, config: SolverConfig,
                          iono: KlobucharCoefficients | None = None,
                          initial_pos_e: FloatArray | None = None,
                          with_velocity: bool = True) -> SppSolution:
    """SPP of one epoch (every system of ``config.systems()`` with its signal, one receiver clock
    per system), with FDE, and the Doppler velocity.

    Raises NavError when too few usable satellites remain or the geometry is singular.
    """
    iono = iono or config.klobuchar_default
    initial = np.zeros(3) if initial_pos_e is None else np.asarray(initial_pos_e, float)
    skipped: Counter[str] = Counter()
    data = _spp_input(epoch, store, config, skipped)
    if len(data.sats) < 4:
        names = "+".join(s.system.name for s in data.systems)
        raise NavError(f"epoch {epoch.gps_ns}: {len(data.sats)} {names} satellites with ephemeris and "
                       f"pseudorange ({dict(skipped)}), SPP needs 4")

    start = [initial]
    clocks: list[FloatArray | None] = [None]

    solved: dict[frozenset[str], SppSolution] = {}

    def solve(excluded: frozenset[str]) -> tuple[SppSolution, float, int]:
        if excluded in solved:        # the all-satellite solution is asked for twice
            sol = solved[excluded]
            return sol, sol.test_statistic, sol.dof
        sol = _spp_once(epoch, data, excluded, config, iono, start[0], initial_clocks_m=clocks[0])
        if not excluded or clocks[0] is None:
            start[0] = sol.pos_e      # exclusion trials start from the full solution
            clocks[0] = sol.state[3:]
        if not excluded:
            solved[excluded] = sol
        return sol, sol.test_statistic, sol.dof

    initial_excluded: frozenset[str] = frozenset()
    if config.robust == "m_estimator":
        # only where the least-squares residuals fail the global test: consistent data gain
        # nothing from it and open-sky epochs keep their speed
        first, stat, dof = solve(frozenset())
        if dof >= 1 and stat > chi2_threshold(config.false_alarm_probability, dof):
            initial_excluded = _m_estimator_exclusions(epoch, data, config, iono, first)
    sol, report = _with_fde(solve, sorted(data.sats.keys), config.false_alarm_probability,
                            config.max_exclusions, initial_excluded)
    # no consistent subset found: honest sigmas, epoch kept
    sol.variance_factor = _failed_test_variance_factor(report)
    sol.cov_e = sol.cov_e * sol.variance_factor
    sol.fde = report
    sol.skipped = skipped
    if with_velocity:
        try:
            doppler_velocity(sol, epoch, config, data.observations)
        except NavError as err:
            log.debug("epoch %d: no Doppler velocity: %s", epoch.gps_ns, err)
    return sol


def _m_estimator_exclusions(epoch: ObservationEpoch, data: _SppInput, config: SolverConfig,
                            iono: KlobucharCoefficients, start: SppSolution) -> frozenset[str]:
    """SPP's satellites without weight in the robust estimator (:func:`_robust_exclusions`), from
    the least-squares solution ``start``."""
    keys = data.sats.keys
    index = {k: i for i, k in enumerate(keys)}
    r0 = np.array([start.residuals_m[k] for k in start.prns])
    begin = _subset_start(start.design, r0, start.base_weights, config, epoch.gps_ns)
    if begin is None:
        return frozenset()
    state = start.state.copy()
    state[start.design_columns] += begin
    rows = np.array([index[k] for k in start.prns], dtype=np.intp)
    u = np.zeros(len(keys))
    u[rows] = (r0 - start.design @ begin) * np.sqrt(start.base_weights)

    def resolve(robust_w: FloatArray) -> FloatArray | None:
        nonlocal state
        try:
            sol = _spp_once(epoch, data, frozenset(), config, iono, state[:3], robust_w, state[3:])
        except NavError:
            return None
        state = sol.state
        # every satellite's residual at the new solution, those without weight included
        return _spp_residuals(data, sol, config, iono, epoch.gps_ns)

    return _robust_exclusions(keys, u, rows, start.design.shape[1], config, resolve)


def _robust_exclusions(keys: Sequence[str], u: FloatArray, rows: npt.NDArray[np.intp], n_unknowns: int,
                       config: SolverConfig,
                       resolve: Callable[[FloatArray], FloatArray | None]) -> frozenset[str]:
    """Satellites a robust estimator gives no weight (MM-estimation: a high-breakdown start, then a
    redescending M-estimator; Maronna et al. 2006, Robust Statistics, 5.5).

    1. Start (:func:`_subset_start`): the minimal subset of satellites whose solution leaves the
       smallest truncated sum of squared normalised residuals over all satellites (MSAC). A
       least-squares or Huber start fails here: reflected signals at low elevation are leverage
       points, they pull a convex estimator to a wrong minimum that the redescending step then
       keeps (measured: 27 m north with two reflections of 9 satellites).
    2. Tukey's biweight IRLS (``robust_tukey_c``) from there until the weights settle.

    Residuals are normalised by each satellite's own sigma (the independent errors of the weights)
    times a scale s = max(1, 1.4826 MAD): the scale may grow when every residual is large (a
    receiver noisier than its config) but never shrinks below the error model. At least one
    satellite more than the unknowns keeps its weight (the chi-square test needs redundancy), the
    least suspicious ones first.

    Shared by SPP and DGPS. ``u``: normalised residuals of every satellite (``keys`` order) after
    the MSAC start, ``rows`` the satellites they are defined for; ``resolve(robust_w)`` solves
    with the weights times ``robust_w`` and returns every satellite's normalised residual at the
    new solution (nan where undefined), None when the solution fails (then nothing is excluded).
    """
    robust_w = np.ones(len(keys))
    for _ in range(config.robust_max_iterations):
        scale = max(1.0, 1.4826 * float(np.median(np.abs(u[rows]))))
        new_w = robust_weights(u / scale, "tukey", config.robust_tukey_c)
        if np.count_nonzero(new_w) < n_unknowns + 1:
            order = np.argsort(np.abs(u))[:n_unknowns + 1]
            new_w[order] = np.maximum(new_w[order], 1e-3)
        change = float(np.max(np.abs(new_w - robust_w)))
        robust_w = new_w
        full = resolve(robust_w)
        if full is None:
            return frozenset()
        if change < 1e-3:
            break
        rows = np.flatnonzero(np.isfinite(full))
        u = np.where(np.isfinite(full), full, 0.0)
    return frozenset(k for k, wk in zip(keys, robust_w.tolist(), strict=True) if wk <= 0.0)


def _spp_residuals(data: _SppInput, sol: SppSolution, config: SolverConfig,
                   iono: KlobucharCoefficients, gps_ns: int) -> FloatArray:
    """Normalised residuals (r sqrt(w) with the non-robust weights) of every satellite of ``data``
    at ``sol``; nan below the mask."""
    lin = data.linearisation(sol.pos_e, config, iono, gps_ns)
    site, geo, el = lin.site, lin.geo, lin.el
    sats = data.sats
    # the atmosphere of the satellites above the mask (the others' residuals are nan below)
    above = np.arange(len(el)) if site.near_centre else np.flatnonzero(el >= config.elevation_mask_rad)
    ionosphere, troposphere = np.zeros(len(el)), np.zeros(len(el))
    ionosphere[above], troposphere[above] = lin.atmosphere(above)
    pred = geo.range_m + sol.state[3 + data.system_index] - SPEED_OF_LIGHT_MPS * sats.states.clock_bias_s
    if config.apply_ionosphere:
        pred = pred + ionosphere * data.iono_scale
    if config.apply_troposphere:
        pred = pred + troposphere
    broadcast = np.array([data.systems[j].broadcast_sigma_m for j in data.system_index])
    var = (pseudorange_noise_variances(el, data.cn0_dbhz, config.pseudorange_sigma_floor_m,
                                       config.pseudorange_sigma_elevation_m, config.cn0_sigma_m,
                                       config.cn0_reference_dbhz)
           + np.maximum(broadcast, config.ura_scale * sats.ura_m) ** 2)
    u = (data.pseudoranges_m - pred) / np.sqrt(var)
    if not site.near_centre:
        u = np.where(el >= config.elevation_mask_rad, u, math.nan)
    return np.asarray(u, dtype=np.float64)


def _subset_start(h: FloatArray, r0: FloatArray, base_weights: FloatArray, config: SolverConfig,
                  gps_ns: int) -> FloatArray | None:
    """MSAC over minimal subsets of a linearised model (design ``h``, residuals ``r0`` at the
    linearisation point, weights without robust factors): the state correction of the subset with
    the smallest sum of min(u^2, c^2) over all satellites (u normalised residuals, c =
    ``robust_tukey_c``). SPP (undifferenced, one clock per system) and DGPS (single differences,
    one clock difference per system) share it. Every subset when there are at
    most ``robust_subsets`` of them, else that many drawn at random (seeded by the epoch time, so
    a run is reproducible): with 30 % of the satellites reflected and 6 unknowns, 200 draws miss a
    clean subset with probability 1e-11. None without redundancy.

    A reflected signal travels a longer path: its error is positive. With the clock free, a wrong
    subset that fits reflections pushes the clock up and leaves the direct signals with large
    negative residuals; negative residuals are therefore truncated only at
    ``robust_negative_truncation`` x c. Measured on the urban simulation (benchmarks/bench_urban.py):
    with a symmetric cost, a run of epochs with two reflections among 8 satellites kept a
    consistent wrong solution 30 m off; with the asymmetric cost the 95 % horizontal error of the
    run is 1.2 m."""
    n, m = h.shape
    if n <= m:
        return None
    sw = np.sqrt(base_weights)
    hw, rw = h * sw[:, None], r0 * sw
    if math.comb(n, m) <= config.robust_subsets:
        subsets = np.array(list(itertools.combinations(range(n), m)), dtype=np.intp)
    else:
        rng = np.random.default_rng(gps_ns % (2 ** 32))
        subsets = np.argsort(rng.random((config.robust_subsets, n)), axis=1)[:, :m]
    hs = hw[subsets]                                   # (K, m, m)
    # normal equations with a ridge of 1e-9 of their scale: a degenerate subset stays solvable
    # and is then judged, like every other, by the residuals it leaves
    normal = np.einsum("kij,kil->kjl", hs, hs)
    ridge = 1e-9 * np.trace(normal, axis1=1, axis2=2)[:, None, None] * np.eye(m)
    rhs = np.einsum("kij,ki->kj", hs, rw[subsets])
    dx = np.linalg.solve(normal + ridge, rhs[:, :, None])[:, :, 0]     # (K, m)
    u = rw[None, :] - dx @ hw.T                                        # (K, n)
    c2 = config.robust_tukey_c ** 2
    c2_negative = (config.robust_negative_truncation * config.robust_tukey_c) ** 2
    cost = np.where(u >= 0.0, np.minimum(u * u, c2), np.minimum(u * u, c2_negative)).sum(axis=1)
    return np.asarray(dx[int(np.argmin(cost))], dtype=np.float64)


@dataclass
class UndifferencedModel:
    """Undifferenced pseudorange and range-rate models of one epoch at a given receiver state
    (rows: the satellites above the mask), without the receiver clock and drift (the caller's
    states): predicted = range - c dt^s + ionosphere + troposphere (+ c dT_r of the row's system);
    range rate = geometric rate - c dt^s' (+ c dT_r')."""

    keys: tuple[str, ...]
    systems: tuple[str, ...]                 # system letter of each row
    pseudorange_m: FloatArray
    pseudorange_pred_m: FloatArray
    pseudorange_h_pos: FloatArray            # d predicted / d r_r (n x 3)
    pseudorange_var_m2: FloatArray           # receiver noise (C/N0) + broadcast orbit/clock
    range_rate_mps: FloatArray               # nan without Doppler
    range_rate_pred_mps: FloatArray
    range_rate_h_vel: FloatArray
    range_rate_var: FloatArray


def undifferenced_model(epoch: ObservationEpoch, store: EphemerisStore, config: SolverConfig,
                        iono: KlobucharCoefficients, pos_e: FloatArray,
                        vel_e: FloatArray) -> UndifferencedModel:
    """The SPP models (eqs. 4.1, 4.4, 4.5; weights as :func:`single_point_position`) of every
    satellite above the mask at (``pos_e``, ``vel_e``), for filters with clock states."""
    data = _spp_input(epoch, store, config, Counter())
    if len(data.sats) == 0:
        raise NavError(f"epoch {epoch.gps_ns}: no satellite with ephemeris and pseudorange")
    pos = np.asarray(pos_e, dtype=np.float64)
    site = batch.Site.at(pos)
    st = data.sats.states
    geo = batch.geometric_ranges(st.pos_e, pos)
    el, az = batch.look_angles(site, geo.sat_pos_e)
    rows = np.flatnonzero(el >= config.elevation_mask_rad)
    if len(rows) == 0:
        raise NavError(f"epoch {epoch.gps_ns}: no satellite above the mask")
    el, az = el[rows], az[rows]
    ionosphere, troposphere = _atmosphere_m(site, el, az, epoch.gps_ns, config, iono)
    pred = geo.range_m[rows] - SPEED_OF_LIGHT_MPS * st.clock_bias_s[rows]
    if config.apply_ionosphere:
        pred = pred + ionosphere * data.iono_scale[rows]
    if config.apply_troposphere:
        pred = pred + troposphere
    broadcast = np.array([data.systems[j].broadcast_sigma_m for j in data.system_index[rows]])
    var = (pseudorange_noise_variances(el, data.cn0_dbhz[rows], config.pseudorange_sigma_floor_m,
                                       config.pseudorange_sigma_elevation_m, config.cn0_sigma_m,
                                       config.cn0_reference_dbhz)
           + np.maximum(broadcast, config.ura_scale * data.sats.ura_m[rows]) ** 2)
    rate, _, d_vel = batch.range_rates(st.pos_e[rows], st.vel_e[rows], pos,
                                       np.asarray(vel_e, dtype=np.float64))
    keys = tuple(data.sats.keys[i] for i in rows)
    measured = np.array([observables.doppler_to_range_rate_mps(data.observations[k].doppler_hz,
                                                               data.frequency_hz[i])
                         if math.isfinite(data.observations[k].doppler_hz) else math.nan
                         for k, i in zip(keys, rows, strict=True)])
    return UndifferencedModel(
        keys, tuple(data.systems[j].system.rinex_letter for j in data.system_index[rows]),
        data.pseudoranges_m[rows], pred, geo.grad_e[rows], var, measured,
        rate - SPEED_OF_LIGHT_MPS * st.clock_drift_sps[rows], d_vel,
        batch.elevation_sigmas(el, config.range_rate_sigma_floor_mps,
                               config.range_rate_sigma_elevation_mps) ** 2)


def doppler_velocity(sol: SppSolution, epoch: ObservationEpoch, config: SolverConfig,
                     observations: dict[str, SignalObservation] | None = None) -> None:
    """Velocity and clock drift from the Doppler at the SPP position (eqs. 4.4, 4.5), in place.

    One clock drift for every system: the receiver has one oscillator.
    """
    if observations is None:
        observations = {sat_key(o.system, o.prn): o for s in config.systems()
                        for o in epoch.signals(s.system, s.choose(epoch)).values()}
    rates: dict[str, float] = {}
    for key in sol.prns:
        o = observations[key]
        if math.isfinite(o.doppler_hz):
            rates[key] = observables.doppler_to_range_rate_mps(o.doppler_hz, signal_frequency_hz(o))
    if len(rates) < 4:
        raise NavError(f"epoch {epoch.gps_ns}: {len(rates)} Dopplers, velocity needs 4")
    tx = sol.transmissions
    index = {k: i for i, k in enumerate(tx.keys)}
    st = tx.states
    rate_all, _, d_vel_all = batch.range_rates(st.pos_e, st.vel_e, sol.pos_e, np.zeros(3))
    pred_all = rate_all - SPEED_OF_LIGHT_MPS * st.clock_drift_sps
    el_all = np.array([sol.elevation_rad[k] for k in tx.keys])
    sigma_all = batch.elevation_sigmas(el_all, config.range_rate_sigma_floor_mps,
                                       config.range_rate_sigma_elevation_mps)

    def solve(excluded: frozenset[str]) -> tuple[_VelSolution, float, int]:
        used = [p for p in rates if p not in excluded]
        if len(used) < 4:
            raise NavError("fewer than 4 Dopplers")
        rows = np.array([index[p] for p in used], dtype=np.intp)
        h = np.hstack([d_vel_all[rows], np.ones((len(rows), 1))])
        y = np.array([rates[p] for p in used]) - pred_all[rows]
        w = 1.0 / sigma_all[rows] ** 2
        cov = _inv(h.T @ (h * w[:, None]))
        x = cov @ (h.T @ (w * y))      # the model is linear in (v_r, c dT_r')
        r = y - h @ x
        vs = _VelSolution(x, cov, dict(zip(used, r.tolist(), strict=True)), float(r @ (w * r)))
        return vs, vs.test_statistic, len(used) - 4

    vsol, report = _with_fde(solve, sorted(rates), config.false_alarm_probability, config.max_exclusions)
    sol.vel_e = vsol.x[:3].copy()
    sol.clock_drift_mps = float(vsol.x[3])
    sol.vel_cov_e = vsol.cov
    sol.range_rate_residuals_mps = vsol.residuals
    sol.velocity_fde = report


@dataclass
class _VelSolution:
    x: FloatArray
    cov: FloatArray
    residuals: dict[str, float]
    test_statistic: float


# --- DGPS and DD-Doppler velocity --------------------------------------------------------------

@dataclass
class DgpsSolution:
    gps_ns: int
    pos_e: FloatArray
    cov_e: FloatArray                     # 3x3 m^2
    ref_prn: str                          # first system's reference (dd.pseudorange.refs: all)
    prns: tuple[str, ...]                 # non-reference satellites used
    residuals_m: dict[str, float]         # DD residuals by non-reference satellite
    test_statistic: float
    dof: int
    dops: Dops
    iterations: int
    dd: DoubleDifferenceEpoch
    fde: FdeReport = field(default_factory=FdeReport)
    variance_factor: float = 1.0          # covariance scaled by it when the test failed


def _dgps_once(dd: DoubleDifferenceEpoch, initial_e: FloatArray, config: SolverConfig) -> DgpsSolution:
    pos = np.array(initial_e, float)
    pr = dd.pseudorange
    if len(pr) < 3:
        raise NavError(f"epoch {dd.gps_ns}: {len(pr)} DD pseudoranges, DGPS needs 3")
    cov_inv = _inv(pr.cov)
    h = np.zeros((len(pr), 3))
    resid = np.zeros(len(pr))
    for iteration in range(1, config.max_iterations + 1):  # noqa: B007 -- reported below
        pred, h = dd.predict_pseudorange(pos)
        resid = pr.values - pred
        normal = h.T @ cov_inv @ h
        try:
            dx = np.linalg.solve(normal, h.T @ cov_inv @ resid)
        except np.linalg.LinAlgError as err:
            raise NavError(f"epoch {dd.gps_ns}: singular DGPS geometry") from err
        pos += dx
        if float(np.linalg.norm(dx)) < config.convergence_m:
            break
    else:
        raise NavError(f"epoch {dd.gps_ns}: DGPS did not converge in {config.max_iterations} iterations")
    resid = resid - h @ dx
    cov = _inv(h.T @ cov_inv @ h)
    # unit-weight cofactor of the single differences -> DD cofactor for the DOPs
    q_sd = np.array([pr.sd_variances[p] for p in pr.satellites])
    q_sd = q_sd / q_sd.mean()
    d = pr.differencing()
    q_dd = (d * q_sd) @ d.T
    q = _inv(h.T @ _inv(q_dd) @ h)
    return DgpsSolution(dd.gps_ns, pos, cov, pr.ref_prn, pr.prns,
                        dict(zip(pr.prns, resid.tolist(), strict=True)),
                        float(resid @ cov_inv @ resid), len(pr) - 3, _dops_from_cofactor(q, pos),
                        iteration, dd)


def dgps_position(dd: DoubleDifferenceEpoch, initial_pos_e: FloatArray, config: SolverConfig,
                  preferred_ref: dict[str, str] | None = None) -> DgpsSolution:
    """Remote position from the DD pseudoranges by GLS with FDE (eqs. 4.6, 4.9, 5.18), and with
    ``config.robust`` "m_estimator" the robust estimator of SPP first where the least-squares
    residuals fail the global test (:func:`_dgps_robust_exclusions`). When no consistent set is
    found the covariance is scaled by the a-posteriori variance factor (the epoch is kept).

    ``preferred_ref``: the reference per system to fall back on when one is excluded."""
    sats = dd.pseudorange.satellites
    solved: dict[frozenset[str], DgpsSolution] = {}
    robust_out: frozenset[str] = frozenset()

    def solve(excluded: frozenset[str]) -> tuple[DgpsSolution, float, int]:
        if excluded in solved:        # the all-satellite solution is asked for twice
            sol = solved[excluded]
            return sol, sol.test_statistic, sol.dof
        sub = dd
        for prn in sorted(excluded):
            sub = sub.without(prn, "robust" if prn in robust_out else "FDE", preferred_ref)
        sol = _dgps_once(sub, initial_pos_e, config)
        if not excluded:
            solved[excluded] = sol
        return sol, sol.test_statistic, sol.dof

    if config.robust == "m_estimator":
        # as in SPP: only where least squares fails the global test
        first, stat, dof = solve(frozenset())
        if dof >= 1 and stat > chi2_threshold(config.false_alarm_probability, dof):
            robust_out = _dgps_robust_exclusions(dd, first, config, preferred_ref)
    sol, report = _with_fde(solve, sorted(sats), config.false_alarm_probability, config.max_exclusions,
                            robust_out)
    sol.variance_factor = _failed_test_variance_factor(report)
    sol.cov_e = sol.cov_e * sol.variance_factor
    sol.fde = report
    return sol


def _failed_test_variance_factor(report: FdeReport) -> float:
    """1, or where the chi-square test failed after every exclusion the a-posteriori variance
    factor (statistic / dof, at least 1): the residuals say the errors are larger than the model's,
    the covariance is scaled so the sigmas stay honest while the epoch is kept."""
    if report.tested and not report.passed:
        return max(1.0, report.statistic / report.dof)
    return 1.0


def _dgps_robust_exclusions(dd: DoubleDifferenceEpoch, start: DgpsSolution, config: SolverConfig,
                            preferred_ref: dict[str, str] | None) -> frozenset[str]:
    """DGPS satellites without weight in the robust estimator of SPP (:func:`_robust_exclusions`).

    The DD model with its full covariance D diag(s^2) D^T is the single-difference model with one
    receiver clock difference per system as unknowns and independent single differences (the
    same GLS estimate): the robust estimator works on the single differences, where every
    satellite has its own residual and sigma, as in SPP (design [d SD / d r_r, clock columns]).
    IRLS weights scale the single-difference variances (s^2 / w); a weight of 0 removes the
    satellite (a new reference when it was one); every solution is the DD GLS of
    :func:`_dgps_once`. A reflection at the remote lengthens the remote path: its single
    difference error is positive, as SPP's is (the asymmetric MSAC cost holds)."""
    pr = dd.pseudorange
    sats = list(pr.satellites)
    letters = list(dict.fromkeys(system_of(p) for p in sats))
    system_index = np.array([letters.index(system_of(p)) for p in sats], dtype=np.intp)
    observed = np.array([pr.sd_values[p] for p in sats])
    base_w = 1.0 / np.array([pr.sd_variances[p] for p in sats])
    clock_part = (system_index[:, None] == np.arange(len(letters))[None, :]).astype(np.float64)

    def residuals(pos_e: FloatArray, robust_w: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Single-difference residuals at ``pos_e`` less each system's clock difference (its
        weighted mean: the least-squares clock at that position), and d SD / d r_r."""
        predicted, grad = dd.predict_single_differences(pos_e, sats)
        r = observed - predicted
        clocks = np.zeros(len(letters))
        for j in range(len(letters)):
            mine = system_index == j
            wj = base_w[mine] * robust_w[mine]
            clocks[j] = float(wj @ r[mine] / wj.sum()) if wj.sum() > 0.0 else float(np.median(r[mine]))
        return r - clocks[system_index], grad

    r0, grad = residuals(start.pos_e, np.ones(len(sats)))
    h = np.hstack([grad, clock_part])
    begin = _subset_start(h, r0, base_w, config, dd.gps_ns)
    if begin is None:
        return frozenset()
    pos = start.pos_e + begin[:3]
    u = (r0 - h @ begin) * np.sqrt(base_w)

    def resolve(robust_w: FloatArray) -> FloatArray | None:
        nonlocal pos
        try:
            sub = dd
            for p, wk in zip(sats, robust_w.tolist(), strict=True):
                if wk <= 0.0:
                    sub = sub.without(p, "robust", preferred_ref)
            weights = dict(zip(sats, robust_w.tolist(), strict=True))
            sub = sub.with_pseudorange_variances(
                {p: pr.sd_variances[p] / wk for p, wk in weights.items() if wk > 0.0})
            pos = _dgps_once(sub, pos, config).pos_e
        except NavError:
            return None
        return np.asarray(residuals(pos, robust_w)[0] * np.sqrt(base_w), dtype=np.float64)

    return _robust_exclusions(sats, u, np.arange(len(sats)), h.shape[1], config, resolve)


@dataclass
class DdVelocitySolution:
    gps_ns: int
    vel_e: FloatArray
    cov_e: FloatArray
    ref_prn: str
    prns: tuple[str, ...]
    residuals_mps: dict[str, float]
    test_statistic: float
    dof: int
    fde: FdeReport = field(default_factory=FdeReport)


def _ddvel_once(dd: DoubleDifferenceEpoch, pos_e: FloatArray) -> DdVelocitySolution:
    rr = dd.range_rate
    if rr is None or len(rr) < 3:
        raise NavError(f"epoch {dd.gps_ns}: {0 if rr is None else len(rr)} DD Dopplers, velocity needs 3")
    pred0, _, h = dd.predict_range_rate(pos_e, np.zeros(3))
    cov_inv = _inv(rr.cov)
    cov = _inv(h.T @ cov_inv @ h)
    y = rr.values - pred0
    vel = cov @ (h.T @ cov_inv @ y)         # linear in v_r: one step is the solution
    resid = y - h @ vel
    return DdVelocitySolution(dd.gps_ns, vel, cov, rr.ref_prn, rr.prns,
                              dict(zip(rr.prns, resid.tolist(), strict=True)),
                              float(resid @ cov_inv @ resid), len(rr) - 3)


def dd_doppler_velocity(dd: DoubleDifferenceEpoch, pos_e: FloatArray, config: SolverConfig,
                        preferred_ref: dict[str, str] | None = None) -> DdVelocitySolution:
    """Remote velocity from the DD range rates at ``pos_e`` by GLS with FDE (eqs. 4.8, 4.10, 5.19)."""
    if dd.range_rate is None:
        raise NavError(f"epoch {dd.gps_ns}: no DD Doppler")
    sats = dd.range_rate.satellites

    def solve(excluded: frozenset[str]) -> tuple[DdVelocitySolution, float, int]:
        sub = dd
        for prn in sorted(excluded):
            sub = sub.without(prn, "FDE", preferred_ref)
        sol = _ddvel_once(sub, pos_e)
        return sol, sol.test_statistic, sol.dof

    sol, report = _with_fde(solve, sorted(sats), config.false_alarm_probability, config.max_exclusions)
    sol.fde = report
    return sol
