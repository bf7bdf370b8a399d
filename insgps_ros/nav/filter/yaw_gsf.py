"""Moving-base heading alignment: a Gaussian-sum bank of small EKFs over heading hypotheses (§6.6).

Why not the 15-state EKF alone: its error equations are linear in the misalignment (psi x f),
which holds for a few degrees. With a heading error of 90 deg the horizontal specific force is
rotated by 90 deg, not "multiplied by 1.57 rad", and at 180 deg the true velocity error points
against the acceleration while the linear model says it is perpendicular: updates push the
heading the wrong way or nowhere (measured in benchmarks/bench_filter.py, alignment section).
The thesis's fig. 6.10 shows 20 minutes to forget an arbitrary initial heading.

Formulation (after PX4 EKF2's EKFGSF_yaw, Riseborough 2020, which works for land vehicles and
aircraft without assuming forward motion): N models, model i has the state
[v_E, v_N, delta_i], delta_i its heading offset from the main filter's nominal heading (heading
clockwise from North). The main nominal provides the tilt and integrates the gyros; between GPS
epochs the level-frame horizontal velocity change it accumulates, dv_m = int (C_b^l f_b)_EN dt,
is rotated by each model's offset (a rotation about the vertical commutes with the horizontal
projection), so every model sees the same inertial data under its own heading:

    v_i <- v_i + R(delta_i) dv_m,        R(a) [E, N] = [E cos a + N sin a, -E sin a + N cos a]

and is updated with the GPS velocity of the antenna (v_i + R(delta_i) u_m, u_m the main's
level-frame lever-arm velocity). Each model's EKF is exact in delta_i's neighbourhood; models
start spread uniformly over 360 deg, so one of them is always within 360 / (2N) deg of the truth.
Weights are updated with each model's Gaussian likelihood of its innovation; the heading is the
weighted circular mean of h_main + delta_i and its variance the weighted spread plus the models'
own variances. When the main filter corrects its heading by dh (update or reset), every delta_i
is reduced by dh, so the GSF's absolute hypotheses do not move.

Heading needs horizontal acceleration (starting, stopping, turning) to be observable, as the
thesis notes (§6.5); on a straight road at constant speed every model predicts the same velocity
and the weights stay where they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.attitude import wrap_pi
from insgps_ros.nav.errors import NavError

FloatArray = npt.NDArray[np.float64]


def rotate_cw(vec_en: FloatArray, angle: FloatArray | float) -> FloatArray:
    """Rotate horizontal (E, N) vectors clockwise (seen from above) by ``angle``; broadcasts."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    e, n = vec_en[..., 0], vec_en[..., 1]
    return np.stack([e * c + n * s, -e * s + n * c], axis=-1)


def _rotate_cw_derivative(vec_en: FloatArray, angle: FloatArray) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    e, n = vec_en[..., 0], vec_en[..., 1]
    return np.stack([-e * s + n * c, -e * c - n * s], axis=-1)


@dataclass(frozen=True)
class GsfSettings:
    models: int
    accel_noise_mps2_per_rthz: float
    gyro_noise_radps_per_rthz: float
    gyro_drift_sigma_radps: float
    tilt_sigma_rad: float
    velocity_sigma_floor_mps: float
    gravity_mps2: float = 9.81


class YawGsf:
    """The bank of heading hypotheses (module docstring). Angles in rad, velocities ENU m/s."""

    def __init__(self, settings: GsfSettings, vel_en_mps: FloatArray, vel_sigma_mps: float) -> None:
        n = settings.models
        if n < 3:
            raise NavError(f"yaw GSF: {n} models; need at least 3")
        self.settings = settings
        self.delta = 2.0 * math.pi * np.arange(n) / n
        self.vel = np.tile(np.asarray(vel_en_mps, dtype=np.float64)[:2], (n, 1))
        sv = max(float(vel_sigma_mps), settings.velocity_sigma_floor_mps)
        self.p = np.zeros((n, 3, 3))
        self.p[:, 0, 0] = sv**2
        self.p[:, 1, 1] = sv**2
        self.p[:, 2, 2] = (math.pi / n) ** 2
        self.weights = np.full(n, 1.0 / n)
        self.updates = 0

    def predict(self, dv_main_en: FloatArray, dt_s: float) -> None:
        """Propagate with the main's accumulated level-frame horizontal velocity change over dt_s."""
        st = self.settings
        dv = np.asarray(dv_main_en, dtype=np.float64)[:2]
        self.vel = self.vel + rotate_cw(dv[None, :], self.delta)
        jac = _rotate_cw_derivative(dv[None, :], self.delta)  # (n, 2): d v / d delta
        f = np.tile(np.eye(3), (len(self.delta), 1, 1))
        f[:, 0:2, 2] = jac
        q_v = st.accel_noise_mps2_per_rthz**2 * dt_s + (st.gravity_mps2 * st.tilt_sigma_rad * dt_s) ** 2
        q_h = st.gyro_noise_radps_per_rthz**2 * dt_s + (st.gyro_drift_sigma_radps * dt_s) ** 2
        self.p = f @ self.p @ np.swapaxes(f, 1, 2)
        self.p[:, 0, 0] += q_v
        self.p[:, 1, 1] += q_v
        self.p[:, 2, 2] += q_h

    def update(self, vel_ant_en: FloatArray, sigma_mps: float, lever_vel_main_en: FloatArray) -> None:
        """Update every model with a GPS antenna velocity (E, N) and re-weight the models."""
        st = self.settings
        z = np.asarray(vel_ant_en, dtype=np.float64)[:2]
        u = np.asarray(lever_vel_main_en, dtype=np.float64)[:2]
        pred = self.vel + rotate_cw(u[None, :], self.delta)
        h = np.zeros((len(self.delta), 2, 3))
        h[:, 0, 0] = 1.0
        h[:, 1, 1] = 1.0
        h[:, :, 2] = _rotate_cw_derivative(u[None, :], self.delta)
        r = max(float(sigma_mps), st.velocity_sigma_floor_mps) ** 2
        s = h @ self.p @ np.swapaxes(h, 1, 2) + r * np.eye(2)
        innov = z[None, :] - pred
        s_inv = np.linalg.inv(s)
        k = self.p @ np.swapaxes(h, 1, 2) @ s_inv
        x = np.concatenate([self.vel, self.delta[:, None]], axis=1) + np.einsum("nij,nj->ni", k, innov)
        i_kh = np.eye(3)[None] - k @ h
        self.p = i_kh @ self.p @ np.swapaxes(i_kh, 1, 2) + r * k @ np.swapaxes(k, 1, 2)
        self.vel = x[:, :2]
        self.delta = np.asarray(wrap_pi(x[:, 2]), dtype=np.float64)
        maha = np.einsum("ni,nij,nj->n", innov, s_inv, innov)
        log_like = -0.5 * maha - 0.5 * np.log(np.linalg.det(s))
        log_w = np.log(np.maximum(self.weights, 1e-300)) + log_like
        log_w -= log_w.max()
        w = np.exp(log_w)
        w /= w.sum()
        # a floor keeps every hypothesis alive (a model cannot recover from weight 0)
        w = np.maximum(w, 1e-6 / len(w))
        self.weights = w / w.sum()
        self.updates += 1

    def shift(self, main_heading_change_rad: float) -> None:
        """The main nominal heading changed by this much (its update or a reset): keep hypotheses."""
        self.delta = np.asarray(wrap_pi(self.delta - main_heading_change_rad), dtype=np.float64)

    def offset(self) -> tuple[float, float]:
        """(weighted heading offset from the main nominal, its sigma), rad."""
        w = self.weights
        mean = math.atan2(float(w @ np.sin(self.delta)), float(w @ np.cos(self.delta)))
        spread = np.asarray(wrap_pi(self.delta - mean), dtype=np.float64)
        var = float(w @ (spread**2 + self.p[:, 2, 2]))
        return mean, math.sqrt(var)
