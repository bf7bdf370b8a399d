"""WGS-84 Earth model: constants, geodetic <-> ECEF, local-level rotation, normal gravity.

Gravity follows ../shared/DESIGN.md: Somigliana's formula on the ellipsoid with the second-order
height correction of NIMA TR8350.2 eq. 4-3,
    g(h) = g0 [1 - 2/a (1 + f + m - 2 f sin^2(lat)) h + 3 h^2 / a^2],
plus the north component -8.08e-9 h sin(2 lat) m/s^2 (Groves 2013, eq. 2.140).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# WGS-84 defining parameters (NIMA TR8350.2, table 3.1) and derived constants (table 3.3).
A_M = 6_378_137.0                      # semi-major axis
F = 1.0 / 298.257223563                # flattening
OMEGA_IE_RADPS = 7.292115e-5           # Earth rotation rate
GM_M3PS2 = 3.986004418e14              # gravitational constant (incl. atmosphere)
B_M = A_M * (1.0 - F)                  # semi-minor axis
E2 = F * (2.0 - F)                     # first eccentricity squared
EP2 = E2 / (1.0 - E2)                  # second eccentricity squared
GAMMA_E_MPS2 = 9.7803253359            # normal gravity at the equator
GAMMA_P_MPS2 = 9.8321849378            # normal gravity at the pole
SOMIGLIANA_K = (B_M * GAMMA_P_MPS2) / (A_M * GAMMA_E_MPS2) - 1.0
M_GRAV = OMEGA_IE_RADPS**2 * A_M**2 * B_M / GM_M3PS2
NORTH_GRAVITY_COEF_PER_S2 = 8.08e-9    # Groves 2013, eq. 2.140
OMEGA_IE_E = np.array([0.0, 0.0, OMEGA_IE_RADPS])


def geodetic_to_ecef(lat_rad: float, lon_rad: float, height_m: float) -> FloatArray:
    """Geodetic latitude, longitude, ellipsoidal height -> ECEF position (m)."""
    slat, clat = np.sin(lat_rad), np.cos(lat_rad)
    n = A_M / np.sqrt(1.0 - E2 * slat * slat)
    return np.array([
        (n + height_m) * clat * np.cos(lon_rad),
        (n + height_m) * clat * np.sin(lon_rad),
        (n * (1.0 - E2) + height_m) * slat,
    ])


def ecef_to_geodetic(pos_e: FloatArray) -> tuple[float, float, float]:
    """ECEF position (m) -> (lat_rad, lon_rad, height_m); iterative, converged to < 1e-12 rad."""
    x, y, z = float(pos_e[0]), float(pos_e[1]), float(pos_e[2])
    lon = float(np.arctan2(y, x))
    p = float(np.hypot(x, y))
    if p < 1e-9:  # on the polar axis
        lat = float(np.copysign(np.pi / 2, z))
        return lat, lon, abs(z) - B_M
    # Bowring's initial value then Newton-like fixed point iterations
    lat = float(np.arctan2(z, p * (1.0 - E2)))
    h = 0.0
    for _ in range(10):
        slat = np.sin(lat)
        n = A_M / np.sqrt(1.0 - E2 * slat * slat)
        h = p / np.cos(lat) - n
        new_lat = float(np.arctan2(z, p * (1.0 - E2 * n / (n + h))))
        if abs(new_lat - lat) < 1e-14:
            lat = new_lat
            break
        lat = new_lat
    slat = np.sin(lat)
    n = A_M / np.sqrt(1.0 - E2 * slat * slat)
    # height formula valid at all latitudes
    h = p * np.cos(lat) + z * slat - A_M * np.sqrt(1.0 - E2 * slat * slat)
    return lat, lon, float(h)


def dcm_e_l(lat_rad: float, lon_rad: float) -> FloatArray:
    """C_l^e: rotates local-level ENU vectors into ECEF."""
    slat, clat = np.sin(lat_rad), np.cos(lat_rad)
    slon, clon = np.sin(lon_rad), np.cos(lon_rad)
    return np.array([
        [-slon, -slat * clon, clat * clon],
        [clon, -slat * slon, clat * slon],
        [0.0, clat, slat],
    ])


def radii_of_curvature(lat_rad: float) -> tuple[float, float]:
    """(meridian radius M, prime-vertical radius N) in metres."""
    s2 = np.sin(lat_rad) ** 2
    w = np.sqrt(1.0 - E2 * s2)
    return A_M * (1.0 - E2) / w**3, A_M / w


def normal_gravity_l(lat_rad: float, height_m: float) -> FloatArray:
    """Normal gravity vector in the local-level frame (ENU), m/s^2 (z component negative)."""
    s2 = np.sin(lat_rad) ** 2
    g0 = GAMMA_E_MPS2 * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - E2 * s2)
    g = g0 * (1.0 - 2.0 / A_M * (1.0 + F + M_GRAV - 2.0 * F * s2) * height_m
              + 3.0 * height_m**2 / A_M**2)
    g_north = -NORTH_GRAVITY_COEF_PER_S2 * height_m * np.sin(2.0 * lat_rad)
    return np.array([0.0, g_north, -g])


def normal_gravity_e(pos_e: FloatArray) -> FloatArray:
    """Normal gravity vector (gravitation plus centrifugal) in ECEF at pos_e, m/s^2."""
    lat, lon, h = ecef_to_geodetic(pos_e)
    return dcm_e_l(lat, lon) @ normal_gravity_l(lat, h)


# --- Added for the inertial core (issue 3): rates and vectorized forms. ---------------------------

def omega_ie_l(lat_rad: float) -> FloatArray:
    """Earth rotation rate resolved in the local level frame (ENU), rad/s."""
    return np.array([0.0, OMEGA_IE_RADPS * np.cos(lat_rad), OMEGA_IE_RADPS * np.sin(lat_rad)])


def transport_rate_l(lat_rad: float, height_m: float, vel_l: FloatArray) -> FloatArray:
    """omega_el^l: rotation rate of the ENU frame relative to e while moving at vel_l (ENU, m/s), rad/s.

    [-v_N/(M+h), v_E/(N+h), v_E tan(lat)/(N+h)] (e.g. Groves 2013, eq. 5.44, in ENU axes).
    """
    m, n = radii_of_curvature(lat_rad)
    return np.array([-vel_l[1] / (m + height_m), vel_l[0] / (n + height_m),
                     vel_l[0] * np.tan(lat_rad) / (n + height_m)])


def normal_gravity_l_array(lat_rad: FloatArray, height_m: FloatArray) -> FloatArray:
    """normal_gravity_l for arrays of latitude and height: (..., 3) ENU, m/s^2 (same formula)."""
    lat = np.asarray(lat_rad, dtype=np.float64)
    h = np.asarray(height_m, dtype=np.float64)
    s2 = np.sin(lat) ** 2
    g0 = GAMMA_E_MPS2 * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - E2 * s2)
    g = g0 * (1.0 - 2.0 / A_M * (1.0 + F + M_GRAV - 2.0 * F * s2) * h + 3.0 * h**2 / A_M**2)
    g_north = -NORTH_GRAVITY_COEF_PER_S2 * h * np.sin(2.0 * lat)
    return np.stack(np.broadcast_arrays(np.zeros_like(g), g_north, -g), axis=-1)


def dcm_e_l_array(lat_rad: FloatArray, lon_rad: FloatArray) -> FloatArray:
    """dcm_e_l for arrays: (..., 3, 3) C_l^e."""
    lat = np.asarray(lat_rad, dtype=np.float64)
    lon = np.asarray(lon_rad, dtype=np.float64)
    slat, clat, slon, clon = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    out = np.empty((*np.broadcast(lat, lon).shape, 3, 3))
    out[..., 0, 0] = -slon
    out[..., 0, 1] = -slat * clon
    out[..., 0, 2] = clat * clon
    out[..., 1, 0] = clon
    out[..., 1, 1] = -slat * slon
    out[..., 1, 2] = clat * slon
    out[..., 2, 0] = 0.0
    out[..., 2, 1] = clat
    out[..., 2, 2] = slat
    return out


def geodetic_to_ecef_array(lat_rad: FloatArray, lon_rad: FloatArray, height_m: FloatArray) -> FloatArray:
    """geodetic_to_ecef for arrays: (..., 3) ECEF, m."""
    lat = np.asarray(lat_rad, dtype=np.float64)
    lon = np.asarray(lon_rad, dtype=np.float64)
    h = np.asarray(height_m, dtype=np.float64)
    slat, clat = np.sin(lat), np.cos(lat)
    n = A_M / np.sqrt(1.0 - E2 * slat * slat)
    return np.stack([(n + h) * clat * np.cos(lon), (n + h) * clat * np.sin(lon),
                     (n * (1.0 - E2) + h) * slat], axis=-1)


def ecef_to_geodetic_array(pos_e: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ecef_to_geodetic for (..., 3) arrays off the polar axis; same iteration, fixed 6 rounds.

    Six rounds of the fixed point converge to < 1e-14 rad for heights below 1000 km.
    """
    p_e = np.asarray(pos_e, dtype=np.float64)
    x, y, z = p_e[..., 0], p_e[..., 1], p_e[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - E2))
    for _ in range(6):
        slat = np.sin(lat)
        n = A_M / np.sqrt(1.0 - E2 * slat * slat)
        h = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1.0 - E2 * n / (n + h)))
    slat = np.sin(lat)
    h = p * np.cos(lat) + z * slat - A_M * np.sqrt(1.0 - E2 * slat * slat)
    return lat, lon, h
