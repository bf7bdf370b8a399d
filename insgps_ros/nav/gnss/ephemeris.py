"""GPS satellite position, velocity and clock from the broadcast (LNAV) ephemeris, IS-GPS-200.

Frames and units: positions ``pos_e`` in metres in WGS-84 ECEF *at the epoch of evaluation* (the
ECEF frame of the instant given; the Earth-rotation correction for signal transit is applied in
:mod:`insgps_ros.nav.gnss.propagation`), velocities ``vel_e`` in m/s (time derivative of that
ECEF position), clock offsets in seconds, drifts in s/s. Times are GPS ns (:mod:`gpstime`).

The orbit follows IS-GPS-200 Table 20-IV (Kepler elements, mean-motion correction, the six
harmonic corrections, rate of inclination and of right ascension); the velocity is the analytic
time derivative of those same expressions (tested against a numerical derivative). The satellite
clock follows IS-GPS-200 20.3.3.3.3: polynomial af0, af1, af2 about toc, the relativistic term
F e sqrt(A) sin(E_k), and, for single-frequency L1 C/A users, minus the group delay TGD.
Constants are those of the ICD (mu = 3.986005e14, Omega_e = 7.2921151467e-5), not WGS-84's
GM = 3.986004418e14: the control segment fits the broadcast elements with the ICD values.

Selection (:class:`EphemerisStore`): health, fit interval, time of ephemeris nearest the epoch,
IODE/IODC consistency, duplicate removal and, for real-time use, only data sets already
transmitted. Times are absolute GPS ns, so week rollover is exact when the record's week is the
full week of toe; ``tk`` is additionally folded into +-302400 s as IS-GPS-200 prescribes, which
repairs records that carry the week of transmission instead of the week of toe.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss.types import Ephemeris, FloatArray, GlonassEphemeris, GnssSystem, GpsEphemeris
from insgps_ros.nav.gpstime import NS_PER_S, SECONDS_PER_WEEK

log = logging.getLogger(__name__)

GPS_MU_M3PS2 = 3.986005e14              # IS-GPS-200 20.3.3.4.3
GPS_OMEGA_E_RADPS = 7.2921151467e-5     # IS-GPS-200 20.3.3.4.3
RELATIVISTIC_F_SPSQRTM = -4.442807633e-10   # F = -2 sqrt(mu) / c^2, IS-GPS-200 20.3.3.3.3.1
GAL_MU_M3PS2 = 3.986004418e14           # Galileo OS SIS ICD 5.1.1
GAL_OMEGA_E_RADPS = 7.2921151467e-5
BDS_MU_M3PS2 = 3.986004418e14           # BDS-SIS-ICD B1I 3.0, 5.2.4.11 (CGCS2000)
BDS_OMEGA_E_RADPS = 7.2921150e-5
BDS_GEO_TILT_RAD = math.radians(-5.0)   # GEO: orbit frame rotated by -5 deg about x (5.2.4.12)
_GEO_VELOCITY_STEP_NS = 1_000_000        # GEO velocity: central difference over +-1 ms
# (mu, Earth rotation rate, relativistic F) by system letter; F = -2 sqrt(mu) / c^2
ORBIT_CONSTANTS = {
    "G": (GPS_MU_M3PS2, GPS_OMEGA_E_RADPS, RELATIVISTIC_F_SPSQRTM),
    "J": (GPS_MU_M3PS2, GPS_OMEGA_E_RADPS, RELATIVISTIC_F_SPSQRTM),
    "E": (GAL_MU_M3PS2, GAL_OMEGA_E_RADPS, -4.442807309e-10),
    "C": (BDS_MU_M3PS2, BDS_OMEGA_E_RADPS, -4.442807309e-10),
}
HALF_WEEK_S = SECONDS_PER_WEEK / 2
# EphemerisStore's select cache stays this far inside its validity interval (float rounding of
# t - toe in seconds is ~1e-12 s; a query this close to a boundary is scanned)
_CACHE_GUARD_NS = 1_000
_WEEK_NS = SECONDS_PER_WEEK * NS_PER_S
# a GLONASS state vector farther from the geocentre than any GNSS orbit, or inside the Earth,
# is a corrupt record (GLONASS orbits: 25 500 km)
GLONASS_RADIUS_RANGE_M = (1.0e7, 5.0e7)
_KEPLER_TOL_RAD = 1e-14
_KEPLER_MAX_ITER = 30


@dataclass(frozen=True, slots=True)
class SatelliteState:
    """Position, velocity and clock of one satellite at one instant (GPS time ``gps_ns``)."""

    prn: int
    gps_ns: int
    pos_e: FloatArray               # m, ECEF of the instant gps_ns
    vel_e: FloatArray               # m/s
    clock_bias_s: float             # dt^s: satellite clock minus GPS time, incl. relativity, minus TGD
    clock_drift_sps: float          # d(dt^s)/dt
    iode: int
    ura_m: float


def _fold_half_week(dt_s: float) -> float:
    """IS-GPS-200 20.3.3.4.3: account for beginning or end of week crossovers."""
    if dt_s > HALF_WEEK_S:
        return dt_s - SECONDS_PER_WEEK
    if dt_s < -HALF_WEEK_S:
        return dt_s + SECONDS_PER_WEEK
    return dt_s


def solve_kepler(mean_anomaly_rad: float, eccentricity: float) -> float:
    """Eccentric anomaly E from M = E - e sin E (Newton's method, converged to 1e-14 rad)."""
    ecc_anomaly = mean_anomaly_rad
    for _ in range(_KEPLER_MAX_ITER):
        step = (ecc_anomaly - eccentricity * math.sin(ecc_anomaly) - mean_anomaly_rad) / (
            1.0 - eccentricity * math.cos(ecc_anomaly))
        ecc_anomaly -= step
        if abs(step) < _KEPLER_TOL_RAD:
            return ecc_anomaly
    raise NavError(f"Kepler's equation did not converge: M={mean_anomaly_rad!r} e={eccentricity!r}")


def time_from_toe_s(eph: Ephemeris, gps_ns: int) -> float:
    """t - toe in seconds, folded into +-302400 s (IS-GPS-200 20.3.3.4.3)."""
    return _fold_half_week((gps_ns - eph.toe_gps_ns) / NS_PER_S)


def time_from_toc_s(eph: GpsEphemeris, gps_ns: int) -> float:
    """t - toc in seconds, folded into +-302400 s (IS-GPS-200 20.3.3.3.3.1)."""
    return _fold_half_week((gps_ns - eph.toc_gps_ns) / NS_PER_S)


def satellite_state(eph: Ephemeris, gps_ns: int, *, apply_tgd: bool = True) -> SatelliteState:
    """Satellite position, velocity and clock at GPS time ``gps_ns`` (IS-GPS-200 Table 20-IV).

    ``gps_ns`` is the GPS system time of *transmission*. ``apply_tgd`` subtracts TGD, the L1 C/A
    single-frequency group delay correction (IS-GPS-200 20.3.3.3.3.2); turn it off for an
    ionosphere-free L1/L2 combination. A GLONASS data set is integrated
    (:func:`insgps_ros.nav.gnss.glonass.glonass_state`).
    """
    if isinstance(eph, GlonassEphemeris):
        from insgps_ros.nav.gnss.glonass import glonass_state
        return glonass_state(eph, gps_ns)
    if eph.sqrt_a_sqrtm <= 0.0 or not 0.0 <= eph.eccentricity < 1.0:
        raise NavError(f"{eph.sat_id} toe {eph.toe_s}: invalid orbit sqrtA={eph.sqrt_a_sqrtm!r} "
                       f"e={eph.eccentricity!r}")
    mu, omega_e, rel_f = ORBIT_CONSTANTS[eph.system.rinex_letter]
    if eph.beidou_geo:
        return _beidou_geo_state(eph, gps_ns, apply_tgd)
    tk = time_from_toe_s(eph, gps_ns)
    a = eph.sqrt_a_sqrtm ** 2
    e = eph.eccentricity
    n = math.sqrt(mu / a**3) + eph.delta_n_radps
    ek = solve_kepler(eph.m0_rad + n * tk, e)
    sin_e, cos_e = math.sin(ek), math.cos(ek)
    one_m_ecos = 1.0 - e * cos_e
    nu = math.atan2(math.sqrt(1.0 - e * e) * sin_e, cos_e - e)
    phi = nu + eph.omega_rad
    s2, c2 = math.sin(2.0 * phi), math.cos(2.0 * phi)
    du = eph.cus_rad * s2 + eph.cuc_rad * c2
    dr = eph.crs_m * s2 + eph.crc_m * c2
    di = eph.cis_rad * s2 + eph.cic_rad * c2
    u = phi + du
    r = a * one_m_ecos + dr
    inc = eph.i0_rad + di + eph.idot_radps * tk
    omega_dot = eph.omega_dot_radps - omega_e
    node = eph.omega0_rad + omega_dot * tk - omega_e * eph.toe_s
    xp, yp = r * math.cos(u), r * math.sin(u)
    sin_n, cos_n = math.sin(node), math.cos(node)
    sin_i, cos_i = math.sin(inc), math.cos(inc)
    pos_e = np.array([xp * cos_n - yp * cos_i * sin_n, xp * sin_n + yp * cos_i * cos_n, yp * sin_i])

    # Time derivatives of the same expressions.
    e_dot = n / one_m_ecos
    phi_dot = math.sqrt(1.0 - e * e) * e_dot / one_m_ecos
    u_dot = phi_dot * (1.0 + 2.0 * (eph.cus_rad * c2 - eph.cuc_rad * s2))
    r_dot = a * e * sin_e * e_dot + 2.0 * phi_dot * (eph.crs_m * c2 - eph.crc_m * s2)
    i_dot = eph.idot_radps + 2.0 * phi_dot * (eph.cis_rad * c2 - eph.cic_rad * s2)
    xp_dot = r_dot * math.cos(u) - yp * u_dot
    yp_dot = r_dot * math.sin(u) + xp * u_dot
    vel_e = np.array([
        xp_dot * cos_n - yp_dot * cos_i * sin_n + yp * sin_i * sin_n * i_dot - pos_e[1] * omega_dot,
        xp_dot * sin_n + yp_dot * cos_i * cos_n - yp * sin_i * cos_n * i_dot + pos_e[0] * omega_dot,
        yp_dot * sin_i + yp * cos_i * i_dot,
    ])

    tc = time_from_toc_s(eph, gps_ns)
    rel_s = rel_f * e * eph.sqrt_a_sqrtm * sin_e
    rel_dot = rel_f * e * eph.sqrt_a_sqrtm * cos_e * e_dot
    clock = eph.af0_s + eph.af1_sps * tc + eph.af2_sps2 * tc * tc + rel_s
    if apply_tgd:
        clock -= eph.tgd_s
    drift = eph.af1_sps + 2.0 * eph.af2_sps2 * tc + rel_dot
    return SatelliteState(eph.prn, int(gps_ns), pos_e, vel_e, clock, drift, eph.iode, eph.ura_m)


def beidou_geo_position(eph: GpsEphemeris, gps_ns: int) -> tuple[FloatArray, float]:
    """(position, eccentric anomaly) of a BeiDou GEO satellite, BDS-SIS-ICD B1I 3.0 5.2.4.12:
    the orbit is computed in an inertial-like frame (node without the Earth rotation since toe),
    tilted by -5 deg about x and rotated by Omega_e tk into CGCS2000 (RTKLIB's eph2pos)."""
    mu, omega_e, _ = ORBIT_CONSTANTS["C"]
    tk = time_from_toe_s(eph, gps_ns)
    a = eph.sqrt_a_sqrtm ** 2
    e = eph.eccentricity
    n = math.sqrt(mu / a**3) + eph.delta_n_radps
    ek = solve_kepler(eph.m0_rad + n * tk, e)
    nu = math.atan2(math.sqrt(1.0 - e * e) * math.sin(ek), math.cos(ek) - e)
    phi = nu + eph.omega_rad
    s2, c2 = math.sin(2.0 * phi), math.cos(2.0 * phi)
    u = phi + eph.cus_rad * s2 + eph.cuc_rad * c2
    r = a * (1.0 - e * math.cos(ek)) + eph.crs_m * s2 + eph.crc_m * c2
    inc = eph.i0_rad + eph.cis_rad * s2 + eph.cic_rad * c2 + eph.idot_radps * tk
    node = eph.omega0_rad + eph.omega_dot_radps * tk - omega_e * eph.toe_s
    xp, yp = r * math.cos(u), r * math.sin(u)
    xg = xp * math.cos(node) - yp * math.cos(inc) * math.sin(node)
    yg = xp * math.sin(node) + yp * math.cos(inc) * math.cos(node)
    zg = yp * math.sin(inc)
    sin_f, cos_f = math.sin(omega_e * tk), math.cos(omega_e * tk)
    sin_t, cos_t = math.sin(BDS_GEO_TILT_RAD), math.cos(BDS_GEO_TILT_RAD)
    pos = np.array([xg * cos_f + yg * sin_f * cos_t + zg * sin_f * sin_t,
                    -xg * sin_f + yg * cos_f * cos_t + zg * cos_f * sin_t,
                    -yg * sin_t + zg * cos_t])
    return pos, ek


def _beidou_geo_state(eph: GpsEphemeris, gps_ns: int, apply_tgd: bool) -> SatelliteState:
    pos, ek = beidou_geo_position(eph, gps_ns)
    before, _ = beidou_geo_position(eph, gps_ns - _GEO_VELOCITY_STEP_NS)
    after, ek_after = beidou_geo_position(eph, gps_ns + _GEO_VELOCITY_STEP_NS)
    vel = (after - before) / (2 * _GEO_VELOCITY_STEP_NS / NS_PER_S)
    _, _, rel_f = ORBIT_CONSTANTS["C"]
    tc = time_from_toc_s(eph, gps_ns)
    e_dot = (ek_after - ek) / (_GEO_VELOCITY_STEP_NS / NS_PER_S)
    clock = eph.af0_s + eph.af1_sps * tc + eph.af2_sps2 * tc * tc + rel_f * eph.eccentricity * (
        eph.sqrt_a_sqrtm * math.sin(ek))
    if apply_tgd:
        clock -= eph.tgd_s
    drift = eph.af1_sps + 2.0 * eph.af2_sps2 * tc + rel_f * eph.eccentricity * eph.sqrt_a_sqrtm * (
        math.cos(ek) * e_dot)
    return SatelliteState(eph.prn, int(gps_ns), pos, vel, clock, drift, eph.iode, eph.ura_m)


def satellite_clock_bias_s(eph: Ephemeris, gps_ns: int, *, apply_tgd: bool = True) -> float:
    """dt^s at GPS time ``gps_ns`` (see :func:`satellite_state`)."""
    if isinstance(eph, GlonassEphemeris):
        from insgps_ros.nav.gnss.glonass import clock_bias_s
        return clock_bias_s(eph, gps_ns)
    return satellite_state(eph, gps_ns, apply_tgd=apply_tgd).clock_bias_s


def transmission_gps_ns(eph: Ephemeris, satellite_time_ns: int) -> int:
    """GPS time of transmission from the satellite's own clock reading (IS-GPS-200 20.3.3.3.3.1).

    t = t_sv - dt^s(t); one fixed-point step is exact to < 1 ps because dt^s changes by < 1e-10 s/s.
    """
    bias = satellite_clock_bias_s(eph, satellite_time_ns)
    t = satellite_time_ns - round(bias * NS_PER_S)
    bias = satellite_clock_bias_s(eph, t)
    return satellite_time_ns - round(bias * NS_PER_S)


_SIGNAL_SETS: dict[tuple[int, str], tuple[Ephemeris, Ephemeris]] = {}
_SIGNAL_CACHE_SIZE = 4096
# Galileo (f_E1 / f_E5a)^2 and (f_E1 / f_E5b)^2 (OS SIS ICD 2.1, 5.1.5)
E1_E5A_RATIO_SQ = (1575.42 / 1176.45) ** 2
E1_E5B_RATIO_SQ = (1575.42 / 1207.14) ** 2


def for_signal(eph: Ephemeris, signal: str) -> Ephemeris:
    """The data set as a user of ``signal`` applies it (``tgd_s`` is what the clock correction
    subtracts, :func:`satellite_state`):

    - BeiDou: broadcast clocks refer to B3I (BDS-SIS-ICD B3I 1.0 5.2.4.10), so a B3I user (band 6)
      applies no group delay where ``tgd_s`` holds TGD1 for B1I;
    - Galileo I/NAV (clock of the E1/E5b combination, ``tgd_s`` = BGD(E1,E5b) for E1): an E5b user
      (band 7) applies (f_E1/f_E5b)^2 BGD(E1,E5b) (Galileo OS SIS ICD 2.1, 5.1.5);
    - Galileo F/NAV (clock of the E1/E5a combination, ``tgd_s`` = (f_E1/f_E5a)^2 BGD(E1,E5a) for
      E5a, see io/rinex/nav.py): an E1 user applies BGD(E1,E5a) itself, the E1 clock of the same
      satellite as the I/NAV set's to the ns (tests/nav/gnss/test_galileo_fnav.py);

    every other case is the set itself. Copies are cached, so the same set gives the same object
    (the fast path caches rows by identity)."""
    if not isinstance(eph, GpsEphemeris) or eph.tgd_s == 0.0:
        return eph
    band = signal[:1]
    if eph.system is GnssSystem.BEIDOU and band == "6":
        tgd = 0.0
    elif eph.system is GnssSystem.GALILEO and eph.nav_message == "F/NAV" and band != "5":
        tgd = eph.tgd_s / E1_E5A_RATIO_SQ
    elif eph.system is GnssSystem.GALILEO and eph.nav_message == "" and band == "7":
        tgd = eph.tgd_s * E1_E5B_RATIO_SQ
    else:
        return eph
    hit = _SIGNAL_SETS.get((id(eph), band))
    if hit is not None and hit[0] is eph:
        return hit[1]
    if len(_SIGNAL_SETS) >= _SIGNAL_CACHE_SIZE:
        _SIGNAL_SETS.clear()
    copy = dataclasses.replace(eph, tgd_s=tgd)
    _SIGNAL_SETS[(id(eph), band)] = (eph, copy)
    return copy


@dataclass(frozen=True, slots=True)
class SelectionPolicy:
    """How :class:`EphemerisStore` picks a data set; values come from config/gnss.yaml."""

    use_unhealthy: bool
    fit_margin_s: float              # accepted beyond half the fit interval
    realtime: bool                   # only data sets whose transmission time is <= the epoch


def _nav_message(eph: Ephemeris) -> str:
    return eph.nav_message if isinstance(eph, GpsEphemeris) else ""


class EphemerisStore:
    """Kepler ephemerides by (system, PRN) with selection by toe, health, IODE and fit interval.

    Methods take ``system`` (default GPS) beside the PRN; ``prns`` lists the GPS satellites,
    ``satellites`` all of them.

    ``add`` refuses (and counts, see ``rejected``) data sets that cannot be right: IODE differing
    from the 8 least significant bits of IODC (a set cut over mid-upload, IS-GPS-200 20.3.4.4),
    invalid orbits; it drops exact duplicates (same PRN, toe, IODE) that arrive from several
    receivers or repeated broadcasts.
    """

    def __init__(self, policy: SelectionPolicy, ephemerides: Iterable[Ephemeris] = ()) -> None:
        self.policy = policy
        self._by_prn: dict[tuple[GnssSystem, int], list[Ephemeris]] = {}
        # select() per satellite and signal band: (from, to, choice), the choice valid for
        # from < t < to (GPS ns)
        self._selected: dict[tuple[GnssSystem, int, str], tuple[int, int, Ephemeris | None]] = {}
        self.rejected: Counter[str] = Counter()
        for eph in ephemerides:
            self.add(eph)

    def add(self, eph: Ephemeris) -> bool:
        """Store one data set; False (and counted) when refused or a duplicate."""
        if isinstance(eph, GlonassEphemeris):
            radius = math.hypot(*eph.pos_e_m)
            if not GLONASS_RADIUS_RANGE_M[0] < radius < GLONASS_RADIUS_RANGE_M[1]:
                self.rejected["invalid orbit"] += 1
                log.warning("%s tb %d: invalid state vector |r| = %.0f m, ignored", eph.sat_id,
                            eph.toe_gps_ns, radius)
                return False
        elif eph.sqrt_a_sqrtm <= 0.0 or not 0.0 <= eph.eccentricity < 1.0:
            self.rejected["invalid orbit"] += 1
            log.warning("%s toe %.0f: invalid orbit sqrtA=%r e=%r, ignored", eph.sat_id, eph.toe_s,
                        eph.sqrt_a_sqrtm, eph.eccentricity)
            return False
        if (isinstance(eph, GpsEphemeris) and eph.system is GnssSystem.GPS and eph.iodc >= 0
                and (eph.iodc & 0xFF) != eph.iode):
            self.rejected["IODE/IODC mismatch"] += 1
            log.warning("G%02d toe %.0f: IODE %d does not match IODC %d, ignored", eph.prn, eph.toe_s,
                        eph.iode, eph.iodc)
            return False
        sets = self._by_prn.setdefault((eph.system, eph.prn), [])
        for old in sets:
            # Galileo I/NAV and F/NAV sets of one IODnav share toe, not the clock: both kept
            if (old.toe_gps_ns == eph.toe_gps_ns and old.iode == eph.iode
                    and _nav_message(old) == _nav_message(eph)):
                self.rejected["duplicate"] += 1
                return False
        sets.append(eph)
        sets.sort(key=lambda x: (x.toe_gps_ns, x.transmission_tow_s))
        for key in [k for k in self._selected if k[:2] == (eph.system, eph.prn)]:
            del self._selected[key]
        return True

    @property
    def prns(self) -> list[int]:
        """The GPS PRNs with a data set."""
        return sorted(p for system, p in self._by_prn if system is GnssSystem.GPS)

    @property
    def satellites(self) -> list[tuple[GnssSystem, int]]:
        return sorted(self._by_prn)

    def __len__(self) -> int:
        return sum(len(v) for v in self._by_prn.values())

    def all(self, prn: int, system: GnssSystem = GnssSystem.GPS) -> list[Ephemeris]:
        return list(self._by_prn.get((system, prn), []))

    def select(self, prn: int, gps_ns: int, system: GnssSystem = GnssSystem.GPS,
               signal: str | None = None) -> Ephemeris | None:
        """The data set to use for ``prn`` at ``gps_ns``, or None when none is valid.

        Among healthy sets whose fit interval covers the epoch (|t - toe| <= fit/2 + margin), the
        one with toe nearest the epoch; on a tie (an upload with a new IODE for the same toe) the
        one transmitted last. Galileo: the sets whose clock refers to the ``signal``'s band first
        (F/NAV for E5a, band 5; I/NAV for every other band and when ``signal`` is None), the other
        message's sets where none of those is valid; F/NAV never for E5b (band 7: its group delay
        is not in F/NAV). Apply :func:`for_signal` to the set returned.

        The choice is piecewise constant in time: it is cached per (system, PRN, signal band) with
        the open interval of GPS time over which it cannot change (:meth:`_validity`), so the
        per-epoch calls of the solvers and the filter do not scan the satellite's sets again. Every
        system (GPS, Galileo, BeiDou in its own time scale, GLONASS tb) goes through the same
        ``time_from_toe_s``, so the interval is exact for each; ``add`` drops the satellite's entries.
        """
        band = (signal or "1")[:1]
        key = (system, prn, band)
        hit = self._selected.get(key)
        if hit is not None and hit[0] < gps_ns < hit[1]:
            return hit[2]
        best = self._select_scan(prn, gps_ns, system, band)
        window = self._validity(system, prn, gps_ns, best)
        if window is not None:
            self._selected[key] = (window[0], window[1], best)
        return best

    def _validity(
        self, system: GnssSystem, prn: int, gps_ns: int, best: Ephemeris | None
    ) -> tuple[int, int] | None:
        """The open interval of GPS ns around ``gps_ns`` in which :meth:`_select_scan` keeps
        returning ``best`` (None when ``gps_ns`` is on a boundary).

        Between two consecutive breakpoints every set's t - toe (folded) is linear in t with a fixed
        sign, so its candidacy (fit interval, transmitted yet) is fixed, and |t - toe| of two sets
        can only cross at the midpoint of their toes (the I/NAV-F/NAV preference and the health
        and band filters do not depend on t). Breakpoints per set: toe, toe +- (fit/2 + margin),
        the transmission time (real-time policy), toe +- half a week (the fold); and the midpoints
        between the chosen set's toe and every other's. The interval is shrunk by
        ``_CACHE_GUARD_NS`` on both sides, far more than the float rounding of t - toe in seconds.
        """
        points: list[int] = []
        best_centre: int | None = None
        centres: list[int] = []
        for eph in self._by_prn.get((system, prn), []):
            toe = eph.toe_gps_ns
            raw_s = (gps_ns - toe) / NS_PER_S
            # t - toe after the fold of time_from_toe_s is (t - centre) near gps_ns
            centre = toe + (_WEEK_NS if raw_s > HALF_WEEK_S else -_WEEK_NS if raw_s < -HALF_WEEK_S else 0)
            half_fit = round((eph.fit_interval_h * 1800.0 + self.policy.fit_margin_s) * NS_PER_S)
            points += [centre, centre - half_fit, centre + half_fit, toe - _WEEK_NS // 2, toe + _WEEK_NS // 2]
            if self.policy.realtime and eph.transmission_tow_s >= 0.0:
                tx_from_toe_s = _fold_half_week(eph.transmission_tow_s - eph.toe_s)
                points.append(centre + round(tx_from_toe_s * NS_PER_S))
            centres.append(centre)
            if eph is best:
                best_centre = centre
        if best_centre is not None:
            points += [(best_centre + c) // 2 for c in centres if c != best_centre]
        below = [q for q in points if q <= gps_ns]
        above = [q for q in points if q >= gps_ns]
        lo = (max(below) if below else gps_ns - _WEEK_NS) + _CACHE_GUARD_NS
        hi = (min(above) if above else gps_ns + _WEEK_NS) - _CACHE_GUARD_NS
        return (lo, hi) if lo < gps_ns < hi else None

    def _select_scan(self, prn: int, gps_ns: int, system: GnssSystem, band: str) -> Ephemeris | None:
        """:meth:`select` without the cache: a scan over the satellite's data sets."""
        prefer_fnav = system is GnssSystem.GALILEO and band == "5"
        best: Ephemeris | None = None
        best_key: tuple[bool, float, float] | None = None
        for eph in self._by_prn.get((system, prn), []):
            if eph.health != 0 and not self.policy.use_unhealthy:
                continue
            fnav = _nav_message(eph) == "F/NAV"
            if fnav and band == "7":
                continue
            dt = abs(time_from_toe_s(eph, gps_ns))
            if dt > eph.fit_interval_h * 1800.0 + self.policy.fit_margin_s:
                continue
            if self.policy.realtime and eph.transmission_tow_s >= 0.0:
                tx_from_toe_s = _fold_half_week(eph.transmission_tow_s - eph.toe_s)
                if time_from_toe_s(eph, gps_ns) < tx_from_toe_s:
                    continue        # not yet broadcast at this epoch
            key = (fnav != prefer_fnav, dt, -eph.transmission_tow_s)
            if best_key is None or key < best_key:
                best, best_key = eph, key
        return best

    def by_iode(self, prn: int, iode: int, gps_ns: int,
                system: GnssSystem = GnssSystem.GPS) -> Ephemeris | None:
        """The data set with this IODE valid at ``gps_ns`` (corrections such as RTCM or SBAS name
        the IODE they refer to), or None."""
        for eph in self._by_prn.get((system, prn), []):
            if eph.iode == iode and abs(time_from_toe_s(eph, gps_ns)) <= (
                    eph.fit_interval_h * 1800.0 + self.policy.fit_margin_s):
                return eph
        return None

    def state(self, prn: int, gps_ns: int, system: GnssSystem = GnssSystem.GPS) -> SatelliteState | None:
        eph = self.select(prn, gps_ns, system)
        return None if eph is None else satellite_state(eph, gps_ns)
