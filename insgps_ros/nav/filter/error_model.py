"""Error dynamics of the e-frame mechanization (thesis eqs. 5.8-5.13), transition matrix, process noise.

The thesis refers N11..N33 of eq. 5.13 to Schwarz & Wei (1995). Derived here for the error
state of :mod:`insgps_ros.nav.filter` (computed minus true; C_b^e(computed) = (I + [psi x]) C_b^e),
following Groves 2013, §14.2.3, eqs. 14.48-14.50 (ECEF-frame error equations), with the full
gravity gradient in place of Groves' radial-only term:

    dr'   = dv
    dv'   = G dr - 2 Omega_ie dv - [f_e x] psi + C_b^e b_b + C_b^e w_a
    psi'  = -Omega_ie psi + C_b^e d_b + C_b^e w_g
    d_b'  = -d_b / tau_g + w_d,        b_b' = -b_b / tau_a + w_b      (first-order Gauss-Markov)
    cdt'  = cdt_dot + w_c,             cdt_dot' = w_cd                 (receiver clock)

with f_e = C_b^e f_b (the specific force the mechanization uses), Omega_ie = [omega_ie^e x] and the
gradient of the e-frame gravity (gravitation plus centrifugal) of a point-mass Earth:

    G = d g_e / d r_e = -(GM / r^3) (I - 3 u u^T) + omega_ie^2 diag(1, 1, 0),   u = r / |r|.

The radial part (2 GM / r^3 ~ 3.1e-6 s^-2) is the vertical-channel instability, the horizontal part
(-GM / r^3) the Schuler feedback; J2 changes G by 0.1 %, left out. Derivation of the velocity and
attitude rows: v' = C f + g - 2 Omega v; with C_hat = (I + Psi) C and f_hat = f + b,
C_hat f_hat - C f = C_hat b + Psi C_hat f_hat = C_hat b - [f_e x] psi; and from
C' = C Omega_ib - Omega_ie C for both C and C_hat, Psi' = [C_hat d_b x] - [Omega_ie, Psi], i.e.
psi' = C_hat d_b - omega_ie x psi. The tests hold this model against the nonlinear strapdown
(perturb a state, propagate both, compare).

Process noise: w_a, w_g white with the densities of :class:`FilterConfig` (the 64 Hz rates'
random walks); the Gauss-Markov drivers have the PSD 2 sigma^2 / tau that keeps the stationary
sigma; the clock drivers are the receiver oscillator's. Unmodelled sensor errors are covered by
the process noise as the thesis does (§5.3.1): the gyro scale factor left after calibration
adds sigma_s^2 theta_c |omega_i| to the gyro PSD of body axis i (a random walk in the angle
turned, :class:`FilterConfig`), so w_g has the body-frame PSD diag(q_g + sigma_s^2 theta_c |omega|)
and psi the PSD C diag(...) C^T: a turn widens the heading sigma by the scale error times the
angle turned, which the smoother must not carry across it.

Discretization between two GPS epochs runs over the mechanization steps (64 Hz and the partial
steps at the epoch times): per step Phi_k = I + F dt + (F dt)^2 / 2 and, trapezoidal,
Q <- Phi_k (Q + Qc dt / 2) Phi_k^T + Qc dt / 2, Phi <- Phi_k Phi. :func:`propagate` is the numpy
reference; :mod:`.error_model_fast` runs the same arithmetic compiled and is tested against it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.attitude import quat_to_dcm, skew
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.config import FilterConfig

FloatArray = npt.NDArray[np.float64]
_OMEGA = skew(earth.OMEGA_IE_E)


def gravity_gradient_e(pos_e: FloatArray) -> FloatArray:
    """d g^e / d r^e (s^-2): point-mass gravitation plus the centrifugal term (module docstring)."""
    r = np.asarray(pos_e, dtype=np.float64)
    rn = float(np.linalg.norm(r))
    u = r / rn
    w2 = earth.OMEGA_IE_RADPS**2
    out: FloatArray = -(earth.GM_M3PS2 / rn**3) * (np.eye(3) - 3.0 * np.outer(u, u)) + np.diag([w2, w2, 0.0])
    return out


def dynamics_matrix(
    pos_e: FloatArray, dcm_e_b: FloatArray, f_b: FloatArray, config: FilterConfig
) -> FloatArray:
    """F (17 x 17) of the module docstring at a nominal state and specific force (m/s^2, body)."""
    f = np.zeros((ix.N_STATES, ix.N_STATES))
    c = np.asarray(dcm_e_b, dtype=np.float64)
    f_e = c @ np.asarray(f_b, dtype=np.float64)
    f[ix.POS, ix.VEL] = np.eye(3)
    f[ix.VEL, ix.POS] = gravity_gradient_e(pos_e)
    f[ix.VEL, ix.VEL] = -2.0 * _OMEGA
    f[ix.VEL, ix.ATT] = -skew(f_e)
    f[ix.VEL, ix.ACCEL] = c
    f[ix.ATT, ix.ATT] = -_OMEGA
    f[ix.ATT, ix.GYRO] = c
    f[ix.GYRO, ix.GYRO] = -np.eye(3) / config.gyro_drift_time_constant_s
    f[ix.ACCEL, ix.ACCEL] = -np.eye(3) / config.accel_bias_time_constant_s
    f[ix.CLOCK, ix.CLOCK_DRIFT] = 1.0
    return f


def noise_psd(dcm_e_b: FloatArray, omega_ib_b: FloatArray, config: FilterConfig) -> FloatArray:
    """G Qc G^T (17 x 17): the continuous process noise spectral density in the error state.

    ``omega_ib_b`` (rad/s): the step's rotation rate, for the gyro scale-factor part.
    """
    c = np.asarray(dcm_e_b, dtype=np.float64)
    q = np.zeros((ix.N_STATES, ix.N_STATES))
    q[ix.VEL, ix.VEL] = config.accel_noise_mps2_per_rthz**2 * (c @ c.T)
    gyro_psd_b = config.gyro_noise_radps_per_rthz**2 + config.gyro_scale_psd_rad * np.abs(
        np.asarray(omega_ib_b, dtype=np.float64)
    )
    q[ix.ATT, ix.ATT] = (c * gyro_psd_b) @ c.T
    q[ix.GYRO, ix.GYRO] = np.eye(3) * (
        2.0 * config.gyro_drift_sigma_radps**2 / config.gyro_drift_time_constant_s
    )
    q[ix.ACCEL, ix.ACCEL] = np.eye(3) * (
        2.0 * config.accel_bias_sigma_mps2**2 / config.accel_bias_time_constant_s
    )
    q[ix.CLOCK, ix.CLOCK] = config.clock_bias_psd_m2ps
    q[ix.CLOCK_DRIFT, ix.CLOCK_DRIFT] = config.clock_drift_psd_m2ps3
    return q


def step_matrices(
    pos_e: FloatArray,
    q_e_b: FloatArray,
    omega_ib_b: FloatArray,
    f_b: FloatArray,
    dt_s: float,
    config: FilterConfig,
) -> tuple[FloatArray, FloatArray]:
    """(Phi_k, Qc) of one mechanization step starting at the nominal (pos_e, q_e_b)."""
    c = quat_to_dcm(q_e_b)
    fdt = dynamics_matrix(pos_e, c, f_b, config) * dt_s
    phi: FloatArray = np.eye(ix.N_STATES) + fdt + 0.5 * fdt @ fdt
    return phi, noise_psd(c, omega_ib_b, config)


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
    """Accumulate (Phi, Q) over steps (reference path); rows give each step's start state and rates.

    ``phi`` / ``q``: accumulated values to continue from (identity / zero by default).
    """
    phi_acc = np.eye(ix.N_STATES) if phi is None else np.array(phi, dtype=np.float64)
    q_acc = np.zeros((ix.N_STATES, ix.N_STATES)) if q is None else np.array(q, dtype=np.float64)
    for k in range(len(dt_s)):
        dt = float(dt_s[k])
        phi_k, qc = step_matrices(pos_start[k], q_start[k], omega_ib_b[k], f_b[k], dt, config)
        half = 0.5 * dt * qc
        q_acc = phi_k @ (q_acc + half) @ phi_k.T + half
        phi_acc = phi_k @ phi_acc
    return phi_acc, q_acc
