"""Compiled fast path of :func:`insgps_ros.nav.strapdown.integrate` (numba).

Why: the numpy reference :func:`insgps_ros.nav.strapdown.step` costs about 0.3-0.5 ms per step
(small-array numpy calls, the iterative geodetic conversion for gravity), i.e. 80-120 s per hour of
64 Hz data; the target is the whole chain in < 10 s per hour. This module repeats the same
equations, in the same order, on scalars compiled by numba (about 1 µs per step, measured in
benchmarks/bench_ins.py). tests/nav/test_strapdown.py holds it to the reference.

Frames and units as in :mod:`insgps_ros.nav.strapdown`. When numba cannot be imported,
``AVAILABLE`` is False and the caller falls back to the reference path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth

FloatArray = npt.NDArray[np.float64]

Fn = TypeVar("Fn", bound=Callable[..., Any])

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; the fallback keeps nav importable
    AVAILABLE = False
else:
    AVAILABLE = True


def _jit(fn: Fn) -> Fn:
    """numba.njit (compiled on first call, cached on disk); identity without numba.

    No fastmath: the compiled code keeps IEEE semantics and the reference's operation order.
    """
    if not AVAILABLE:
        return fn
    return cast(Fn, numba.njit(cache=True)(fn))

A = earth.A_M
E2 = earth.E2
B = earth.B_M
FLAT = earth.F
M_GRAV = earth.M_GRAV
GAMMA_E = earth.GAMMA_E_MPS2
SOM_K = earth.SOMIGLIANA_K
NORTH_K = earth.NORTH_GRAVITY_COEF_PER_S2
W_IE = earth.OMEGA_IE_RADPS


@_jit
def _gravity_e(x: float, y: float, z: float, out: FloatArray) -> None:
    """normal_gravity_e (earth.py) on scalars: same geodetic iteration, same gravity formula."""
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    if p < 1e-9:
        lat = math.copysign(math.pi / 2, z)
        h = abs(z) - B
    else:
        lat = math.atan2(z, p * (1.0 - E2))
        for _ in range(10):
            slat = math.sin(lat)
            n = A / math.sqrt(1.0 - E2 * slat * slat)
            h = p / math.cos(lat) - n
            new_lat = math.atan2(z, p * (1.0 - E2 * n / (n + h)))
            if abs(new_lat - lat) < 1e-14:
                lat = new_lat
                break
            lat = new_lat
        slat = math.sin(lat)
        h = p * math.cos(lat) + z * slat - A * math.sqrt(1.0 - E2 * slat * slat)
    slat, clat = math.sin(lat), math.cos(lat)
    slon, clon = math.sin(lon), math.cos(lon)
    s2 = slat * slat
    g0 = GAMMA_E * (1.0 + SOM_K * s2) / math.sqrt(1.0 - E2 * s2)
    g = g0 * (1.0 - 2.0 / A * (1.0 + FLAT + M_GRAV - 2.0 * FLAT * s2) * h + 3.0 * h * h / (A * A))
    gn = -NORTH_K * h * math.sin(2.0 * lat)
    gu = -g
    # C_l^e @ [0, gn, gu]
    out[0] = -slat * clon * gn + clat * clon * gu
    out[1] = -slat * slon * gn + clat * slon * gu
    out[2] = clat * gn + slat * gu


@_jit
def _rot_coeffs(theta2: float) -> tuple[float, float]:
    """strapdown.rotation_integral_coeffs on scalars."""
    if theta2 < 2.5e-3:
        return (0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0,
                1.0 / 6.0 - theta2 / 120.0 + theta2 * theta2 / 5040.0)
    t = math.sqrt(theta2)
    return (1.0 - math.cos(t)) / theta2, (t - math.sin(t)) / (theta2 * t)


@_jit
def _rotvec_quat(vx: float, vy: float, vz: float, out: FloatArray) -> None:
    """rotvec_to_quat (attitude.py) on scalars, same small-angle series."""
    angle = math.sqrt(vx * vx + vy * vy + vz * vz)
    half = 0.5 * angle
    if angle < 1e-4:
        a2 = angle * angle
        k = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    else:
        k = math.sin(half) / angle
    out[0] = math.cos(half)
    out[1] = k * vx
    out[2] = k * vy
    out[3] = k * vz


@_jit
def _qmul(p: FloatArray, q: FloatArray, out: FloatArray) -> None:
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    out[0] = pw * qw - px * qx - py * qy - pz * qz
    out[1] = pw * qx + px * qw + py * qz - pz * qy
    out[2] = pw * qy - px * qz + py * qw + pz * qx
    out[3] = pw * qz + px * qy - py * qx + pz * qw


@_jit
def _run(pos0: FloatArray, vel0: FloatArray, q0: FloatArray, prev_w0: FloatArray, prev_f0: FloatArray,
         omega: FloatArray, f: FloatArray, dt_steps: FloatArray, coning: bool,
         pos_out: FloatArray, vel_out: FloatArray, q_out: FloatArray) -> None:
    """The loop of :func:`insgps_ros.nav.strapdown.step` over rows; step k lasts dt_steps[k] s."""
    n = omega.shape[0]
    pos = pos0.copy()
    vel = vel0.copy()
    q = q0.copy()
    pw = prev_w0.copy()
    pf = prev_f0.copy()
    qe = np.empty(4)
    qb = np.empty(4)
    tmp = np.empty(4)
    g = np.empty(3)
    c = np.empty((3, 3))
    last_dt = -1.0
    for k in range(n):
        dt = dt_steps[k]
        if dt != last_dt:
            _rotvec_quat(0.0, 0.0, -W_IE * dt, qe)
            last_dt = dt
        tx, ty, tz = omega[k, 0] * dt, omega[k, 1] * dt, omega[k, 2] * dt
        vx, vy, vz = f[k, 0] * dt, f[k, 1] * dt, f[k, 2] * dt
        if coning:
            ptx, pty, ptz = pw[0] * dt, pw[1] * dt, pw[2] * dt
            pvx, pvy, pvz = pf[0] * dt, pf[1] * dt, pf[2] * dt
            cx = tx + (pty * tz - ptz * ty) / 12.0
            cy = ty + (ptz * tx - ptx * tz) / 12.0
            cz = tz + (ptx * ty - pty * tx) / 12.0
            sx = ((pty * vz - ptz * vy) + (pvy * tz - pvz * ty)) / 12.0
            sy = ((ptz * vx - ptx * vz) + (pvz * tx - pvx * tz)) / 12.0
            sz = ((ptx * vy - pty * vx) + (pvx * ty - pvy * tx)) / 12.0
        else:
            cx, cy, cz = tx, ty, tz
            sx, sy, sz = 0.0, 0.0, 0.0
        w, x, y, z = q[0], q[1], q[2], q[3]
        c[0, 0] = w * w + x * x - y * y - z * z
        c[0, 1] = 2.0 * (x * y - w * z)
        c[0, 2] = 2.0 * (x * z + w * y)
        c[1, 0] = 2.0 * (x * y + w * z)
        c[1, 1] = w * w - x * x + y * y - z * z
        c[1, 2] = 2.0 * (y * z - w * x)
        c[2, 0] = 2.0 * (x * z - w * y)
        c[2, 1] = 2.0 * (y * z + w * x)
        c[2, 2] = w * w - x * x - y * y + z * z
        # dtheta_eb = dtheta' - C_e^b omega_ie^e dt (omega_ie^e = [0, 0, W_IE])
        ex = cx - c[2, 0] * W_IE * dt
        ey = cy - c[2, 1] * W_IE * dt
        ez = cz - c[2, 2] * W_IE * dt
        ca, cb = _rot_coeffs(ex * ex + ey * ey + ez * ez)
        rx = ey * vz - ez * vy
        ry = ez * vx - ex * vz
        rz = ex * vy - ey * vx
        ux = vx + ca * rx + cb * (ey * rz - ez * ry) + sx
        uy = vy + ca * ry + cb * (ez * rx - ex * rz) + sy
        uz = vz + ca * rz + cb * (ex * ry - ey * rx) + sz
        dvx = c[0, 0] * ux + c[0, 1] * uy + c[0, 2] * uz
        dvy = c[1, 0] * ux + c[1, 1] * uy + c[1, 2] * uz
        dvz = c[2, 0] * ux + c[2, 1] * uy + c[2, 2] * uz
        _gravity_e(pos[0] + 0.5 * vel[0] * dt, pos[1] + 0.5 * vel[1] * dt, pos[2] + 0.5 * vel[2] * dt, g)
        # Coriolis: 2 omega_ie × v = 2 W [-v_y, v_x, 0] (no z component, so no z midpoint needed)
        mx = vel[0] + 0.5 * (dvx + (g[0] + 2.0 * W_IE * vel[1]) * dt)
        my = vel[1] + 0.5 * (dvy + (g[1] - 2.0 * W_IE * vel[0]) * dt)
        nvx = vel[0] + dvx + (g[0] + 2.0 * W_IE * my) * dt
        nvy = vel[1] + dvy + (g[1] - 2.0 * W_IE * mx) * dt
        nvz = vel[2] + dvz + g[2] * dt
        pos[0] = pos[0] + 0.5 * (vel[0] + nvx) * dt
        pos[1] = pos[1] + 0.5 * (vel[1] + nvy) * dt
        pos[2] = pos[2] + 0.5 * (vel[2] + nvz) * dt
        vel[0], vel[1], vel[2] = nvx, nvy, nvz
        _qmul(qe, q, tmp)
        _rotvec_quat(cx, cy, cz, qb)
        _qmul(tmp, qb, q)
        norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        sign = -1.0 if q[0] < 0.0 else 1.0
        for i in range(4):
            q[i] = sign * q[i] / norm
        pw[0], pw[1], pw[2] = omega[k, 0], omega[k, 1], omega[k, 2]
        pf[0], pf[1], pf[2] = f[k, 0], f[k, 1], f[k, 2]
        for i in range(3):
            pos_out[k, i] = pos[i]
            vel_out[k, i] = vel[i]
        for i in range(4):
            q_out[k, i] = q[i]


def run(pos_e: FloatArray, vel_e: FloatArray, q_e_b: FloatArray, prev_omega: FloatArray,
        prev_f: FloatArray, omega: FloatArray, f: FloatArray, dt_s: float,
        coning: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Integrate rows of interval-mean rates; returns (pos_e, vel_e, q_e_b) after each step."""
    n = len(omega)
    pos_out = np.empty((n, 3))
    vel_out = np.empty((n, 3))
    q_out = np.empty((n, 4))
    _run(np.asarray(pos_e, dtype=np.float64), np.asarray(vel_e, dtype=np.float64),
              np.asarray(q_e_b, dtype=np.float64), np.asarray(prev_omega, dtype=np.float64),
              np.asarray(prev_f, dtype=np.float64), omega, f, np.full(n, float(dt_s)), bool(coning),
              pos_out, vel_out, q_out)
    return pos_out, vel_out, q_out


def run_steps(pos_e: FloatArray, vel_e: FloatArray, q_e_b: FloatArray, prev_omega: FloatArray,
              prev_f: FloatArray, omega: FloatArray, f: FloatArray, dt_s: FloatArray,
              coning: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Like :func:`run` with a length per step (s): partial first/last intervals, e.g. to reach a
    GPS epoch between two 64 Hz rows. Same arithmetic as :func:`insgps_ros.nav.strapdown.step`."""
    omega = np.ascontiguousarray(omega, dtype=np.float64).reshape(-1, 3)
    f = np.ascontiguousarray(f, dtype=np.float64).reshape(-1, 3)
    dt = np.ascontiguousarray(dt_s, dtype=np.float64).reshape(-1)
    n = len(omega)
    pos_out = np.empty((n, 3))
    vel_out = np.empty((n, 3))
    q_out = np.empty((n, 4))
    _run(np.asarray(pos_e, dtype=np.float64), np.asarray(vel_e, dtype=np.float64),
         np.asarray(q_e_b, dtype=np.float64), np.asarray(prev_omega, dtype=np.float64),
         np.asarray(prev_f, dtype=np.float64), omega, f, dt, bool(coning), pos_out, vel_out, q_out)
    return pos_out, vel_out, q_out
