"""Satellites as arrays: the vectorized fast path of :mod:`ephemeris`, :mod:`propagation` and
:mod:`observables`.

The scalar functions of those modules are the reference; every function here evaluates the
same expressions for n satellites at once (numpy arrays with one row per satellite) and is
tested against them (tests/gnss/test_batch.py). The solvers use this path only. Frames and units
as in the reference modules: ECEF metres and m/s (frame of reception unless a name says
otherwise), seconds, radians, delays in metres.

Why: the solvers spent most of their time in per-satellite Python (Kepler, light time, Sagnac,
troposphere mapping, one geodetic conversion per satellite and call); here one epoch costs a few
dozen numpy calls whatever the number of satellites.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss import glonass
from insgps_ros.nav.gnss.ephemeris import (
    _GEO_VELOCITY_STEP_NS,
    BDS_GEO_TILT_RAD,
    GPS_OMEGA_E_RADPS,
    HALF_WEEK_S,
    ORBIT_CONSTANTS,
)
from insgps_ros.nav.gnss.propagation import (
    _NMF_DOY_PHASE,
    _NMF_HEIGHT,
    _NMF_HYDRO_AMP,
    _NMF_HYDRO_AVG,
    _NMF_LATITUDES_DEG,
    _NMF_WET,
    KlobucharCoefficients,
    StandardAtmosphere,
    saastamoinen_zenith_delays_m,
)
from insgps_ros.nav.gnss.types import (
    SPEED_OF_LIGHT_MPS,
    Ephemeris,
    FloatArray,
    GlonassEphemeris,
    GpsEphemeris,
)
from insgps_ros.nav.gpstime import NS_PER_S, SECONDS_PER_WEEK

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

# The Sagnac fixed point shrinks its error ~6e-6-fold per step (omega_e |r_s| / c): from ~130 m,
# two steps leave < 1e-8 m (the reference takes three).
_SAGNAC_ITERATIONS = 2
_KEPLER_TOL_RAD = 1e-14
_KEPLER_MAX_ITER = 30
_NEAR_CENTRE_M = 1.0e6


def _fold_half_week(dt_s: FloatArray) -> FloatArray:
    return np.where(dt_s > HALF_WEEK_S, dt_s - SECONDS_PER_WEEK,
                    np.where(dt_s < -HALF_WEEK_S, dt_s + SECONDS_PER_WEEK, dt_s))


@dataclass(frozen=True)
class OrbitArrays:
    """Broadcast Kepler elements and clock of n satellites, one array entry per satellite."""

    toe_ns: IntArray
    toc_ns: IntArray
    toe_s: FloatArray
    sqrt_a: FloatArray
    ecc: FloatArray
    i0: FloatArray
    omega0: FloatArray
    omega: FloatArray
    m0: FloatArray
    delta_n: FloatArray
    idot: FloatArray
    omega_dot: FloatArray
    cuc: FloatArray
    cus: FloatArray
    crc: FloatArray
    crs: FloatArray
    cic: FloatArray
    cis: FloatArray
    af0: FloatArray
    af1: FloatArray
    af2: FloatArray
    tgd: FloatArray
    ura_m: FloatArray
    mu: FloatArray                  # per-system constants (ephemeris.ORBIT_CONSTANTS)
    omega_e: FloatArray
    rel_f: FloatArray
    geo: tuple[tuple[int, GpsEphemeris], ...] = ()   # BeiDou GEO rows: (row, ephemeris)
    # GLONASS rows (row, ephemeris): integrated by nav/gnss/glonass.py, their Kepler row a placeholder
    glonass: tuple[tuple[int, GlonassEphemeris], ...] = ()

    def __len__(self) -> int:
        return len(self.toe_ns)

    @classmethod
    def from_ephemerides(cls, ephemerides: Sequence[Ephemeris]) -> OrbitArrays:
        entries = [_orbit_entry(e) for e in ephemerides]
        rows = np.array([e[0] for e in entries], dtype=np.float64)
        rows = rows.reshape(-1, len(_ORBIT_FIELDS) + 3)
        cols = {name: rows[:, i] for i, name in enumerate((*_ORBIT_FIELDS, "mu", "omega_e", "rel_f"))}
        return cls(toe_ns=np.array([e[1] for e in entries], dtype=np.int64),
                   toc_ns=np.array([e[2] for e in entries], dtype=np.int64),
                   geo=tuple((i, e) for i, (e, entry) in enumerate(zip(ephemerides, entries, strict=True))
                             if entry[3] == _GEO and isinstance(e, GpsEphemeris)),
                   glonass=tuple((i, e) for i, (e, entry) in enumerate(zip(ephemerides, entries, strict=True))
                                 if entry[3] == _GLONASS and isinstance(e, GlonassEphemeris)),
                   **cols)


# OrbitArrays field <- GpsEphemeris attribute
_ORBIT_FIELDS = {
    "toe_s": "toe_s", "sqrt_a": "sqrt_a_sqrtm", "ecc": "eccentricity", "i0": "i0_rad",
    "omega0": "omega0_rad", "omega": "omega_rad", "m0": "m0_rad", "delta_n": "delta_n_radps",
    "idot": "idot_radps", "omega_dot": "omega_dot_radps", "cuc": "cuc_rad", "cus": "cus_rad",
    "crc": "crc_m", "crs": "crs_m", "cic": "cic_rad", "cis": "cis_rad", "af0": "af0_s", "af1": "af1_sps",
    "af2": "af2_sps2", "tgd": "tgd_s", "ura_m": "ura_m",
}
# what OrbitArrays takes of one data set: (Kepler row, toe ns, toc ns, kind), cached by identity
# (a data set is used every epoch; toe/toc in GPS ns cost ~2 us each to derive)
_OrbitEntry = tuple[list[float], int, int, int]
_KEPLER, _GEO, _GLONASS = 0, 1, 2
_ROW_CACHE: dict[int, tuple[Ephemeris, _OrbitEntry]] = {}
_ROW_CACHE_SIZE = 8192


# the Kepler row of a GLONASS entry: a circular orbit whose values are overwritten
_PLACEHOLDER_ROW = [0.0] * len(_ORBIT_FIELDS) + list(ORBIT_CONSTANTS["G"])
_PLACEHOLDER_ROW[list(_ORBIT_FIELDS).index("sqrt_a")] = 5_000.0


def _orbit_entry(eph: Ephemeris) -> _OrbitEntry:
    """The ephemeris as one row of :class:`OrbitArrays`, its toe and toc and its kind (cached)."""
    hit = _ROW_CACHE.get(id(eph))
    if hit is not None and hit[0] is eph:
        return hit[1]
    entry: _OrbitEntry
    if isinstance(eph, GlonassEphemeris):
        entry = (_PLACEHOLDER_ROW, eph.toe_gps_ns, eph.toc_gps_ns, _GLONASS)
    else:
        entry = (_orbit_row(eph), eph.toe_gps_ns, eph.toc_gps_ns, _GEO if eph.beidou_geo else _KEPLER)
    if len(_ROW_CACHE) >= _ROW_CACHE_SIZE:
        _ROW_CACHE.clear()
    _ROW_CACHE[id(eph)] = (eph, entry)
    return entry


def _orbit_row(eph: GpsEphemeris) -> list[float]:
    """The ephemeris as one row of :class:`OrbitArrays`."""
    if eph.sqrt_a_sqrtm <= 0.0 or not 0.0 <= eph.eccentricity < 1.0:
        raise NavError(f"{eph.sat_id} toe {eph.toe_s}: invalid orbit sqrtA={eph.sqrt_a_sqrtm!r} "
                       f"e={eph.eccentricity!r}")
    return [float(getattr(eph, attr)) for attr in _ORBIT_FIELDS.values()] + list(
        ORBIT_CONSTANTS[eph.system.rinex_letter])


def solve_kepler(mean_anomaly_rad: FloatArray, eccentricity: FloatArray,
                 start_rad: FloatArray | None = None) -> FloatArray:
    """Eccentric anomalies from M = E - e sin E (Newton until every step is below 1e-14 rad).

    ``start_rad``: a close first guess (the anomaly of a nearby instant) saves iterations.
    """
    ecc_anomaly = np.array(mean_anomaly_rad if start_rad is None else start_rad, dtype=np.float64)
    for _ in range(_KEPLER_MAX_ITER):
        step = (ecc_anomaly - eccentricity * np.sin(ecc_anomaly) - mean_anomaly_rad) / (
            1.0 - eccentricity * np.cos(ecc_anomaly))
        ecc_anomaly -= step
        if not len(step) or float(np.max(np.abs(step))) < _KEPLER_TOL_RAD:
            return ecc_anomaly
    raise NavError(f"Kepler's equation did not converge: M={mean_anomaly_rad!r} e={eccentricity!r}")


@dataclass(frozen=True)
class SatelliteStates:
    """Positions (n,3) in the ECEF frame of each entry's own instant, velocities, clocks."""

    gps_ns: IntArray
    pos_e: FloatArray
    vel_e: FloatArray
    clock_bias_s: FloatArray
    clock_drift_sps: FloatArray


def _clock(orb: OrbitArrays, gps_ns: IntArray, ek: FloatArray, e_dot: FloatArray | None,
           apply_tgd: bool) -> tuple[FloatArray, FloatArray]:
    tc = _fold_half_week((gps_ns - orb.toc_ns) / NS_PER_S)
    rel_s = orb.rel_f * orb.ecc * orb.sqrt_a * np.sin(ek)
    clock = orb.af0 + orb.af1 * tc + orb.af2 * tc * tc + rel_s
    if apply_tgd:
        clock = clock - orb.tgd
    drift = np.zeros_like(clock)
    if e_dot is not None:
        rel_dot = orb.rel_f * orb.ecc * orb.sqrt_a * np.cos(ek) * e_dot
        drift = orb.af1 + 2.0 * orb.af2 * tc + rel_dot
    return clock, drift


def _anomaly(orb: OrbitArrays, gps_ns: IntArray,
             start_rad: FloatArray | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
    tk = _fold_half_week((gps_ns - orb.toe_ns) / NS_PER_S)
    a = orb.sqrt_a ** 2
    n = np.sqrt(orb.mu / a**3) + orb.delta_n
    return tk, n, solve_kepler(orb.m0 + n * tk, orb.ecc, start_rad)


def clock_biases(orb: OrbitArrays, gps_ns: IntArray, *, apply_tgd: bool = True,
                 start_rad: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """(dt^s at ``gps_ns``, eccentric anomalies) (see :func:`ephemeris.satellite_state`)."""
    _, _, ek = _anomaly(orb, gps_ns, start_rad)
    clock = _clock(orb, gps_ns, ek, None, apply_tgd)[0]
    for row, geph in orb.glonass:
        clock[row] = glonass.clock_bias_s(geph, int(gps_ns[row]))
    return clock, ek


def satellite_states(orb: OrbitArrays, gps_ns: IntArray, *, apply_tgd: bool = True,
                     start_rad: FloatArray | None = None) -> SatelliteStates:
    """:func:`ephemeris.satellite_state` for every entry (its own time ``gps_ns[i]``)."""
    gps_ns = np.asarray(gps_ns, dtype=np.int64)
    tk, n, ek = _anomaly(orb, gps_ns, start_rad)
    a = orb.sqrt_a ** 2
    e = orb.ecc
    sin_e, cos_e = np.sin(ek), np.cos(ek)
    one_m_ecos = 1.0 - e * cos_e
    sq = np.sqrt(1.0 - e * e)
    nu = np.arctan2(sq * sin_e, cos_e - e)
    phi = nu + orb.omega
    s2, c2 = np.sin(2.0 * phi), np.cos(2.0 * phi)
    du = orb.cus * s2 + orb.cuc * c2
    dr = orb.crs * s2 + orb.crc * c2
    di = orb.cis * s2 + orb.cic * c2
    u = phi + du
    r = a * one_m_ecos + dr
    inc = orb.i0 + di + orb.idot * tk
    omega_dot = orb.omega_dot - orb.omega_e
    node = orb.omega0 + omega_dot * tk - orb.omega_e * orb.toe_s
    cos_u, sin_u = np.cos(u), np.sin(u)
    xp, yp = r * cos_u, r * sin_u
    sin_n, cos_n = np.sin(node), np.cos(node)
    sin_i, cos_i = np.sin(inc), np.cos(inc)
    x = xp * cos_n - yp * cos_i * sin_n
    y = xp * sin_n + yp * cos_i * cos_n
    pos = np.stack([x, y, yp * sin_i], axis=1)

    e_dot = n / one_m_ecos
    phi_dot = sq * e_dot / one_m_ecos
    u_dot = phi_dot * (1.0 + 2.0 * (orb.cus * c2 - orb.cuc * s2))
    r_dot = a * e * sin_e * e_dot + 2.0 * phi_dot * (orb.crs * c2 - orb.crc * s2)
    i_dot = orb.idot + 2.0 * phi_dot * (orb.cis * c2 - orb.cic * s2)
    xp_dot = r_dot * cos_u - yp * u_dot
    yp_dot = r_dot * sin_u + xp * u_dot
    vel = np.stack([
        xp_dot * cos_n - yp_dot * cos_i * sin_n + yp * sin_i * sin_n * i_dot - y * omega_dot,
        xp_dot * sin_n + yp_dot * cos_i * cos_n - yp * sin_i * cos_n * i_dot + x * omega_dot,
        yp_dot * sin_i + yp * cos_i * i_dot,
    ], axis=1)
    clock, drift = _clock(orb, gps_ns, ek, e_dot, apply_tgd)
    if orb.geo:
        geo_rows = np.array([row for row, _ in orb.geo], dtype=np.intp)
        pos[geo_rows], vel[geo_rows] = beidou_geo_states([eph for _, eph in orb.geo], gps_ns[geo_rows])
    for row, geph in orb.glonass:
        state = glonass.glonass_state(geph, int(gps_ns[row]))
        pos[row], vel[row] = state.pos_e, state.vel_e
        clock[row], drift[row] = state.clock_bias_s, state.clock_drift_sps
    return SatelliteStates(gps_ns, pos, vel, clock, drift)


def beidou_geo_states(ephemerides: Sequence[GpsEphemeris], gps_ns: IntArray) -> tuple[FloatArray, FloatArray]:
    """(positions (n, 3), velocities (n, 3)) of BeiDou GEO satellites, data set i at ``gps_ns[i]``:
    :func:`ephemeris.beidou_geo_position` and the central difference of
    :func:`ephemeris.satellite_state`, for every satellite and the three instants at once. The
    same operations in the same order as the reference (the per-data-set constants and the
    arctangent in scalar code, Kepler's equation iterated per element until its own step is below
    the tolerance): bit-identical to it where numpy's sine and cosine are the C library's
    (tests/nav/gnss/test_multi_gnss_orbits.py)."""
    _, omega_e, _ = ORBIT_CONSTANTS["C"]
    m = len(ephemerides)
    step_ns = _GEO_VELOCITY_STEP_NS
    t = np.asarray(gps_ns, dtype=np.int64)
    times = np.concatenate([t, t - step_ns, t + step_ns])
    consts = [_geo_constants(e) for e in ephemerides]
    c = np.tile(np.array([k[0] for k in consts], dtype=np.float64).reshape(m, len(_GEO_FIELDS) + 2), (3, 1))
    col = dict(zip((*_GEO_FIELDS, "a", "n"), c.T, strict=True))
    a, n, e = col["a"], col["n"], col["eccentricity"]
    tk = _fold_half_week((times - np.array([k[1] for k in consts] * 3, dtype=np.int64)) / NS_PER_S)
    mean = col["m0_rad"] + n * tk
    ek = mean.copy()
    active = np.arange(3 * m)
    for _ in range(_KEPLER_MAX_ITER):
        ea, ecc = ek[active], e[active]
        step = (ea - ecc * np.sin(ea) - mean[active]) / (1.0 - ecc * np.cos(ea))
        ek[active] = ea - step
        active = active[np.abs(step) >= _KEPLER_TOL_RAD]
        if not len(active):
            break
    else:
        raise NavError(f"Kepler's equation did not converge (BeiDou GEO): M={mean!r} e={e!r}")
    y_nu = np.sqrt(1.0 - e * e) * np.sin(ek)
    x_nu = np.cos(ek) - e
    nu = np.array([math.atan2(yv, xv) for yv, xv in zip(y_nu.tolist(), x_nu.tolist(), strict=True)])
    phi = nu + col["omega_rad"]
    s2, c2 = np.sin(2.0 * phi), np.cos(2.0 * phi)
    u = phi + col["cus_rad"] * s2 + col["cuc_rad"] * c2
    r = a * (1.0 - e * np.cos(ek)) + col["crs_m"] * s2 + col["crc_m"] * c2
    inc = col["i0_rad"] + col["cis_rad"] * s2 + col["cic_rad"] * c2 + col["idot_radps"] * tk
    node = col["omega0_rad"] + col["omega_dot_radps"] * tk - omega_e * col["toe_s"]
    xp, yp = r * np.cos(u), r * np.sin(u)
    xg = xp * np.cos(node) - yp * np.cos(inc) * np.sin(node)
    yg = xp * np.sin(node) + yp * np.cos(inc) * np.cos(node)
    zg = yp * np.sin(inc)
    sin_f, cos_f = np.sin(omega_e * tk), np.cos(omega_e * tk)
    sin_t, cos_t = math.sin(BDS_GEO_TILT_RAD), math.cos(BDS_GEO_TILT_RAD)
    pos = np.stack([xg * cos_f + yg * sin_f * cos_t + zg * sin_f * sin_t,
                    -xg * sin_f + yg * cos_f * cos_t + zg * cos_f * sin_t,
                    -yg * sin_t + zg * cos_t], axis=1)
    vel = (pos[2 * m:] - pos[m:2 * m]) / (2 * step_ns / NS_PER_S)
    return pos[:m], vel


_GEO_FIELDS = ("eccentricity", "m0_rad", "omega_rad", "cus_rad", "cuc_rad", "crs_m", "crc_m", "i0_rad",
               "cis_rad", "cic_rad", "idot_radps", "omega0_rad", "omega_dot_radps", "toe_s")
_GEO_CACHE: dict[int, tuple[GpsEphemeris, tuple[list[float], int]]] = {}


def _geo_constants(eph: GpsEphemeris) -> tuple[list[float], int]:
    """(the elements of _GEO_FIELDS, A, mean motion n as ephemeris.beidou_geo_position computes them;
    toe in GPS ns) of a GEO data set, cached by identity."""
    hit = _GEO_CACHE.get(id(eph))
    if hit is not None and hit[0] is eph:
        return hit[1]
    mu, _, _ = ORBIT_CONSTANTS["C"]
    a = eph.sqrt_a_sqrtm ** 2
    value = ([float(getattr(eph, f)) for f in _GEO_FIELDS] + [a, math.sqrt(mu / a**3) + eph.delta_n_radps],
             eph.toe_gps_ns)
    if len(_GEO_CACHE) >= _ROW_CACHE_SIZE:
        _GEO_CACHE.clear()
    _GEO_CACHE[id(eph)] = (eph, value)
    return value


def transmission_times(orb: OrbitArrays, satellite_time_ns: IntArray) -> tuple[IntArray, FloatArray]:
    """:func:`ephemeris.transmission_gps_ns` for every entry, and the eccentric anomalies there.

    One step t = t_sv - dt^s(t_sv): dt^s changes by < 1e-9 s/s (af1, relativity), i.e. by
    < 1e-12 s between t_sv and t (|dt^s| < 1 ms), so the reference's second step cannot change
    the rounded nanosecond (the tests check equality).
    """
    sv = np.asarray(satellite_time_ns, dtype=np.int64)
    bias, ek = clock_biases(orb, sv)
    return sv - np.round(bias * NS_PER_S).astype(np.int64), ek


# --- geometry ------------------------------------------------------------------------------------

def rotate_earth(vec_e: FloatArray, transit_s: FloatArray) -> FloatArray:
    """Rows of ``vec_e`` (ECEF of transmission) in the ECEF frame ``transit_s`` later."""
    angle = GPS_OMEGA_E_RADPS * transit_s
    c, s = np.cos(angle), np.sin(angle)
    out = np.empty_like(vec_e)
    out[:, 0] = c * vec_e[:, 0] + s * vec_e[:, 1]
    out[:, 1] = -s * vec_e[:, 0] + c * vec_e[:, 1]
    out[:, 2] = vec_e[:, 2]
    return out


def sagnac_ranges(sat_pos_tx_e: FloatArray, rx_pos_e: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`propagation.sagnac_range` for every row: (ranges m, transit times s).

    ``rx_pos_e``: one receiver position (3,) or one per row (n, 3).
    """
    transit = np.linalg.norm(sat_pos_tx_e - rx_pos_e, axis=1) / SPEED_OF_LIGHT_MPS
    rng = transit * SPEED_OF_LIGHT_MPS
    for _ in range(_SAGNAC_ITERATIONS):
        rng = np.linalg.norm(rotate_earth(sat_pos_tx_e, transit) - rx_pos_e, axis=1)
        transit = rng / SPEED_OF_LIGHT_MPS
    return rng, transit


@dataclass(frozen=True)
class Site:
    """A receiver position with what every satellite's geometry needs (computed once)."""

    pos_e: FloatArray
    lat_rad: float
    lon_rad: float
    height_m: float
    dcm_e_l: FloatArray
    near_centre: bool

    @classmethod
    def at(cls, pos_e: FloatArray) -> Site:
        pos = np.asarray(pos_e, dtype=np.float64)
        if float(np.linalg.norm(pos)) < _NEAR_CENTRE_M:
            return cls(pos, math.nan, math.nan, math.nan, np.eye(3), True)
        lat, lon, h = earth.ecef_to_geodetic(pos)
        return cls(pos, lat, lon, h, earth.dcm_e_l(lat, lon), False)


def look_angles(site: Site, sat_pos_e: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`propagation.elevation_azimuth` for every row: (elevations, azimuths) in rad."""
    n = len(sat_pos_e)
    if site.near_centre:
        return np.full(n, math.pi / 2), np.zeros(n)
    los_l = (sat_pos_e - site.pos_e) @ site.dcm_e_l
    east, north, up = los_l[:, 0], los_l[:, 1], los_l[:, 2]
    el = np.arctan2(up, np.hypot(east, north))
    az = np.arctan2(east, north) % (2 * math.pi)
    return el, az


def _marini(sin_el: FloatArray, a: float, b: float, c: float) -> FloatArray:
    return (1.0 + a / (1.0 + b / (1.0 + c))) / (sin_el + a / (sin_el + b / (sin_el + c)))


_NMF_TABLE = np.vstack([_NMF_HYDRO_AVG, _NMF_HYDRO_AMP, _NMF_WET])


def _nmf_coefficients(abs_lat_deg: float) -> FloatArray:
    """The nine Niell coefficients at a latitude: np.interp's formula applied to all rows at once."""
    xp = _NMF_LATITUDES_DEG
    if abs_lat_deg <= xp[0]:
        return np.asarray(_NMF_TABLE[:, 0], dtype=np.float64)
    if abs_lat_deg >= xp[-1]:
        return np.asarray(_NMF_TABLE[:, -1], dtype=np.float64)
    j = int(np.searchsorted(xp, abs_lat_deg, side="right")) - 1
    slope = (_NMF_TABLE[:, j + 1] - _NMF_TABLE[:, j]) / (xp[j + 1] - xp[j])
    return np.asarray(slope * (abs_lat_deg - xp[j]) + _NMF_TABLE[:, j], dtype=np.float64)


def niell_mappings(lat_rad: float, height_m: float, elevation_rad: FloatArray,
                   day_of_year: float) -> tuple[FloatArray, FloatArray]:
    """:func:`propagation.niell_mapping` for every elevation (one site, one day)."""
    lat_deg = math.degrees(lat_rad)
    season = (day_of_year - _NMF_DOY_PHASE) / 365.25 + (0.5 if lat_deg < 0.0 else 0.0)
    cos_season = math.cos(2.0 * math.pi * season)
    coeffs = _nmf_coefficients(abs(lat_deg))
    hydro = (coeffs[0:3] - coeffs[3:6] * cos_season).tolist()
    wet = coeffs[6:9].tolist()
    positive = elevation_rad > 0.0
    sin_el = np.where(positive, np.sin(elevation_rad), 1.0)
    height_corr = (1.0 / sin_el - _marini(sin_el, *_NMF_HEIGHT)) * height_m / 1.0e3
    m_h = np.where(positive, _marini(sin_el, *hydro) + height_corr, 0.0)
    m_w = np.where(positive, _marini(sin_el, *wet), 0.0)
    return m_h, m_w


def tropo_delays(lat_rad: float, height_m: float, elevation_rad: FloatArray, day_of_yr: float,
                 atmosphere: StandardAtmosphere, mapping: str = "niell") -> FloatArray:
    """:func:`propagation.tropo_delay_m` for every elevation (one site, one day)."""
    zhd, zwd = saastamoinen_zenith_delays_m(lat_rad, height_m, atmosphere)
    positive = elevation_rad > 0.0
    if mapping == "niell":
        m_h, m_w = niell_mappings(lat_rad, height_m, elevation_rad, day_of_yr)
    elif mapping == "cosecant":
        m_h = m_w = 1.0 / np.where(positive, np.sin(elevation_rad), 1.0)
    else:
        raise NavError(f"unknown tropospheric mapping {mapping!r}; allowed: niell, cosecant")
    return np.where(positive, zhd * m_h + zwd * m_w, 0.0)


def tropo_delays_with_height_rate(lat_rad: float, height_m: float, elevation_rad: FloatArray,
                                  day_of_yr: float, atmosphere: StandardAtmosphere,
                                  step_m: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """(:func:`tropo_delays` with Niell mapping, its derivative with height by a central difference
    over +-``step_m``) at fixed latitude and elevations: a step along the ellipsoid normal keeps the
    geodetic latitude, so the three evaluations share everything but the height."""
    positive = elevation_rad > 0.0
    sin_el = np.where(positive, np.sin(elevation_rad), 1.0)
    lat_deg = math.degrees(lat_rad)
    season = (day_of_yr - _NMF_DOY_PHASE) / 365.25 + (0.5 if lat_deg < 0.0 else 0.0)
    coeffs = _nmf_coefficients(abs(lat_deg))
    hydro = (coeffs[0:3] - coeffs[3:6] * math.cos(2.0 * math.pi * season)).tolist()
    m_h0 = _marini(sin_el, *hydro)
    m_w = _marini(sin_el, *coeffs[6:9].tolist())
    corr_per_km = 1.0 / sin_el - _marini(sin_el, *_NMF_HEIGHT)
    out = []
    for h in (height_m, height_m + step_m, height_m - step_m):
        zhd, zwd = saastamoinen_zenith_delays_m(lat_rad, h, atmosphere)
        out.append(np.where(positive, zhd * (m_h0 + corr_per_km * h / 1.0e3) + zwd * m_w, 0.0))
    return out[0], (out[1] - out[2]) / (2.0 * step_m)


def klobuchar_delays(coeffs: KlobucharCoefficients, lat_rad: float, lon_rad: float,
                     elevation_rad: FloatArray, azimuth_rad: FloatArray, tow_s: float) -> FloatArray:
    """:func:`propagation.klobuchar_delay_m` for every satellite (``tow_s``: GPS seconds of week)."""
    el_sc = elevation_rad / math.pi
    psi = 0.0137 / (el_sc + 0.11) - 0.022
    phi_i = np.clip(lat_rad / math.pi + psi * np.cos(azimuth_rad), -0.416, 0.416)
    lam_i = lon_rad / math.pi + psi * np.sin(azimuth_rad) / np.cos(phi_i * math.pi)
    phi_m = phi_i + 0.064 * np.cos((lam_i - 1.617) * math.pi)
    local_t = (4.32e4 * lam_i + tow_s) % 86400.0
    slant = 1.0 + 16.0 * (0.53 - el_sc) ** 3
    al, be = coeffs.alpha, coeffs.beta
    amp = al[0] + al[1] * phi_m + al[2] * phi_m**2 + al[3] * phi_m**3
    per = be[0] + be[1] * phi_m + be[2] * phi_m**2 + be[3] * phi_m**3
    amp = np.maximum(amp, 0.0)
    per = np.maximum(per, 72000.0)
    x = 2.0 * math.pi * (local_t - 50400.0) / per
    night = 5.0e-9
    delay_s = np.where(np.abs(x) < 1.57, slant * (night + amp * (1.0 - x * x / 2.0 + x**4 / 24.0)),
                       slant * night)
    return np.where(elevation_rad > 0.0, SPEED_OF_LIGHT_MPS * delay_s, 0.0)


IONOSPHERE_SHELL_HEIGHT_M = 350.0e3        # Klobuchar's shell (IS-GPS-200 figure 20-4)


def pierce_point_distances_m(lat_rad: float, lon_rad: float, elevation_rad: FloatArray,
                             azimuth_rad: FloatArray) -> FloatArray:
    """(n, n) distances between the ionospheric pierce points of n satellites on Klobuchar's
    350 km shell (its earth-centred angle approximation, IS-GPS-200 figure 20-4)."""
    el_sc = np.maximum(elevation_rad, 0.0) / math.pi
    psi = 0.0137 / (el_sc + 0.11) - 0.022                              # semicircles
    phi = np.clip(lat_rad / math.pi + psi * np.cos(azimuth_rad), -0.416, 0.416) * math.pi
    lam = lon_rad + psi * np.sin(azimuth_rad) / np.cos(phi) * math.pi
    dphi = phi[:, None] - phi[None, :]
    dlam = lam[:, None] - lam[None, :]
    hav = np.sin(dphi / 2) ** 2 + np.cos(phi)[:, None] * np.cos(phi)[None, :] * np.sin(dlam / 2) ** 2
    angle = 2.0 * np.arcsin(np.sqrt(np.clip(hav, 0.0, 1.0)))
    return np.asarray(angle * (earth.A_M + IONOSPHERE_SHELL_HEIGHT_M), dtype=np.float64)


def klobuchar_obliquity(elevation_rad: FloatArray) -> FloatArray:
    """Slant/vertical factor of the ionospheric delay, F = 1 + 16 (0.53 - E)^3 with E the elevation
    in semicircles (IS-GPS-200 figure 20-4)."""
    return np.asarray(1.0 + 16.0 * (0.53 - np.maximum(elevation_rad, 0.0) / math.pi) ** 3, dtype=np.float64)


def elevation_sigmas(elevation_rad: FloatArray, floor: float, elevation_term: float) -> FloatArray:
    """:func:`propagation.elevation_sigma` for every elevation."""
    sin_el = np.maximum(np.sin(elevation_rad), 1.0e-3)
    return np.hypot(floor, elevation_term / sin_el)


def pseudorange_noise_variances(el: FloatArray, cn0_dbhz: FloatArray, floor_m: float, elevation_m: float,
                                cn0_sigma_m: float, cn0_reference_dbhz: float) -> FloatArray:
    """Variances (m^2) of one receiver's own pseudorange errors (noise and multipath) of n signals:
    a^2 + (b / sin el)^2 from the elevation, plus, with C/N0 weighting, c^2 10^((C0 - C/N0) / 10):
    the thermal noise of a delay-lock loop grows as 1 / (C/N0) in linear units (Kaplan &
    Hegarty 2017, eq. 8.27; the sigma-epsilon model of Hartinger & Brunner 1999), and reflected or
    diffracted signals arrive weakened. c is the receiver type's sigma at C0 (config/gnss.yaml);
    a signal without C/N0 gets c^2. SPP and the double differences (each receiver) share it."""
    var = elevation_sigmas(el, floor_m, elevation_m) ** 2
    if cn0_sigma_m > 0.0:
        cn0 = np.where(np.isfinite(cn0_dbhz), cn0_dbhz, cn0_reference_dbhz)
        var = var + cn0_sigma_m ** 2 * 10.0 ** ((cn0_reference_dbhz - cn0) / 10.0)
    return np.asarray(var, dtype=np.float64)


# --- observation models --------------------------------------------------------------------------

def _rotation_rate_terms(sat_pos_tx_e: FloatArray, transit_s: FloatArray) -> FloatArray:
    angle = GPS_OMEGA_E_RADPS * transit_s
    c, s = np.cos(angle), np.sin(angle)
    x, y = sat_pos_tx_e[:, 0], sat_pos_tx_e[:, 1]
    return GPS_OMEGA_E_RADPS * np.stack([-s * x + c * y, -c * x - s * y, np.zeros_like(x)], axis=1)


@dataclass(frozen=True)
class RangeGeometry:
    """Geometry of fixed transmissions seen from one receiver position (one row per satellite)."""

    range_m: FloatArray
    transit_s: FloatArray
    sat_pos_e: FloatArray        # at transmission, rotated into the frame of reception
    unit_e: FloatArray           # receiver -> satellite
    grad_e: FloatArray           # d range / d rx position (light-time factor included)


def geometric_ranges(sat_pos_tx_e: FloatArray, rx_pos_e: FloatArray) -> RangeGeometry:
    """:func:`observables.geometric_range` for every row (transmission positions fixed)."""
    rng, transit = sagnac_ranges(sat_pos_tx_e, rx_pos_e)
    sat = rotate_earth(sat_pos_tx_e, transit)
    u = (sat - rx_pos_e) / rng[:, None]
    q = _rotation_rate_terms(sat_pos_tx_e, transit)
    grad = -u / (1.0 - np.einsum("ij,ij->i", u, q) / SPEED_OF_LIGHT_MPS)[:, None]
    return RangeGeometry(rng, transit, sat, u, grad)


def range_rates(sat_pos_tx_e: FloatArray, sat_vel_tx_e: FloatArray, rx_pos_e: FloatArray,
                rx_vel_e: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`observables.range_rate` for every row: (rates, d/d rx position, d/d rx velocity)."""
    rng, transit = sagnac_ranges(sat_pos_tx_e, rx_pos_e)
    sat_pos = rotate_earth(sat_pos_tx_e, transit)
    sat_vel = rotate_earth(sat_vel_tx_e, transit)
    u = (sat_pos - rx_pos_e) / rng[:, None]
    w = _rotation_rate_terms(sat_pos_tx_e, transit) - sat_vel
    rel_vel = sat_vel - rx_vel_e
    num = np.einsum("ij,ij->i", u, rel_vel)
    uw = np.einsum("ij,ij->i", u, w)
    den = 1.0 - uw / SPEED_OF_LIGHT_MPS
    rate = num / den
    d_num = -(rel_vel - u * num[:, None]) / rng[:, None]
    d_den = (w - u * uw[:, None]) / (SPEED_OF_LIGHT_MPS * rng)[:, None]
    d_pos = (d_num * den[:, None] - num[:, None] * d_den) / (den**2)[:, None]
    d_vel = -u / den[:, None]
    return rate, d_pos, d_vel


# --- transmissions of one receiver epoch ---------------------------------------------------------

@dataclass(frozen=True)
class Transmissions:
    """The satellites one receiver epoch observed, at their transmission instants.

    ``states`` are in the ECEF frame of each transmission (not rotated); ``keys`` name the rows
    (satellite keys of the caller).
    """

    keys: tuple[str, ...]
    states: SatelliteStates
    ura_m: FloatArray

    def __len__(self) -> int:
        return len(self.keys)

    def take(self, rows: npt.NDArray[np.intp] | Sequence[int]) -> Transmissions:
        idx = np.asarray(rows, dtype=np.intp)
        s = self.states
        return Transmissions(tuple(self.keys[i] for i in idx),
                             SatelliteStates(s.gps_ns[idx], s.pos_e[idx], s.vel_e[idx], s.clock_bias_s[idx],
                                             s.clock_drift_sps[idx]),
                             self.ura_m[idx])


PSEUDORANGE_MIN_M = 1.0e7
PSEUDORANGE_MAX_M = 1.0e8


def pseudorange_plausible(pseudorange_m: float) -> bool:
    """The range :func:`propagation.path_from_pseudorange` accepts."""
    return math.isfinite(pseudorange_m) and PSEUDORANGE_MIN_M < pseudorange_m < PSEUDORANGE_MAX_M


def transmissions_from_pseudoranges(keys: Sequence[str], ephemerides: Sequence[Ephemeris],
                                    rx_tag_ns: int | IntArray,
                                    pseudoranges_m: Sequence[float]) -> Transmissions:
    """:func:`propagation.path_from_pseudorange` for every satellite (transmission part only):
    t_sv = tag - P / c, then GPS time of transmission from the satellite clock. ``rx_tag_ns``: the
    receiver time tag (one, or one per row). Pseudoranges must be plausible
    (:func:`pseudorange_plausible`)."""
    orb = OrbitArrays.from_ephemerides(ephemerides)
    travel_ns = np.array([round(p / SPEED_OF_LIGHT_MPS * NS_PER_S) for p in pseudoranges_m], dtype=np.int64)
    tx_ns, ek = transmission_times(orb, rx_tag_ns - travel_ns)
    return Transmissions(tuple(keys), satellite_states(orb, tx_ns, start_rad=ek), orb.ura_m)
