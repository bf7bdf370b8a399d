"""Initial alignment (§3.4): levelling from the accelerometers, heading from GPS velocity or outside.

Eq. 3.6, with A the averaged accelerometer outputs (specific force, body axes, m/s^2):

    roll    phi   = atan(-A_x / A_z)          (computed as atan2(-A_x, A_z): any quadrant)
    pitch   theta = asin(A_y / g)             (computed as atan2(A_y, sqrt(A_x^2 + A_z^2)), which is
                                               asin(A_y / g) with g = |A|; defined for any input)
    yaw     psi   = -atan(V_E / V_N)          heading = -psi = atan2(V_E, V_N) in [0, 2 pi)

At rest f^b = C_l^b [0, 0, g] = g [-cos(theta) sin(phi), sin(theta), cos(theta) cos(phi)] (third
row of eq. 3.3), which these invert. An accelerometer bias b tilts the result by about
-b_x/g (roll) and b_y/g (pitch) near level: the levelling error the tests check.

Heading from GPS velocity is the track over ground: for land vehicles (no sideslip) the heading.
It is refused below ``heading_min_speed_mps`` (the thesis is silent): the heading error is about
sigma_v / speed, so 2 m/s with sigma_v = 0.1 m/s gives 3 deg; below, the caller waits for speed or
uses an external heading (e.g. a dual-antenna system). Everything is in SI and radians.

Static detection: windows of ``static_window_s``; a window is static when the standard deviation
of every gyro and accelerometer axis is below its threshold (and, when GPS speed is given, the
speed is below ``static_max_gps_speed_mps``). Consecutive static windows form a period; periods
shorter than ``static_min_duration_s`` are dropped. Uniform motion on a perfectly smooth road is
indistinguishable from rest for an IMU; real roads vibrate, and the GPS speed test covers the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class AlignmentConfig:
    """config/ekf.yaml (alignment keys), SI units."""

    static_window_s: float = 1.0
    static_gyro_std_radps: float = math.radians(0.2)
    static_accel_std_mps2: float = 0.02
    static_min_duration_s: float = 10.0
    static_max_gps_speed_mps: float = 0.2
    heading_min_speed_mps: float = 2.0
    gps_velocity_sigma_mps: float = 0.1

    def __post_init__(self) -> None:
        if self.static_window_s <= 0.0:
            raise NavError(f"alignment: static_window_s {self.static_window_s} must be > 0")


def level(f_b_mean: FloatArray) -> tuple[float, float]:
    """(roll, pitch) in rad from mean specific force in body axes (eq. 3.6)."""
    a = np.asarray(f_b_mean, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise NavError(f"levelling: need 3 finite accelerometer means, got {f_b_mean!r}")
    if np.linalg.norm(a) < 1.0:
        raise NavError(f"levelling: specific force {a.tolist()} m/s^2 is far from gravity; not static?")
    roll = math.atan2(-a[0], a[2])
    pitch = math.atan2(a[1], math.hypot(a[0], a[2]))
    return roll, pitch


@dataclass(frozen=True)
class HeadingFix:
    heading_rad: float
    sigma_rad: float
    speed_mps: float


def heading_from_velocity(vel_east_mps: float, vel_north_mps: float,
                          config: AlignmentConfig = AlignmentConfig()) -> HeadingFix:
    """Heading (rad, clockwise from North) from GPS horizontal velocity (eq. 3.6).

    NavError below ``heading_min_speed_mps``; sigma = gps_velocity_sigma_mps / speed.
    """
    speed = math.hypot(vel_east_mps, vel_north_mps)
    if not math.isfinite(speed):
        raise NavError(f"heading from velocity: non-finite velocity E {vel_east_mps}, N {vel_north_mps}")
    if speed < config.heading_min_speed_mps:
        raise NavError(f"heading from velocity: speed {speed:.3f} m/s below heading_min_speed_mps "
                       f"{config.heading_min_speed_mps} m/s")
    heading = math.atan2(vel_east_mps, vel_north_mps) % (2.0 * math.pi)
    return HeadingFix(heading, config.gps_velocity_sigma_mps / speed, speed)


@dataclass(frozen=True)
class StaticPeriod:
    """A static period: [start_ns, end_ns) of sample indices [first, stop)."""

    start_ns: int
    end_ns: int
    first: int
    stop: int

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S


def _quiet_windows(ns: IntArray, omega_ib_b: FloatArray, f_b: FloatArray, config: AlignmentConfig,
                   gps_speed_mps: FloatArray | None) -> tuple[npt.NDArray[np.bool_], int]:
    """Per complete window of ``static_window_s`` (from the first sample): static or not; the width."""
    n = len(ns)
    if n < 2:
        return np.zeros(0, dtype=bool), 0
    dt_s = (ns[-1] - ns[0]) / (n - 1) / NS_PER_S
    width = max(2, round(config.static_window_s / dt_s))
    m = n // width
    if m == 0:
        return np.zeros(0, dtype=bool), width
    w = np.asarray(omega_ib_b, dtype=np.float64)[: m * width].reshape(m, width, 3)
    a = np.asarray(f_b, dtype=np.float64)[: m * width].reshape(m, width, 3)
    quiet = (w.std(axis=1).max(axis=1) < config.static_gyro_std_radps) & (
        a.std(axis=1).max(axis=1) < config.static_accel_std_mps2)
    if gps_speed_mps is not None:
        sp = np.asarray(gps_speed_mps, dtype=np.float64)[: m * width].reshape(m, width)
        slow = np.where(np.isnan(sp), True, sp < config.static_max_gps_speed_mps).all(axis=1)
        quiet &= slow
    return np.asarray(quiet, dtype=bool), width


def static_periods(gps_ns: IntArray, omega_ib_b: FloatArray, f_b: FloatArray,
                   config: AlignmentConfig = AlignmentConfig(),
                   gps_speed_mps: FloatArray | None = None) -> list[StaticPeriod]:
    """Static periods in uniformly sampled rates (e.g. the 64 Hz compensation output).

    ``gps_speed_mps``: optional speed per sample (interpolated by the caller), nan where unknown.
    """
    ns = np.asarray(gps_ns, dtype=np.int64)
    n = len(ns)
    quiet, width = _quiet_windows(ns, omega_ib_b, f_b, config, gps_speed_mps)
    m = len(quiet)
    periods: list[StaticPeriod] = []
    i = 0
    while i < m:
        if not quiet[i]:
            i += 1
            continue
        j = i
        while j + 1 < m and quiet[j + 1]:
            j += 1
        first, stop = i * width, (j + 1) * width
        end_ns = int(ns[stop]) if stop < n else int(ns[-1] + (ns[-1] - ns[-2]))
        period = StaticPeriod(int(ns[first]), end_ns, first, stop)
        if period.duration_s >= config.static_min_duration_s:
            periods.append(period)
        i = j + 1
    return periods


@dataclass(frozen=True)
class StartLevelling:
    """The levelling rule's decision at a filter start (§3.4; :func:`start_levelling`)."""

    static: bool
    period: StaticPeriod | None     # static: the static period, sample indices from the start
    rows: int                       # rows whose mean specific force levels (the period, or the first second)


def start_levelling(gps_ns: IntArray, omega_ib_b: FloatArray, f_b: FloatArray, config: AlignmentConfig,
                    max_rows: int, moving_rows: int, moving: bool, complete: bool) -> StartLevelling | None:
    """The one initialization rule of the forward filter, post-mission and live (§3.4, eq. 3.6).

    The rows given start at the first GNSS epoch with a fix. Levelling uses the static period that
    starts there (consecutive static windows, :func:`static_periods`) up to ``max_rows``
    (``levelling_max_s``); if the vehicle is not static there (the first window moves, the period
    is shorter than ``static_min_duration_s``, or ``moving``: the GPS speed says so), the first
    ``moving_rows`` (one second) while moving. The decision only ever uses rows up to the end of
    that period (plus the window that ends it), so it is causal: with fewer rows than ``max_rows``
    and ``complete`` False (the live filter, rows still arriving) it returns the decision as soon
    as no further row can change it, else None (wait). ``complete`` True (post-mission: the data
    end here) decides on what is there. Post-mission and live therefore level on the same rows
    and start from the same state.
    """
    n = len(gps_ns)
    full = complete or n >= max_rows
    n1 = max(1, min(moving_rows, max_rows, n if full else moving_rows))
    if n == 0:
        return None
    if moving:
        return StartLevelling(False, None, n1) if full or n >= n1 else None
    seg = slice(0, min(n, max_rows))
    if full:
        periods = static_periods(gps_ns[seg], omega_ib_b[seg], f_b[seg], config)
        if periods and periods[0].first == 0:
            return StartLevelling(True, periods[0], periods[0].stop - periods[0].first)
        return StartLevelling(False, None, n1)
    ns = np.asarray(gps_ns, dtype=np.int64)
    quiet, _ = _quiet_windows(ns, omega_ib_b, f_b, config, None)
    if len(quiet) == 0:
        return None
    ended = np.flatnonzero(~quiet)
    if len(ended) == 0:
        return None                         # still static at the newest complete window: wait
    if ended[0] > 0:
        periods = static_periods(ns, omega_ib_b, f_b, config)
        if periods and periods[0].first == 0:
            return StartLevelling(True, periods[0], periods[0].stop - periods[0].first)
    return StartLevelling(False, None, n1) if n >= n1 else None


@dataclass(frozen=True)
class Levelling:
    roll_rad: float
    pitch_rad: float
    f_b_mean: FloatArray
    noise_sigma_rad: float   # from the scatter of the samples only (a bias adds ~ b / g)
    period: StaticPeriod


def level_static(gps_ns: IntArray, omega_ib_b: FloatArray, f_b: FloatArray,
                 config: AlignmentConfig = AlignmentConfig(),
                 gps_speed_mps: FloatArray | None = None) -> Levelling:
    """Roll and pitch from the first static period found (eq. 3.6 on the mean specific force)."""
    periods = static_periods(gps_ns, omega_ib_b, f_b, config, gps_speed_mps)
    if not periods:
        raise NavError(f"levelling: no static period of at least {config.static_min_duration_s} s")
    p = periods[0]
    seg = np.asarray(f_b, dtype=np.float64)[p.first:p.stop]
    mean = seg.mean(axis=0)
    roll, pitch = level(mean)
    sigma = float(seg.std(axis=0)[:2].max() / math.sqrt(len(seg)) / np.linalg.norm(mean))
    return Levelling(roll, pitch, mean, sigma, p)
