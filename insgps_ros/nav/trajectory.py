"""Segment trajectories for land vehicles and aircraft, with the exact inertial signals they imply.

This is the oracle for everything inertial. A trajectory is a sequence of segments (stop,
accelerate, cruise, turn at a heading rate, climb/descend, with the bank of a coordinated turn for
aircraft). Each segment changes one of three smooth profiles of time:

    s(t)      speed along the path, m/s
    r(t)      heading rate, rad/s (clockwise positive, i.e. turning right)
    gamma(t)  flight-path (road grade) angle, rad, positive climbing

Transitions use the quintic smoothstep 10x^3 - 15x^4 + 6x^5, so the profiles are C^2 and the
specific force and angular rate are C^1. The profiles are piecewise polynomials (scipy PPoly) and
heading H(t) = H0 + ∫ r dt is their exact antiderivative. Attitude: heading H, pitch = gamma (no
angle of attack, no sideslip), roll = 0 for land vehicles or atan(s r / g0) for aircraft
("coordinated" bank, with the constant g0 = 9.80665 m/s^2 defining the profile).

Frames and units (see :mod:`insgps_ros.nav.attitude`): l = ENU, b = thesis body, e = ECEF; SI,
radians. From the profiles:

    v^l   = s [sin H cos gamma, cos H cos gamma, sin gamma]          (ENU velocity)
    lat' = v_N / (M + h),  lon' = v_E / ((N + h) cos lat),  h' = v_U  (integrated, DOP853, rtol 1e-13)
    f^b   = C_l^b (dv^l/dt + (2 omega_ie^l + omega_el^l) × v^l - g^l)
    omega_ib^b = omega_lb^b + C_l^b (omega_ie^l + omega_el^l)

with omega_lb^b from the Euler rates of C_b^l = Rz(psi) Rx(theta) Ry(phi) (eq. 3.3):
omega_lb^b = Ry^T Rx^T [0, 0, psi'] + Ry^T [theta', 0, 0] + [0, phi', 0], and g^l the WGS-84
normal gravity of :func:`insgps_ros.nav.earth.normal_gravity_l_array` (the model the
mechanization uses, so ideal sensors reproduce the truth). Samples at any times, any rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp
from scipy.interpolate import PPoly

from insgps_ros.nav import earth
from insgps_ros.nav.attitude import dcm_l_b_from_euler, dcm_to_quat
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
SegmentKind = Literal["stop", "accelerate", "cruise", "turn", "climb"]
G0_MPS2 = 9.80665  # defines the coordinated-turn bank profile only


@dataclass(frozen=True)
class Segment:
    """One manoeuvre. ``value``: target speed (m/s, accelerate), heading change (deg, turn, positive
    right), path angle (deg, climb, positive up; it ramps in and back out within the segment).
    ``ramp_s``: transition time of turn and climb at each end (default: a quarter of the duration).
    """

    kind: SegmentKind
    duration_s: float
    value: float = 0.0
    ramp_s: float | None = None


def stop(duration_s: float) -> Segment:
    return Segment("stop", duration_s)


def cruise(duration_s: float) -> Segment:
    return Segment("cruise", duration_s)


def accelerate(duration_s: float, to_speed_mps: float) -> Segment:
    return Segment("accelerate", duration_s, to_speed_mps)


def turn(duration_s: float, heading_change_deg: float, ramp_s: float | None = None) -> Segment:
    return Segment("turn", duration_s, heading_change_deg, ramp_s)


def climb(duration_s: float, path_angle_deg: float, ramp_s: float | None = None) -> Segment:
    return Segment("climb", duration_s, path_angle_deg, ramp_s)


def _dense_eval(dense: Callable[[FloatArray], object]) -> Callable[[FloatArray], FloatArray]:
    def evaluate(t: FloatArray) -> FloatArray:
        return np.asarray(dense(t), dtype=np.float64)
    return evaluate


def _ramp_coeffs(a: float, b: float, duration: float) -> list[float]:
    """Power coefficients (highest first, degree 5) of a + (b-a) S(x), x = tau/duration."""
    d = b - a
    t = duration
    return [6.0 * d / t**5, -15.0 * d / t**4, 10.0 * d / t**3, 0.0, 0.0, a]


class _ProfileBuilder:
    """Collects pieces (t0, t1, coefficients) of one C^2 profile."""

    def __init__(self, value: float) -> None:
        self.value = value
        self.breaks: list[float] = [0.0]
        self.coeffs: list[list[float]] = []

    def hold(self, duration: float) -> None:
        if duration <= 0.0:
            return
        self.coeffs.append([0.0] * 5 + [self.value])
        self.breaks.append(self.breaks[-1] + duration)

    def ramp(self, duration: float, to: float) -> None:
        if duration <= 0.0:
            self.value = to
            return
        self.coeffs.append(_ramp_coeffs(self.value, to, duration))
        self.breaks.append(self.breaks[-1] + duration)
        self.value = to

    def ppoly(self) -> PPoly:
        return PPoly(np.array(self.coeffs, dtype=np.float64).T, np.array(self.breaks), extrapolate=True)


@dataclass(frozen=True)
class TruthSamples:
    """True navigation state and inertial signals at sample times (arrays over samples).

    ``t_s``: seconds since the trajectory start; ``gps_ns``: GPS time; position geodetic (rad, m)
    and ECEF (m); velocity ENU and ECEF (m/s); attitude roll/pitch/heading (rad, eq. 3.3
    convention) and q_e_b; omega_ib_b (rad/s) and f_b (m/s^2) in thesis body axes.
    """

    t_s: FloatArray
    gps_ns: IntArray
    lat_rad: FloatArray
    lon_rad: FloatArray
    height_m: FloatArray
    pos_e: FloatArray
    vel_l: FloatArray
    vel_e: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    heading_rad: FloatArray
    q_e_b: FloatArray
    omega_ib_b: FloatArray
    f_b: FloatArray

    def __len__(self) -> int:
        return len(self.t_s)


class Trajectory:
    """A trajectory from segments, starting at a geodetic position with a heading.

    ``bank``: "none" for land vehicles, "coordinated" for aircraft. ``speed_mps``: initial speed
    (an aircraft starts airborne). ``start_gps_ns``: GPS time of t = 0.
    """

    def __init__(self, segments: Sequence[Segment], lat_deg: float, lon_deg: float, height_m: float,
                 heading_deg: float = 0.0, speed_mps: float = 0.0,
                 bank: Literal["none", "coordinated"] = "none", start_gps_ns: int = 0) -> None:
        if not segments:
            raise NavError("trajectory: no segments")
        if bank not in ("none", "coordinated"):
            raise NavError(f"trajectory: bank {bank!r} not allowed; allowed: none, coordinated")
        self.segments = tuple(segments)
        self.bank = bank
        self.start_gps_ns = int(start_gps_ns)
        speed = _ProfileBuilder(speed_mps)
        rate = _ProfileBuilder(0.0)
        gamma = _ProfileBuilder(0.0)
        for i, seg in enumerate(self.segments):
            d = float(seg.duration_s)
            if not math.isfinite(d) or d <= 0.0:
                raise NavError(f"trajectory: segment {i} ({seg.kind}): duration {seg.duration_s!r} "
                               "must be > 0")
            ramp = d / 4.0 if seg.ramp_s is None else float(seg.ramp_s)
            if seg.kind in ("stop", "cruise"):
                if seg.kind == "stop" and speed.value != 0.0:
                    raise NavError(f"trajectory: segment {i} (stop): speed is {speed.value} m/s; "
                                   "decelerate to 0 first")
                for p in (speed, rate, gamma):
                    p.hold(d)
            elif seg.kind == "accelerate":
                if seg.value < 0.0:
                    raise NavError(f"trajectory: segment {i} (accelerate): speed {seg.value} m/s < 0")
                speed.ramp(d, float(seg.value))
                rate.hold(d)
                gamma.hold(d)
            elif seg.kind in ("turn", "climb"):
                if not 0.0 < ramp <= d / 2.0:
                    raise NavError(f"trajectory: segment {i} ({seg.kind}): ramp_s {ramp} must be in "
                                   f"(0, {d / 2.0}]")
                if seg.kind == "turn":
                    # Each quintic ramp covers half of its duration times the plateau rate.
                    peak = math.radians(seg.value) / (d - ramp)
                    prof, others = rate, (speed, gamma)
                else:
                    if abs(seg.value) >= 60.0:
                        raise NavError(f"trajectory: segment {i} (climb): path angle {seg.value} deg "
                                       "not allowed; |angle| < 60 deg")
                    peak = math.radians(seg.value)
                    prof, others = gamma, (speed, rate)
                prof.ramp(ramp, peak)
                prof.hold(d - 2.0 * ramp)
                prof.ramp(ramp, 0.0)
                for p in others:
                    p.hold(d)
            else:
                raise NavError(f"trajectory: segment {i}: kind {seg.kind!r} not allowed; "
                               "allowed: stop, accelerate, cruise, turn, climb")
        self.duration_s = speed.breaks[-1]
        self._speed = speed.ppoly()
        self._rate = rate.ppoly()
        self._gamma = gamma.ppoly()
        self._heading = self._rate.antiderivative()
        self._heading0 = math.radians(heading_deg)
        self._dspeed = self._speed.derivative()
        self._drate = self._rate.derivative()
        self._dgamma = self._gamma.derivative()
        self._breaks = np.unique(np.concatenate([speed.breaks, rate.breaks, gamma.breaks]))
        self._integrate_position(math.radians(lat_deg), math.radians(lon_deg), float(height_m))

    # -- profiles ---------------------------------------------------------------------------------

    def _vel_l(self, t: FloatArray) -> FloatArray:
        s = self._speed(t)
        hd = self._heading0 + self._heading(t)
        g = self._gamma(t)
        return np.stack([s * np.sin(hd) * np.cos(g), s * np.cos(hd) * np.cos(g), s * np.sin(g)], axis=-1)

    def _integrate_position(self, lat0: float, lon0: float, h0: float) -> None:
        def rhs(t: float, y: FloatArray) -> FloatArray:
            v = self._vel_l(np.array([t]))[0]
            m, n = earth.radii_of_curvature(y[0])
            return np.array([v[1] / (m + y[2]), v[0] / ((n + y[2]) * math.cos(y[0])), v[2]])

        # Piecewise between profile breakpoints, where the solver's smoothness assumptions hold.
        self._pieces: list[tuple[float, float, Callable[[FloatArray], FloatArray]]] = []
        y = np.array([lat0, lon0, h0])
        for t0, t1 in zip(self._breaks[:-1], self._breaks[1:], strict=True):
            sol = solve_ivp(rhs, (float(t0), float(t1)), y, method="DOP853", rtol=1e-13,
                            atol=[1e-16, 1e-16, 1e-10], dense_output=True)
            if not sol.success or sol.sol is None:
                raise NavError(f"trajectory: position integration failed on [{t0}, {t1}] s: {sol.message}")
            self._pieces.append((float(t0), float(t1), _dense_eval(sol.sol)))
            y = sol.y[:, -1]

    def _geodetic(self, t: FloatArray) -> FloatArray:
        out = np.empty((len(t), 3))
        starts = np.array([p[0] for p in self._pieces])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self._pieces) - 1)
        for i in np.unique(idx):
            m = idx == i
            out[m] = self._pieces[i][2](t[m]).T
        return out

    # -- sampling ---------------------------------------------------------------------------------

    def gps_ns_at(self, t_s: FloatArray) -> IntArray:
        return self.start_gps_ns + np.round(np.asarray(t_s) * NS_PER_S).astype(np.int64)

    def sample_gps(self, gps_ns: IntArray) -> TruthSamples:
        """Truth at GPS times (ns)."""
        gps_ns = np.asarray(gps_ns, dtype=np.int64)
        return self.sample((gps_ns - self.start_gps_ns).astype(np.float64) / NS_PER_S, gps_ns)

    def sample(self, t_s: FloatArray, gps_ns: IntArray | None = None) -> TruthSamples:
        """Truth at times t_s (seconds since the start, within [0, duration_s])."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        if t.size and (t.min() < -1e-9 or t.max() > self.duration_s + 1e-9):
            raise NavError(f"trajectory: sample times [{t.min()}, {t.max()}] s outside "
                           f"[0, {self.duration_s}] s")
        geo = self._geodetic(t)
        lat, lon, h = geo[:, 0], geo[:, 1], geo[:, 2]
        s, ds = self._speed(t), self._dspeed(t)
        r, dr = self._rate(t), self._drate(t)
        gam, dgam = self._gamma(t), self._dgamma(t)
        hd = self._heading0 + self._heading(t)
        sh, ch, sg, cg = np.sin(hd), np.cos(hd), np.sin(gam), np.cos(gam)
        vel_l = np.stack([s * sh * cg, s * ch * cg, s * sg], axis=-1)
        dvel_l = (ds[:, None] * np.stack([sh * cg, ch * cg, sg], axis=-1)
                  + s[:, None] * np.stack([ch * cg * r - sh * sg * dgam, -sh * cg * r - ch * sg * dgam,
                                           cg * dgam], axis=-1))
        if self.bank == "coordinated":
            u = s * r / G0_MPS2
            roll = np.arctan(u)
            droll = (ds * r + s * dr) / G0_MPS2 / (1.0 + u * u)
        else:
            roll = np.zeros_like(t)
            droll = np.zeros_like(t)
        pitch, dpitch = gam, dgam
        yaw, dyaw = -hd, -r
        dcm_l_b = dcm_l_b_from_euler(roll, pitch, yaw)

        # Rates of the l frame: Earth rotation and transport rate (ENU).
        slat, clat = np.sin(lat), np.cos(lat)
        w = np.sqrt(1.0 - earth.E2 * slat * slat)
        m_rad = earth.A_M * (1.0 - earth.E2) / w**3
        n_rad = earth.A_M / w
        omega_ie_l = earth.OMEGA_IE_RADPS * np.stack([np.zeros_like(lat), clat, slat], axis=-1)
        omega_el_l = np.stack([-vel_l[:, 1] / (m_rad + h), vel_l[:, 0] / (n_rad + h),
                               vel_l[:, 0] * slat / clat / (n_rad + h)], axis=-1)
        g_l = earth.normal_gravity_l_array(lat, h)

        # Euler-rate kinematics of eq. 3.3.
        cf, sf, ct, st = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
        # Rx(theta)^T [0,0,psi'] = [0, psi' sin(theta), psi' cos(theta)]; then add [theta', 0, 0].
        a = np.stack([dpitch, dyaw * st, dyaw * ct], axis=-1)
        # Ry(phi)^T a
        omega_lb_b = np.stack([cf * a[:, 0] - sf * a[:, 2], a[:, 1] + droll, sf * a[:, 0] + cf * a[:, 2]],
                              axis=-1)
        dcm_b_l = np.swapaxes(dcm_l_b, -1, -2)
        omega_ib_b = omega_lb_b + np.einsum("nij,nj->ni", dcm_b_l, omega_ie_l + omega_el_l)
        f_l = dvel_l + np.cross(2.0 * omega_ie_l + omega_el_l, vel_l) - g_l
        f_b = np.einsum("nij,nj->ni", dcm_b_l, f_l)

        dcm_e_l = earth.dcm_e_l_array(lat, lon)
        vel_e = np.einsum("nij,nj->ni", dcm_e_l, vel_l)
        q_e_b = dcm_to_quat(dcm_e_l @ dcm_l_b)
        pos_e = earth.geodetic_to_ecef_array(lat, lon, h)
        if gps_ns is None:
            gps_ns = self.gps_ns_at(t)
        return TruthSamples(t, np.asarray(gps_ns, dtype=np.int64), lat, lon, h, pos_e, vel_l, vel_e, roll,
                            pitch, np.mod(hd, 2.0 * np.pi), q_e_b, omega_ib_b, f_b)

    def sample_times_ns(self, rate_hz: float, start_s: float = 0.0, end_s: float | None = None) -> IntArray:
        """GPS times of samples at rate_hz from start_s to end_s (default: the end), on an exact ns grid."""
        period_ns = NS_PER_S / rate_hz
        if abs(period_ns - round(period_ns)) > 1e-6:
            raise NavError(f"trajectory: rate {rate_hz} Hz has no whole-ns period")
        end = self.duration_s if end_s is None else end_s
        n = math.floor((end - start_s) * rate_hz + 1e-9) + 1
        first = self.start_gps_ns + round(start_s * NS_PER_S)
        return first + np.arange(n, dtype=np.int64) * round(period_ns)


# -- named scenarios --------------------------------------------------------------------------------

def van_segments(minutes: float = 10.0) -> list[Segment]:
    """A van drive with stops, turns and hills, repeated to fill ``minutes`` (10 min per cycle).

    Speeds up to 20 m/s, turns of 90 deg at up to about 10 deg/s, grades of 4-6 %, stops of 20-60 s.
    Starts and ends at rest, so a cycle joins the next.
    """
    cycle = [
        stop(60.0), accelerate(10.0, 12.0), cruise(20.0), turn(12.0, 90.0), cruise(15.0),
        climb(40.0, 3.0, 8.0), cruise(10.0), accelerate(8.0, 20.0), cruise(30.0), turn(20.0, -90.0, 5.0),
        cruise(25.0), climb(45.0, -2.5, 8.0), accelerate(10.0, 0.0), stop(30.0), accelerate(8.0, 10.0),
        turn(15.0, -120.0, 4.0), cruise(20.0), turn(10.0, 60.0), accelerate(10.0, 16.0), cruise(40.0),
        climb(30.0, 3.5, 6.0), turn(18.0, 180.0, 5.0), cruise(20.0), accelerate(12.0, 0.0), stop(20.0),
        accelerate(6.0, 8.0), turn(14.0, 90.0), cruise(20.0), accelerate(12.0, 0.0),
    ]
    total = sum(s.duration_s for s in cycle)
    # Pad the cycle with a final stop to exactly 10 minutes.
    cycle.append(stop(600.0 - total))
    out: list[Segment] = []
    remaining = minutes * 60.0
    while remaining > 1e-9:
        if remaining >= 600.0:
            out.extend(cycle)
            remaining -= 600.0
        else:
            out.append(stop(remaining))
            remaining = 0.0
    return out


def van_trajectory(minutes: float = 10.0, start_gps_ns: int = 0) -> Trajectory:
    """The van drive of :func:`van_segments` near Calgary (the thesis' test area), heading North-East."""
    return Trajectory(van_segments(minutes), lat_deg=51.08, lon_deg=-114.13, height_m=1100.0,
                      heading_deg=45.0, start_gps_ns=start_gps_ns)


def static_trajectory(seconds: float, start_gps_ns: int = 0, heading_deg: float = 30.0) -> Trajectory:
    """Standing still (a lab static test), near Calgary."""
    return Trajectory([stop(seconds)], lat_deg=51.08, lon_deg=-114.13, height_m=1100.0,
                      heading_deg=heading_deg, start_gps_ns=start_gps_ns)


def aircraft_segments() -> list[Segment]:
    """An airborne survey pattern at about 60 m/s: climbs, banked turns, descents (10 min)."""
    return [cruise(30.0), climb(60.0, 5.0, 10.0), cruise(60.0), turn(30.0, 180.0, 6.0), cruise(60.0),
            accelerate(20.0, 70.0), turn(25.0, -90.0, 6.0), cruise(60.0), climb(60.0, -4.0, 10.0),
            turn(30.0, 270.0, 6.0), accelerate(20.0, 60.0), cruise(145.0)]


def aircraft_trajectory(start_gps_ns: int = 0) -> Trajectory:
    return Trajectory(aircraft_segments(), lat_deg=51.08, lon_deg=-114.13, height_m=1500.0,
                      heading_deg=270.0, speed_mps=60.0, bank="coordinated", start_gps_ns=start_gps_ns)
