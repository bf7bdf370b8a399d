"""Measurement models of the integration filter (thesis eqs. 5.14-5.19, 7.5; single-receiver; loose).

Every builder returns a :class:`~insgps_ros.nav.filter.kalman.MeasurementSet` with innovations
z = observed - predicted at the nominal (mechanized, corrected) state and H = dz / d(error state)
for the error state of :mod:`insgps_ros.nav.filter` (computed minus true, so z = -(d pred/d x) x).

Lever arm (eqs. 5.16, 5.17). The antenna is offset l_b from the IMU in body axes (x right,
y forward, z up):

    r_ant = r + C_b^e l_b,      v_ant = v + C_b^e (omega_eb^b x l_b),
    omega_eb^b = omega_ib^b - C_e^b omega_ie^e

(the thesis writes omega_ib^b; the Earth-rate part is 1e-4 m/s for a 1 m arm, kept because it is
free). With C_hat = (I + [psi x]) C, the antenna errors are
    d r_ant = dr - [(C l) x] psi,
    d v_ant = dv - [(C (omega_eb x l)) x] psi - C [l x] d_b     (d_b: gyro drift error).

DD pseudorange and Doppler (eqs. 5.18, 5.19) use the predictions and Jacobians of
:class:`insgps_ros.nav.gnss.double_difference.DoubleDifferenceEpoch` at the antenna and its full
covariance (the DDs share the reference satellite's single difference). The update uses that
covariance with its sigmas times ``dd_*_sigma_scale``: code multipath is correlated over tens of
seconds, and a filter that averages 1 Hz epochs as if their errors were white claims a position
sigma several times too small (for a first-order Gauss-Markov error of correlation time tau sampled
every dt, the long-run average is worth one white sample of sigma sqrt(2 tau / dt), 11 sigma for
60 s at 1 Hz; 6 is where the van #1 simulation's NEES becomes consistent, the white part of the
error keeping it below 11). The gate keeps the unscaled covariance (:mod:`.kalman`). Rows are
labelled "Gjj-Grr"; the fault matrix has one column per satellite (the reference's column is -1
in every row) for the gate's blunder attribution.

Dual-antenna heading (eq. 7.5). The heading is the azimuth of the body forward axis y_b,
h = atan2(y_E, y_N) with y^l = C_b^l [0, 1, 0]^T (clockwise from North; = -psi of eq. 3.3).
With psi_l = C_e^l psi (the thesis neglects the C_l^e error, eq. 7.2), y_hat = y + psi_l x y and
    dh / d psi_l = (y_N (-[y x])_E - y_E (-[y x])_N) / (y_E^2 + y_N^2),
which is eq. 7.5 (its denominator C31^2 + C33^2 = cos^2 theta = y_E^2 + y_N^2).

Single receiver (beyond the thesis): undifferenced pseudorange P = rho + cdt - c dt^s + I + T and
range rate rho_dot + cdt_dot - c dt^s_dot (eqs. 4.1, 4.4 with the GPS core's clock sign) with the
receiver clock bias and drift states; broadcast orbit/clock and atmosphere residuals are time
correlated, so the sigmas are the config's ``pseudorange_sigma_m`` / ``range_rate_sigma_mps``
(with the elevation weighting of the GNSS config), not the receiver noise.

Loosely coupled: a receiver's antenna position and velocity with their covariances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.attitude import skew, wrap_pi
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.config import FilterConfig
from insgps_ros.nav.filter.kalman import MeasurementSet
from insgps_ros.nav.gnss import observables, signals
from insgps_ros.nav.gnss.double_difference import DdSet, DoubleDifferenceEpoch
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import (
    KlobucharCoefficients,
    SignalPath,
    StandardAtmosphere,
    day_of_year,
    elevation_sigma,
    klobuchar_delay_m,
    path_from_pseudorange,
    repoint,
    tropo_delay_m,
)
from insgps_ros.nav.gnss.types import GnssSystem, ObservationEpoch
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS
from insgps_ros.nav.strapdown import StrapdownState

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Antenna:
    """Antenna position/velocity of a nominal state and their Jacobians w.r.t. the error state."""

    pos_e: FloatArray
    vel_e: FloatArray
    d_pos: FloatArray  # (3, N_STATES)
    d_vel: FloatArray  # (3, N_STATES)


def antenna(state: StrapdownState, lever_arm_b: FloatArray, omega_ib_b: FloatArray) -> Antenna:
    """Eqs. 5.16, 5.17 and their error Jacobians (module docstring)."""
    c = state.dcm_e_b
    arm = np.asarray(lever_arm_b, dtype=np.float64)
    omega_eb = np.asarray(omega_ib_b, dtype=np.float64) - c.T @ earth.OMEGA_IE_E
    arm_e = c @ arm
    rot_e = c @ np.cross(omega_eb, arm)
    d_pos = np.zeros((3, ix.N_STATES))
    d_pos[:, ix.POS] = np.eye(3)
    d_pos[:, ix.ATT] = -skew(arm_e)
    d_vel = np.zeros((3, ix.N_STATES))
    d_vel[:, ix.VEL] = np.eye(3)
    d_vel[:, ix.ATT] = -skew(rot_e)
    d_vel[:, ix.GYRO] = -c @ skew(arm)
    return Antenna(state.pos_e + arm_e, state.vel_e + rot_e, d_pos, d_vel)


def _dd_faults(dd: DdSet) -> tuple[FloatArray, tuple[str, ...]]:
    """Satellite -> DD row fault map: the differencing matrix, one reference per system."""
    return dd.differencing(), dd.satellites


def dd_pseudorange(
    dd: DoubleDifferenceEpoch, ant: Antenna, config: FilterConfig, gps_ns: int
) -> MeasurementSet:
    """DD pseudorange innovations (eqs. 5.14, 5.18) at the antenna."""
    pr = dd.pseudorange
    pred, h_pos = dd.predict_pseudorange(ant.pos_e)
    faults, sources = _dd_faults(pr)
    labels = tuple(f"{p}-{ref}" for p, ref in zip(pr.prns, pr.row_refs, strict=True))
    return MeasurementSet(
        "dd_pseudorange",
        gps_ns,
        pr.values - pred,
        -h_pos @ ant.d_pos,
        pr.cov * config.dd_pseudorange_sigma_scale**2,
        labels,
        faults,
        sources,
        pr.cov,
    )


def dd_range_rate(
    dd: DoubleDifferenceEpoch, ant: Antenna, config: FilterConfig, gps_ns: int
) -> MeasurementSet | None:
    """DD Doppler innovations (eqs. 5.15, 5.19) at the antenna; None without DD Doppler."""
    rr = dd.range_rate
    if rr is None or len(rr) == 0:
        return None
    pred, h_pos, h_vel = dd.predict_range_rate(ant.pos_e, ant.vel_e)
    faults, sources = _dd_faults(rr)
    labels = tuple(f"{p}-{ref}" for p, ref in zip(rr.prns, rr.row_refs, strict=True))
    h = -(h_pos @ ant.d_pos + h_vel @ ant.d_vel)
    return MeasurementSet(
        "dd_range_rate",
        gps_ns,
        rr.values - pred,
        h,
        rr.cov * config.dd_range_rate_sigma_scale**2,
        labels,
        faults,
        sources,
        rr.cov,
    )


def heading_of(state: StrapdownState) -> tuple[float, FloatArray]:
    """(heading of the body forward axis, rad in [0, 2 pi), d heading / d psi_e (3,))."""
    lat, lon, _ = earth.ecef_to_geodetic(state.pos_e)
    c_e_l = earth.dcm_e_l(lat, lon)
    y = c_e_l.T @ state.dcm_e_b[:, 1]
    horiz2 = y[0] ** 2 + y[1] ** 2
    if horiz2 < 1e-8:
        raise NavError(f"heading at GPS ns {state.gps_ns}: body forward axis is vertical; heading undefined")
    dy = -skew(y)  # d y / d psi_l
    dh_dpsi_l = (y[1] * dy[0] - y[0] * dy[1]) / horiz2
    return math.atan2(y[0], y[1]) % (2.0 * math.pi), dh_dpsi_l @ c_e_l.T


def heading_rate(state: StrapdownState, omega_ib_b: FloatArray) -> float:
    """d heading / dt (rad/s) of the body forward axis from the body rate: -(C_b^l omega_eb^b)_up
    (transport rate left out: 3e-6 rad/s at 20 m/s)."""
    lat, lon, _ = earth.ecef_to_geodetic(state.pos_e)
    c = state.dcm_e_b
    omega_eb = np.asarray(omega_ib_b, dtype=np.float64) - c.T @ earth.OMEGA_IE_E
    up_e = earth.dcm_e_l(lat, lon)[:, 2]
    return -float(up_e @ (c @ omega_eb))


def heading(
    state: StrapdownState, heading_rad: float, sigma_rad: float, config: FilterConfig, gps_ns: int
) -> MeasurementSet:
    """Dual-antenna heading innovation (eq. 7.5), wrapped to (-pi, pi]."""
    pred, dh = heading_of(state)
    h = np.zeros((1, ix.N_STATES))
    h[0, ix.ATT] = -dh
    sigma = max(float(sigma_rad), config.heading_sigma_floor_rad)
    return MeasurementSet(
        "heading",
        gps_ns,
        np.array([float(wrap_pi(heading_rad - pred))]),
        h,
        np.array([[sigma * sigma]]),
        ("heading",),
    )


def position(
    ant: Antenna, pos_e: FloatArray, cov_e: FloatArray, config: FilterConfig, gps_ns: int
) -> MeasurementSet:
    """Loosely coupled antenna position (ECEF) from a receiver."""
    cov = np.asarray(cov_e, dtype=np.float64) + np.eye(3) * config.position_sigma_floor_m**2
    return MeasurementSet(
        "position", gps_ns, np.asarray(pos_e, dtype=np.float64) - ant.pos_e, -ant.d_pos, cov, ("x", "y", "z")
    )


def velocity(
    ant: Antenna, vel_e: FloatArray, cov_e: FloatArray, config: FilterConfig, gps_ns: int
) -> MeasurementSet:
    """Loosely coupled antenna velocity (ECEF) from a receiver."""
    cov = np.asarray(cov_e, dtype=np.float64) + np.eye(3) * config.velocity_sigma_floor_mps**2
    return MeasurementSet(
        "velocity",
        gps_ns,
        np.asarray(vel_e, dtype=np.float64) - ant.vel_e,
        -ant.d_vel,
        cov,
        ("vx", "vy", "vz"),
    )


# -- single receiver ---------------------------------------------------------------------------


@dataclass(frozen=True)
class UndifferencedSettings:
    """What the undifferenced models need from the GNSS config."""

    signal: str
    elevation_mask_rad: float
    atmosphere: StandardAtmosphere
    tropo_mapping: str
    klobuchar: KlobucharCoefficients
    apply_ionosphere: bool = True
    apply_troposphere: bool = True


@dataclass(frozen=True)
class UndifferencedEpoch:
    """One receiver epoch prepared for the undifferenced models (paths from the pseudoranges)."""

    gps_ns: int  # receiver time tag
    paths: dict[int, SignalPath]
    pseudorange_m: dict[int, float]
    range_rate_mps: dict[int, float]  # from the Doppler, RINEX sign converted

    @property
    def reception_gps_ns(self) -> int:
        """True reception time (tag minus receiver clock) from the pseudorange-dated paths."""
        return int(np.median([p.rx_gps_ns for p in self.paths.values()]))


def prepare_undifferenced(
    epoch: ObservationEpoch, store: EphemerisStore, settings: UndifferencedSettings, approx_pos_e: FloatArray
) -> UndifferencedEpoch:
    paths: dict[int, SignalPath] = {}
    pr: dict[int, float] = {}
    rr: dict[int, float] = {}
    for prn, obs in epoch.signals(GnssSystem.GPS, settings.signal).items():
        if not math.isfinite(obs.pseudorange_m):
            continue
        eph = store.select(prn, epoch.gps_ns)
        if eph is None:
            continue
        try:
            path = path_from_pseudorange(eph, epoch.gps_ns, obs.pseudorange_m, approx_pos_e)
        except NavError:
            continue
        if path.elevation_rad < settings.elevation_mask_rad:
            continue
        paths[prn] = path
        pr[prn] = obs.pseudorange_m
        if math.isfinite(obs.doppler_hz):
            freq = signals.observation_frequency_hz(obs)
            rr[prn] = observables.doppler_to_range_rate_mps(obs.doppler_hz, freq)
    if not paths:
        raise NavError(
            f"epoch {epoch.gps_ns}: no GPS satellite with ephemeris and pseudorange above the mask"
        )
    return UndifferencedEpoch(epoch.gps_ns, paths, pr, rr)


def _atmosphere(path: SignalPath, pos_e: FloatArray, gps_ns: int, settings: UndifferencedSettings) -> float:
    lat, lon, h = earth.ecef_to_geodetic(pos_e)
    delay = 0.0
    if settings.apply_ionosphere:
        delay += klobuchar_delay_m(settings.klobuchar, lat, lon, path.elevation_rad, path.azimuth_rad, gps_ns)
    if settings.apply_troposphere:
        delay += tropo_delay_m(
            lat,
            h,
            path.elevation_rad,
            day_of_year(gps_ns, DEFAULT_LEAP_SECONDS),
            settings.atmosphere,
            settings.tropo_mapping,
        )
    return delay


def undifferenced(
    ue: UndifferencedEpoch,
    ant: Antenna,
    clock_m: float,
    clock_drift_mps: float,
    config: FilterConfig,
    settings: UndifferencedSettings,
    gps_ns: int,
    sigma_floor_m: float,
    sigma_elevation_m: float,
    rate_floor_mps: float,
    rate_elevation_mps: float,
) -> list[MeasurementSet]:
    """Undifferenced pseudorange and range-rate innovations with the clock states.

    Sigmas: hypot(config sigma, elevation-weighted GNSS sigma(el) with the given floor/term).
    """
    out: list[MeasurementSet] = []
    z: list[float] = []
    rows: list[FloatArray] = []
    var: list[float] = []
    labels: list[str] = []
    zr: list[float] = []
    rows_r: list[FloatArray] = []
    var_r: list[float] = []
    labels_r: list[str] = []
    for prn, base in sorted(ue.paths.items()):
        path = repoint(base, ant.pos_e)
        pred, grad = observables.predicted_pseudorange_m(
            path, ant.pos_e, clock_m, _atmosphere(path, ant.pos_e, ue.gps_ns, settings)
        )
        h = -(grad @ ant.d_pos)
        h[ix.CLOCK] -= 1.0
        el_sigma = elevation_sigma(path.elevation_rad, sigma_floor_m, sigma_elevation_m)
        z.append(ue.pseudorange_m[prn] - pred)
        rows.append(h)
        var.append(config.pseudorange_sigma_m**2 + el_sigma**2)
        labels.append(f"G{prn:02d}")
        if prn in ue.range_rate_mps:
            pred_r, d_pos, d_vel = observables.predicted_range_rate_mps(
                path, ant.pos_e, ant.vel_e, clock_drift_mps
            )
            hr = -(d_pos @ ant.d_pos + d_vel @ ant.d_vel)
            hr[ix.CLOCK_DRIFT] -= 1.0
            el_rate = elevation_sigma(path.elevation_rad, rate_floor_mps, rate_elevation_mps)
            zr.append(ue.range_rate_mps[prn] - pred_r)
            rows_r.append(hr)
            var_r.append(config.range_rate_sigma_mps**2 + el_rate**2)
            labels_r.append(f"G{prn:02d}")
    if z:
        n = len(z)
        out.append(
            MeasurementSet(
                "pseudorange",
                gps_ns,
                np.array(z),
                np.array(rows),
                np.diag(var),
                tuple(labels),
                np.eye(n),
                tuple(labels),
            )
        )
    if zr:
        n = len(zr)
        out.append(
            MeasurementSet(
                "range_rate",
                gps_ns,
                np.array(zr),
                np.array(rows_r),
                np.diag(var_r),
                tuple(labels_r),
                np.eye(n),
                tuple(labels_r),
            )
        )
    return out


def clock_from_pseudoranges(
    ue: UndifferencedEpoch, ant_pos_e: FloatArray, settings: UndifferencedSettings
) -> float:
    """Receiver clock bias (m) that centres the pseudorange residuals at ``ant_pos_e`` (median)."""
    res = []
    for prn, base in ue.paths.items():
        path = repoint(base, ant_pos_e)
        pred, _ = observables.predicted_pseudorange_m(
            path, ant_pos_e, 0.0, _atmosphere(path, ant_pos_e, ue.gps_ns, settings)
        )
        res.append(ue.pseudorange_m[prn] - pred)
    return float(np.median(res))


def clock_drift_from_range_rates(ue: UndifferencedEpoch, ant: Antenna) -> float:
    """Receiver clock drift (m/s) that centres the range-rate residuals (median)."""
    res = []
    for prn, base in ue.paths.items():
        if prn not in ue.range_rate_mps:
            continue
        path = repoint(base, ant.pos_e)
        pred, _, _ = observables.predicted_range_rate_mps(path, ant.pos_e, ant.vel_e, 0.0)
        res.append(ue.range_rate_mps[prn] - pred)
    return float(np.median(res)) if res else 0.0
