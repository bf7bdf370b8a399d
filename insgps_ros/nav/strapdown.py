"""Strapdown mechanization in the Earth-fixed frame with a quaternion attitude update (§3.3).

After Wei & Schwarz (1990a) and Schwarz & Wei (1995), as the thesis uses it (fig. 3.3): the body
rates update the quaternion q_e_b (C_b^e), the specific force is rotated into e and integrated
with normal gravity and the Coriolis term to velocity and position in e:

    q_e_b'  = 1/2 q_e_b ⊗ (0, omega_eb^b),   omega_eb^b = omega_ib^b - C_e^b omega_ie^e
    v_e'    = C_b^e f^b - 2 Omega_ie^e v_e + g^e(r_e)
    r_e'    = v_e

Frames: e = WGS-84 ECEF, b = thesis body (x right, y forward, z up). Units SI, rad; time in
integer GPS ns. g^e is the normal gravity of :func:`insgps_ros.nav.earth.normal_gravity_e`.

Discretization over one interval [t_k, t_k + dt] with the interval-mean rates omega and f of the
compensation output (so dtheta = omega dt, dv = f dt are the sensor increments):

- attitude: q_{k+1} = q(-omega_ie dt ẑ) ⊗ q_k ⊗ q(dtheta'), the body rotation and the Earth's
  rotation each as an exact quaternion of its rotation vector (exact for constant rates);
  dtheta' = dtheta + (1/12) dtheta_prev × dtheta (two-interval coning term).
- velocity: dv_e = C_b^e(t_k) [dv + a dtheta_eb × dv + b dtheta_eb × (dtheta_eb × dv)
  + (1/12)(dtheta_prev × dv + dv_prev × dtheta)] with a = (1 - cos t)/t^2, b = (t - sin t)/t^3,
  t = |dtheta_eb|: the exact mean of C_b^e over an interval of constant rate (the usual
  a = 1/2, b = 0 truncation leaves 1.4 cm after the 10 min test drive, this 0.08 mm), then the
  sculling term for linearly varying rates. dtheta_eb includes the Earth's rotation: over 64 Hz
  steps leaving it out costs a systematic 1e-7 m/s per step. Gravity and Coriolis are taken at
  the interval midpoint.
- position: trapezoidal, r_{k+1} = r_k + (v_k + v_{k+1}) dt / 2.

Coning and sculling: the two-interval corrections (e.g. Savage 1998; Titterton & Weston 2004,
§11.2) use the previous interval's rates, kept in the state. For vehicle dynamics at 64 Hz they
are negligible (benchmarks/bench_ins.py reports the difference on and off); they are kept because
they cost nothing and matter under vibration. With different step lengths the previous rates are
scaled to the current step (a linearly varying rate).

The state is immutable; :func:`step` is pure, so the filter can keep snapshots and re-integrate
stored 64 Hz samples after applying a correction at an earlier epoch. :func:`integrate` runs many
steps, with a compiled fast path (:mod:`insgps_ros.nav.strapdown_fast`) tested against
:func:`step`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.attitude import (
    dcm_l_b_from_euler,
    dcm_to_quat,
    euler_from_dcm_l_b,
    heading_from_yaw,
    quat_mult,
    quat_normalize,
    quat_to_dcm,
    rotvec_to_quat,
    yaw_from_heading,
)
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def _frozen(v: FloatArray, n: int, name: str) -> FloatArray:
    a = np.array(v, dtype=np.float64).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise NavError(f"strapdown state: {name} must be {n} finite numbers, got {v!r}")
    a.flags.writeable = False
    return a


_ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class StrapdownState:
    """Mechanized state of the IMU point at ``gps_ns``: position and velocity in e, attitude C_b^e.

    Immutable (arrays are read-only copies), so a reference is a snapshot. ``prev_omega_ib_b`` and
    ``prev_f_b`` are the rates of the previous interval (coning/sculling); zero at the start.
    """

    gps_ns: int
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray
    prev_omega_ib_b: FloatArray = field(default_factory=lambda: _ZERO3)
    prev_f_b: FloatArray = field(default_factory=lambda: _ZERO3)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gps_ns", int(self.gps_ns))
        object.__setattr__(self, "pos_e", _frozen(self.pos_e, 3, "pos_e"))
        object.__setattr__(self, "vel_e", _frozen(self.vel_e, 3, "vel_e"))
        q = _frozen(self.q_e_b, 4, "q_e_b")
        if abs(float(np.linalg.norm(q)) - 1.0) > 1e-6:
            raise NavError(f"strapdown state: q_e_b {q!r} is not a unit quaternion")
        object.__setattr__(self, "q_e_b", q)
        object.__setattr__(self, "prev_omega_ib_b", _frozen(self.prev_omega_ib_b, 3, "prev_omega_ib_b"))
        object.__setattr__(self, "prev_f_b", _frozen(self.prev_f_b, 3, "prev_f_b"))

    @property
    def dcm_e_b(self) -> FloatArray:
        return quat_to_dcm(self.q_e_b)


@dataclass(frozen=True)
class StrapdownConfig:
    """Mechanization options (config/mechanization.yaml)."""

    coning_sculling: bool = True


@dataclass(frozen=True)
class Geodetic:
    """A state (or arrays of states) in geodetic terms: rad, m, ENU m/s, eq. 3.3 angles."""

    lat_rad: FloatArray
    lon_rad: FloatArray
    height_m: FloatArray
    vel_l: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    heading_rad: FloatArray


def state_from_geodetic(gps_ns: int, lat_rad: float, lon_rad: float, height_m: float, vel_l: FloatArray,
                        roll_rad: float, pitch_rad: float, heading_rad: float) -> StrapdownState:
    """State from geodetic position, ENU velocity and roll/pitch/heading (eq. 3.3 convention)."""
    dcm_e_l = earth.dcm_e_l(lat_rad, lon_rad)
    dcm_l_b = dcm_l_b_from_euler(roll_rad, pitch_rad, yaw_from_heading(heading_rad))
    return StrapdownState(gps_ns, earth.geodetic_to_ecef(lat_rad, lon_rad, height_m),
                          dcm_e_l @ np.asarray(vel_l, dtype=np.float64), dcm_to_quat(dcm_e_l @ dcm_l_b))


def to_geodetic(pos_e: FloatArray, vel_e: FloatArray, q_e_b: FloatArray) -> Geodetic:
    """Geodetic form of states: arrays (n, 3), (n, 3), (n, 4) or a single state's vectors."""
    lat, lon, h = earth.ecef_to_geodetic_array(np.asarray(pos_e, dtype=np.float64))
    dcm_l_e = np.swapaxes(earth.dcm_e_l_array(lat, lon), -1, -2)
    vel_l = np.einsum("...ij,...j->...i", dcm_l_e, vel_e)
    roll, pitch, yaw = euler_from_dcm_l_b(dcm_l_e @ quat_to_dcm(q_e_b))
    return Geodetic(lat, lon, h, vel_l, roll, pitch, heading_from_yaw(yaw))


def state_geodetic(state: StrapdownState) -> Geodetic:
    return to_geodetic(state.pos_e, state.vel_e, state.q_e_b)


_EARTH_Z = np.array([0.0, 0.0, 1.0])


def rotation_integral_coeffs(theta2: float) -> tuple[float, float]:
    """(1 - cos t)/t^2 and (t - sin t)/t^3 for t^2 = theta2 (series below 0.05 rad, error < 1e-15).

    Over an interval with constant body rate, the mean of C_b^e(t) is
    C_b^e(t_k) (I + a [dtheta×] + b [dtheta×]^2) with these a, b (the integral of exp(s [dtheta×])
    for s in [0, 1]).
    """
    if theta2 < 2.5e-3:
        return (0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0,
                1.0 / 6.0 - theta2 / 120.0 + theta2 * theta2 / 5040.0)
    t = float(np.sqrt(theta2))
    return (1.0 - np.cos(t)) / theta2, (t - np.sin(t)) / (theta2 * t)


def step(state: StrapdownState, omega_ib_b: FloatArray, f_b: FloatArray, dt_ns: int,
         config: StrapdownConfig = StrapdownConfig()) -> StrapdownState:
    """One mechanization interval of ``dt_ns`` with interval-mean rates (rad/s, m/s^2, body axes).

    This is the reference implementation (numpy); see the module docstring for the equations.
    """
    if dt_ns <= 0:
        raise NavError(f"strapdown step: dt_ns {dt_ns} must be > 0")
    dt = dt_ns / NS_PER_S
    omega = np.asarray(omega_ib_b, dtype=np.float64)
    f = np.asarray(f_b, dtype=np.float64)
    dtheta = omega * dt
    dv = f * dt
    if config.coning_sculling:
        dtheta_prev = state.prev_omega_ib_b * dt
        dv_prev = state.prev_f_b * dt
        dtheta_c = dtheta + np.cross(dtheta_prev, dtheta) / 12.0
        dv_scull = (np.cross(dtheta_prev, dv) + np.cross(dv_prev, dtheta)) / 12.0
    else:
        dtheta_c = dtheta
        dv_scull = np.zeros(3)
    dcm_e_b = quat_to_dcm(state.q_e_b)
    dtheta_eb = dtheta_c - dcm_e_b.T @ earth.OMEGA_IE_E * dt
    ca, cb = rotation_integral_coeffs(float(dtheta_eb @ dtheta_eb))
    rot = np.cross(dtheta_eb, dv)
    dv_e = dcm_e_b @ (dv + ca * rot + cb * np.cross(dtheta_eb, rot) + dv_scull)

    pos, vel = state.pos_e, state.vel_e
    g_mid = earth.normal_gravity_e(pos + 0.5 * vel * dt)
    vel_mid = vel + 0.5 * (dv_e + (g_mid - 2.0 * np.cross(earth.OMEGA_IE_E, vel)) * dt)
    vel_new = vel + dv_e + (g_mid - 2.0 * np.cross(earth.OMEGA_IE_E, vel_mid)) * dt
    pos_new = pos + 0.5 * (vel + vel_new) * dt

    q_earth = rotvec_to_quat(-earth.OMEGA_IE_RADPS * dt * _EARTH_Z)
    q_new = quat_normalize(quat_mult(quat_mult(q_earth, state.q_e_b), rotvec_to_quat(dtheta_c)))
    return StrapdownState(state.gps_ns + int(dt_ns), pos_new, vel_new, q_new, omega, f)


@dataclass(frozen=True)
class StateHistory:
    """States at the end of each integrated interval: arrays over steps."""

    gps_ns: IntArray
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray

    def __len__(self) -> int:
        return len(self.gps_ns)

    def state(self, i: int, prev_omega_ib_b: FloatArray, prev_f_b: FloatArray) -> StrapdownState:
        return StrapdownState(int(self.gps_ns[i]), self.pos_e[i], self.vel_e[i], self.q_e_b[i],
                              prev_omega_ib_b, prev_f_b)


def integrate_reference(state: StrapdownState, omega_ib_b: FloatArray, f_b: FloatArray, dt_ns: int,
                        config: StrapdownConfig = StrapdownConfig()) -> tuple[StrapdownState, StateHistory]:
    """Run :func:`step` over rows of rates (n, 3); the history holds each step's end state."""
    omega = np.asarray(omega_ib_b, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(f_b, dtype=np.float64).reshape(-1, 3)
    n = len(omega)
    hist = StateHistory(np.empty(n, np.int64), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4)))
    for i in range(n):
        state = step(state, omega[i], f[i], dt_ns, config)
        hist.gps_ns[i] = state.gps_ns
        hist.pos_e[i] = state.pos_e
        hist.vel_e[i] = state.vel_e
        hist.q_e_b[i] = state.q_e_b
    return state, hist


def integrate(state: StrapdownState, omega_ib_b: FloatArray, f_b: FloatArray, dt_ns: int,
              config: StrapdownConfig = StrapdownConfig()) -> tuple[StrapdownState, StateHistory]:
    """Many steps: the compiled fast path when available, else :func:`integrate_reference`.

    Same equations and operation order as :func:`step`; the tests hold the two within 1e-9 m
    (position) after 10 minutes.
    """
    from insgps_ros.nav import strapdown_fast

    if not strapdown_fast.AVAILABLE:
        return integrate_reference(state, omega_ib_b, f_b, dt_ns, config)
    omega = np.ascontiguousarray(omega_ib_b, dtype=np.float64).reshape(-1, 3)
    f = np.ascontiguousarray(f_b, dtype=np.float64).reshape(-1, 3)
    if len(omega) != len(f):
        raise NavError(f"strapdown integrate: {len(omega)} gyro rows but {len(f)} accelerometer rows")
    if dt_ns <= 0:
        raise NavError(f"strapdown integrate: dt_ns {dt_ns} must be > 0")
    n = len(omega)
    if n == 0:
        return state, StateHistory(np.empty(0, np.int64), np.empty((0, 3)), np.empty((0, 3)),
                                   np.empty((0, 4)))
    pos, vel, q = strapdown_fast.run(state.pos_e, state.vel_e, state.q_e_b, state.prev_omega_ib_b,
                                     state.prev_f_b, omega, f, dt_ns / NS_PER_S, config.coning_sculling)
    gps = state.gps_ns + dt_ns * np.arange(1, n + 1, dtype=np.int64)
    hist = StateHistory(gps, pos, vel, q)
    return hist.state(n - 1, omega[-1], f[-1]), hist


def apply_correction(state: StrapdownState, delta_pos_e: FloatArray, delta_vel_e: FloatArray,
                     rotation_e: FloatArray) -> StrapdownState:
    """Correct a state: position += delta_pos_e, velocity += delta_vel_e, C_b^e <- R(rotation_e) C_b^e.

    ``rotation_e`` is a small rotation vector (rad) in e applied to the attitude; for a misalignment
    error eps with C_b^e(computed) = (I - [eps×]) C_b^e(true) pass rotation_e = +eps. The caller owns
    the signs of its error state; this only applies them (at the state's own epoch).
    """
    q = quat_normalize(quat_mult(rotvec_to_quat(np.asarray(rotation_e, dtype=np.float64)), state.q_e_b))
    return replace(state, pos_e=state.pos_e + np.asarray(delta_pos_e), vel_e=state.vel_e + np.asarray(
        delta_vel_e), q_e_b=q)


class Mechanizer:
    """Free-running mechanization over consecutive 64 Hz blocks (compensation output).

    Each block row is an interval mean ending at ``gps_ns_end[i]`` over ``dt_ns``. Rows ending at
    or before the current state time are skipped; a row whose interval contains the state time is
    integrated over the remaining part only (so any start epoch works); then full steps. A row
    starting after the state time means samples are missing: NavError naming the times.
    """

    def __init__(self, state: StrapdownState, config: StrapdownConfig = StrapdownConfig()) -> None:
        self.state = state
        self.config = config

    def process(self, gps_ns_end: IntArray, omega_ib_b: FloatArray, f_b: FloatArray,
                dt_ns: int) -> StateHistory:
        ends = np.asarray(gps_ns_end, dtype=np.int64)
        keep = ends > self.state.gps_ns
        ends = ends[keep]
        omega = np.asarray(omega_ib_b, dtype=np.float64)[keep]
        f = np.asarray(f_b, dtype=np.float64)[keep]
        parts: list[StateHistory] = []
        if len(ends) and ends[0] - dt_ns != self.state.gps_ns:
            start = int(ends[0]) - dt_ns
            if start > self.state.gps_ns:
                raise NavError(f"mechanization: no samples between GPS ns {self.state.gps_ns} and {start}")
            self.state = step(self.state, omega[0], f[0], int(ends[0]) - self.state.gps_ns, self.config)
            parts.append(StateHistory(ends[:1].copy(), self.state.pos_e[None], self.state.vel_e[None],
                                      self.state.q_e_b[None]))
            ends, omega, f = ends[1:], omega[1:], f[1:]
        if len(ends):
            if np.any(np.diff(ends) != dt_ns):
                raise NavError("mechanization: block times are not consecutive intervals of "
                               f"{dt_ns} ns")
            self.state, hist = integrate(self.state, omega, f, dt_ns, self.config)
            parts.append(hist)
        return concat_histories(parts)


def concat_histories(parts: list[StateHistory]) -> StateHistory:
    """One history from consecutive pieces."""
    if not parts:
        return StateHistory(np.empty(0, np.int64), np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 4)))
    if len(parts) == 1:
        return parts[0]
    return StateHistory(np.concatenate([p.gps_ns for p in parts]), np.concatenate([p.pos_e for p in parts]),
                        np.concatenate([p.vel_e for p in parts]), np.concatenate([p.q_e_b for p in parts]))
