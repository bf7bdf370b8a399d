"""Compiled (numba) :func:`insgps_ros.nav.filter.error_model.propagate`: same steps, same arithmetic.

Why: 64 Hz covariance propagation in numpy costs ~60 us per step (small-matrix calls), 7 s per
30 minutes; compiled it is a few us. The tests hold it to the reference to 1e-12 relative.
Without numba ``AVAILABLE`` is False and callers use the reference.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.config import FilterConfig

FloatArray = npt.NDArray[np.float64]
Fn = TypeVar("Fn", bound=Callable[..., Any])

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency
    AVAILABLE = False
else:
    AVAILABLE = True


def _jit(fn: Fn) -> Fn:
    if not AVAILABLE:
        return fn
    return cast(Fn, numba.njit(cache=True)(fn))


N = ix.N_STATES
GM = earth.GM_M3PS2
W_IE = earth.OMEGA_IE_RADPS


@_jit
def _fill_f(
    pos: FloatArray,
    q: FloatArray,
    fb: FloatArray,
    inv_tau_g: float,
    inv_tau_a: float,
    f: FloatArray,
    c: FloatArray,
) -> None:
    """F of error_model.dynamics_matrix into ``f`` (zeroed here); C_b^e into ``c``."""
    for i in range(N):
        for j in range(N):
            f[i, j] = 0.0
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
    fe0 = c[0, 0] * fb[0] + c[0, 1] * fb[1] + c[0, 2] * fb[2]
    fe1 = c[1, 0] * fb[0] + c[1, 1] * fb[1] + c[1, 2] * fb[2]
    fe2 = c[2, 0] * fb[0] + c[2, 1] * fb[1] + c[2, 2] * fb[2]
    rn = math.sqrt(pos[0] * pos[0] + pos[1] * pos[1] + pos[2] * pos[2])
    k = GM / (rn * rn * rn)
    for i in range(3):
        f[i, 3 + i] = 1.0
        for j in range(3):
            uu = pos[i] * pos[j] / (rn * rn)
            f[3 + i, j] = -k * ((1.0 if i == j else 0.0) - 3.0 * uu)
            f[3 + i, 12 + j] = c[i, j]
            f[6 + i, 9 + j] = c[i, j]
        f[9 + i, 9 + i] = -inv_tau_g
        f[12 + i, 12 + i] = -inv_tau_a
    w2 = W_IE * W_IE
    f[3, 0] += w2
    f[4, 1] += w2
    # -2 Omega_ie (velocity) and -Omega_ie (attitude), Omega = [[0,-w,0],[w,0,0],[0,0,0]]
    f[3, 4] = 2.0 * W_IE
    f[4, 3] = -2.0 * W_IE
    f[6, 7] = W_IE
    f[7, 6] = -W_IE
    # -[f_e x]
    f[3, 7] = fe2
    f[3, 8] = -fe1
    f[4, 6] = -fe2
    f[4, 8] = fe0
    f[5, 6] = fe1
    f[5, 7] = -fe0
    f[15, 16] = 1.0


@_jit
def _run(
    pos_start: FloatArray,
    q_start: FloatArray,
    omega_b: FloatArray,
    f_b: FloatArray,
    dt_s: FloatArray,
    inv_tau_g: float,
    inv_tau_a: float,
    q_acc_psd: float,
    q_gyro_psd: float,
    q_gyro_scale: float,
    q_drift: float,
    q_bias: float,
    q_clk: float,
    q_clkd: float,
    phi: FloatArray,
    qm: FloatArray,
) -> None:
    f = np.empty((N, N))
    a = np.empty((N, N))
    tmp = np.empty((N, N))
    c = np.empty((3, 3))
    qc = np.zeros((N, N))
    for k in range(dt_s.shape[0]):
        dt = dt_s[k]
        _fill_f(pos_start[k], q_start[k], f_b[k], inv_tau_g, inv_tau_a, f, c)
        # a = F dt + (F dt)^2 / 2; Phi_k = I + a
        for i in range(N):
            for j in range(N):
                s = 0.0
                for m in range(N):
                    s += f[i, m] * f[m, j]
                a[i, j] = f[i, j] * dt + 0.5 * s * dt * dt
        # Qc: C C^T is the identity for a rotation, kept as computed for the same arithmetic;
        # the gyro PSD per body axis grows with its rotation rate (scale factor), C diag(g) C^T
        g0 = q_gyro_psd + q_gyro_scale * abs(omega_b[k, 0])
        g1 = q_gyro_psd + q_gyro_scale * abs(omega_b[k, 1])
        g2 = q_gyro_psd + q_gyro_scale * abs(omega_b[k, 2])
        for i in range(3):
            for j in range(3):
                cc = c[i, 0] * c[j, 0] + c[i, 1] * c[j, 1] + c[i, 2] * c[j, 2]
                qc[3 + i, 3 + j] = q_acc_psd * cc
                qc[6 + i, 6 + j] = c[i, 0] * c[j, 0] * g0 + c[i, 1] * c[j, 1] * g1 + c[i, 2] * c[j, 2] * g2
            qc[9 + i, 9 + i] = q_drift
            qc[12 + i, 12 + i] = q_bias
        qc[15, 15] = q_clk
        qc[16, 16] = q_clkd
        half = 0.5 * dt
        # qm <- (I + a)(qm + half qc)(I + a)^T + half qc
        for i in range(N):
            for j in range(N):
                qm[i, j] += half * qc[i, j]
        for i in range(N):  # tmp = (I + a) qm
            for j in range(N):
                s = qm[i, j]
                for m in range(N):
                    s += a[i, m] * qm[m, j]
                tmp[i, j] = s
        for i in range(N):  # qm = tmp (I + a)^T + half qc
            for j in range(N):
                s = tmp[i, j]
                for m in range(N):
                    s += tmp[i, m] * a[j, m]
                qm[i, j] = s + half * qc[i, j]
        for i in range(N):  # phi <- (I + a) phi
            for j in range(N):
                s = phi[i, j]
                for m in range(N):
                    s += a[i, m] * phi[m, j]
                tmp[i, j] = s
        for i in range(N):
            for j in range(N):
                phi[i, j] = tmp[i, j]


def propagate(
    pos_start: FloatArray,
    q_start: FloatArray,
    omega_ib_b: FloatArray,
    f_b: FloatArray,
    dt_s: FloatArray,
    config: FilterConfig,
    phi: FloatArray | None = None,
    q: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Compiled :func:`insgps_ros.nav.filter.error_model.propagate` (same arguments, same result)."""
    phi_acc = np.eye(N) if phi is None else np.array(phi, dtype=np.float64)
    q_acc = np.zeros((N, N)) if q is None else np.array(q, dtype=np.float64)
    if len(dt_s) == 0:
        return phi_acc, q_acc
    _run(
        np.ascontiguousarray(pos_start, dtype=np.float64),
        np.ascontiguousarray(q_start, dtype=np.float64),
        np.ascontiguousarray(omega_ib_b, dtype=np.float64),
        np.ascontiguousarray(f_b, dtype=np.float64),
        np.ascontiguousarray(dt_s, dtype=np.float64),
        1.0 / config.gyro_drift_time_constant_s,
        1.0 / config.accel_bias_time_constant_s,
        config.accel_noise_mps2_per_rthz**2,
        config.gyro_noise_radps_per_rthz**2,
        config.gyro_scale_psd_rad,
        2.0 * config.gyro_drift_sigma_radps**2 / config.gyro_drift_time_constant_s,
        2.0 * config.accel_bias_sigma_mps2**2 / config.accel_bias_time_constant_s,
        config.clock_bias_psd_m2ps,
        config.clock_drift_psd_m2ps3,
        phi_acc,
        q_acc,
    )
    return phi_acc, q_acc
