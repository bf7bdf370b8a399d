"""Time-differenced carrier phase (TDCP): the remote's velocity from the change of the carrier
between two epochs where it is continuous (issue 13 item 4).

Between-receiver single differences of the carrier (metres) at epochs a and b,
SD_L(t) = SD_rho(t) + c dT_rm(t) + lambda N_rm + e, differenced in time: the ambiguity N (constant
while the carrier is continuous at both receivers) and the constant inter-system biases drop out,
and what is left is the change of the geometry plus one common clock change::

    SD_L(b) - SD_L(a) - [SD_pred(b, r_b) - SD_pred(a, r_a)] = g_b . delta + d(c dT)

with SD_pred the modelled range, satellite clock and troposphere
(:meth:`DoubleDifferenceEpoch.predict_single_differences`), r_a, r_b the DGPS positions and
g_b the range gradient at b. delta corrects the displacement r_b - r_a to what the carrier says:
the velocity is (r_b + delta - r_a) / (t_b - t_a), good to millimetres per second. The positions'
decimetre errors enter only through the change of the line of sight over the span (1e-4 of
them). Weighted least squares on (delta, d(c dT)) with the chi-square FDE of the solvers, so an
undetected cycle slip is excluded like any blunder; the same estimate as double differences with
their full covariance, without choosing a reference.

A velocity at epoch k combines the carrier displacement over (k-1, k+1) with the Doppler
velocities at k-1 and k+1 by Simpson's rule (:func:`simpson_velocity`): a plain central
difference errs by the jerk x h^2 / 6 (0.12 m/s on a van at 1 Hz), a one-sided one is the mean of
the interval, half an interval late. Epochs without both neighbours keep the DD Doppler. In a
filter the displacement itself is the measurement (:mod:`kinematic`).

One receiver (SPP, :class:`SingleCarrierEpoch`): the same with the undifferenced carrier, whose
prediction holds range, satellite clock (its change over the span) and troposphere; the
receiver clock change is the common unknown. The ionosphere's change over the span (mm/s; more in
a disturbed ionosphere) is not modelled: it enters the velocity as it enters the Doppler.

Continuity (:class:`LockTracker`): a segment per receiver and signal, new on a loss-of-lock flag,
a lock time that went down or did not grow with the time, a missing carrier, or a gap.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss import batch, signals
from insgps_ros.nav.gnss.chi_square import chi2_isf
from insgps_ros.nav.gnss.double_difference import DoubleDifferenceEpoch, EpochPair
from insgps_ros.nav.gnss.propagation import StandardAtmosphere, day_of_year
from insgps_ros.nav.gnss.solutions import FdeReport, SppSolution, _with_fde
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, FloatArray, ObservationEpoch
from insgps_ros.nav.gpstime import NS_PER_S

# one receiver: 4 unknowns + 2 degrees of freedom, the least with which the FDE can both detect and
# identify one undetected cycle slip (with 5 carriers a slip went through on the handheld walk)
SINGLE_MIN_SATELLITES = 6
# lock time reported by a receiver may be rounded / quantised (u-blox: ms); a lock time that grew
# by less than the elapsed time minus this means the loop restarted in between
_LOCK_TIME_SLACK_S = 0.1
_T = TypeVar("_T")


@dataclass(frozen=True, slots=True)
class TdcpConfig:
    """Settings (config/gnss.yaml ``tdcp_*``, ``phase_sigma_*``)."""

    phase_sigma_floor_m: float
    phase_sigma_elevation_m: float
    max_gap_s: float                       # a carrier unseen this long starts a new segment
    false_alarm_probability: float
    max_exclusions: int


@dataclass
class LockTracker:
    """Carrier segments of one receiver: (satellite, signal) -> segment number, per epoch."""

    max_gap_s: float
    _last: dict[tuple[str, str], tuple[int, float, int]] = field(default_factory=dict)   # ns, lock, seg
    _next: int = 0

    def update(self, epoch: ObservationEpoch) -> dict[tuple[str, str], int]:
        out: dict[tuple[str, str], int] = {}
        for obs in epoch.observations:
            key = (obs.sat_id, obs.signal)
            if not math.isfinite(obs.carrier_phase_cycles) or not obs.half_cycle_resolved:
                self._last.pop(key, None)
                continue
            last = self._last.get(key)
            new = last is None or obs.cycle_slip
            if last is not None and not new:
                dt_s = (epoch.gps_ns - last[0]) / NS_PER_S
                new = dt_s > self.max_gap_s or dt_s <= 0.0
                if not new and math.isfinite(obs.lock_time_s) and math.isfinite(last[1]):
                    new = obs.lock_time_s < last[1] + dt_s - _LOCK_TIME_SLACK_S
            if new:
                self._next += 1
                segment = self._next
            else:
                assert last is not None
                segment = last[2]
            self._last[key] = (epoch.gps_ns, obs.lock_time_s, segment)
            out[key] = segment
        return out


@dataclass
class CarrierEpoch:
    """What TDCP needs of a solved DGPS epoch: its DDs (geometry), the raw pair (carriers), the
    position and each receiver's carrier segments."""

    dd: DoubleDifferenceEpoch
    pair: EpochPair
    pos_e: FloatArray
    remote_segments: dict[tuple[str, str], int]
    master_segments: dict[tuple[str, str], int]
    _carriers: tuple[dict[str, tuple[str, float]], dict[str, tuple[str, float]]] | None = None

    def carriers(self) -> tuple[dict[str, tuple[str, float]], dict[str, tuple[str, float]]]:
        """(remote, master) carrier tables (:func:`_carriers_m`), computed once: an epoch is the
        end of one TDCP span and the start of the next."""
        if self._carriers is None:
            self._carriers = (_carriers_m(self.pair.remote), _carriers_m(self.pair.master))
        return self._carriers


@dataclass
class SingleCarrierEpoch:
    """What TDCP needs of a solved SPP epoch (one receiver): its solution (satellites at
    transmission, elevations), the epoch (carriers), the position, the carrier segments and the
    troposphere model of the solver (``atmosphere`` None: not modelled)."""

    spp: SppSolution
    epoch: ObservationEpoch
    pos_e: FloatArray
    segments: dict[tuple[str, str], int]
    atmosphere: StandardAtmosphere | None
    tropo_mapping: str
    leap_seconds: int

    def predict(self, pos_e: FloatArray, sats: list[str]) -> tuple[FloatArray, FloatArray]:
        """(range - c dt^s + troposphere (n,), d/d r (n x 3)) of ``sats`` at ``pos_e``."""
        index = {k: i for i, k in enumerate(self.spp.transmissions.keys)}
        rows = np.array([index[k] for k in sats], dtype=np.intp)
        st = self.spp.transmissions.states
        pos = np.asarray(pos_e, dtype=np.float64)
        geo = batch.geometric_ranges(st.pos_e[rows], pos)
        value = geo.range_m - SPEED_OF_LIGHT_MPS * st.clock_bias_s[rows]
        if self.atmosphere is not None:
            lat, _, h = earth.ecef_to_geodetic(pos)
            el = np.array([self.spp.elevation_rad[k] for k in sats])
            value = value + batch.tropo_delays(lat, h, el, day_of_year(self.epoch.gps_ns, self.leap_seconds),
                                               self.atmosphere, self.tropo_mapping)
        return value, geo.grad_e


@dataclass
class TdcpSolution:
    gps_ns: int                            # the epoch the velocity is for
    vel_e: FloatArray
    cov_e: FloatArray                      # 3x3 (m/s)^2
    span_s: float
    satellites: tuple[str, ...]
    residuals_m: dict[str, float]
    test_statistic: float
    dof: int
    fde: FdeReport = field(default_factory=FdeReport)


def _carriers_m(epoch: ObservationEpoch) -> dict[str, tuple[str, float]]:
    """sat_id -> (signal, carrier phase in m) of the first signal of each satellite with a carrier."""
    out: dict[str, tuple[str, float]] = {}
    isfinite = math.isfinite
    for obs in epoch.observations:
        cycles = obs.carrier_phase_cycles
        if not isfinite(cycles):
            continue
        freq = signals.observation_frequency_hz(obs)
        if isfinite(freq):
            sat = obs.sat_id
            if sat not in out:
                out[sat] = (obs.signal, cycles * SPEED_OF_LIGHT_MPS / freq)
    return out


AnyCarrier = CarrierEpoch | SingleCarrierEpoch


def _epoch_ns(c: AnyCarrier) -> int:
    return c.epoch.gps_ns if isinstance(c, SingleCarrierEpoch) else c.pair.remote.gps_ns


def tdcp_velocity_single(a: SingleCarrierEpoch, b: SingleCarrierEpoch, gps_ns: int,
                         config: TdcpConfig) -> TdcpSolution:
    """One receiver's velocity from its undifferenced carrier change between ``a`` and ``b``
    (module doc), stamped ``gps_ns``. Raises NavError with fewer than 5 continuous satellites."""
    span_s = (b.epoch.gps_ns - a.epoch.gps_ns) / NS_PER_S
    if span_s <= 0.0:
        raise NavError(f"epoch {gps_ns}: TDCP span {span_s} s")
    carriers = [_carriers_m(a.epoch), _carriers_m(b.epoch)]
    sats: list[str] = []
    for key in sorted(set(a.spp.prns) & set(b.spp.prns)):
        obs = [c.get(key) for c in carriers]
        if obs[0] is None or obs[1] is None or obs[0][0] != obs[1][0]:
            continue
        seg = (a.segments.get((key, obs[0][0])), b.segments.get((key, obs[0][0])))
        if None in seg or seg[0] != seg[1]:
            continue
        sats.append(key)
    if len(sats) < SINGLE_MIN_SATELLITES:
        raise NavError(f"epoch {gps_ns}: {len(sats)} satellites with a continuous carrier, single-receiver "
                       f"TDCP needs {SINGLE_MIN_SATELLITES}")
    dl = np.array([carriers[1][k][1] - carriers[0][k][1] for k in sats])
    pred_b, grad_b = b.predict(b.pos_e, sats)
    pred_a, _ = a.predict(a.pos_e, sats)
    el = np.array([b.spp.elevation_rad[k] for k in sats])
    var = 2.0 * batch.elevation_sigmas(el, config.phase_sigma_floor_m, config.phase_sigma_elevation_m) ** 2
    return _displacement(sats, dl - (pred_b - pred_a), grad_b, var, a.pos_e, b.pos_e, span_s, gps_ns, config,
                         SINGLE_MIN_SATELLITES)


def _displacement(sats: list[str], y_all: FloatArray, grad_b: FloatArray, var_all: FloatArray,
                  pos_a: FloatArray, pos_b: FloatArray, span_s: float, gps_ns: int,
                  config: TdcpConfig, min_satellites: int = 5) -> TdcpSolution:
    """Weighted least squares on (delta, d(c dT)) with the chi-square FDE (module doc), on at
    least ``min_satellites`` satellites after exclusions."""
    h_all = np.hstack([grad_b, np.ones((len(sats), 1))])
    row = {k: i for i, k in enumerate(sats)}

    def solve(excluded: frozenset[str]) -> tuple[TdcpSolution, float, int]:
        used = [k for k in sats if k not in excluded]
        if len(used) < min_satellites:
            raise NavError(f"fewer than {min_satellites} carriers")
        rows = np.array([row[k] for k in used], dtype=np.intp)
        h, y, w = h_all[rows], y_all[rows], 1.0 / var_all[rows]
        normal_inv = np.linalg.inv(h.T @ (h * w[:, None]))
        x = normal_inv @ (h.T @ (w * y))
        r = y - h @ x
        disp = pos_b + x[:3] - pos_a
        sol = TdcpSolution(gps_ns, disp / span_s, normal_inv[:3, :3] / span_s**2, span_s, tuple(used),
                           dict(zip(used, r.tolist(), strict=True)), float(r @ (w * r)), len(used) - 4)
        return sol, sol.test_statistic, sol.dof

    sol, report = _with_fde(solve, sats, config.false_alarm_probability, config.max_exclusions)
    if report.tested and not report.passed:
        raise NavError(f"epoch {gps_ns}: TDCP residuals inconsistent after {len(report.excluded)} exclusions")
    sol.fde = report
    return sol


def tdcp_velocity(a: CarrierEpoch, b: CarrierEpoch, gps_ns: int, config: TdcpConfig) -> TdcpSolution:
    """Velocity from the carrier change between ``a`` and ``b`` (see module doc), stamped
    ``gps_ns``. Raises NavError with fewer than 5 continuous satellites."""
    span_s = (b.pair.remote.gps_ns - a.pair.remote.gps_ns) / NS_PER_S
    if span_s <= 0.0:
        raise NavError(f"epoch {gps_ns}: TDCP span {span_s} s")
    carriers = [*a.carriers(), *b.carriers()]      # remote a, master a, remote b, master b
    keys_b = set(b.dd.remote.transmissions.keys)
    keys_a = set(a.dd.remote.transmissions.keys)
    sats: list[str] = []
    for key in sorted(keys_a & keys_b):
        obs = [c.get(key) for c in carriers]
        if any(o is None for o in obs):
            continue
        signal = obs[0][0] if obs[0] is not None else ""
        if any(o is None or o[0] != signal for o in obs):
            continue
        seg = (a.remote_segments.get((key, signal)), b.remote_segments.get((key, signal)),
               a.master_segments.get((key, signal)), b.master_segments.get((key, signal)))
        if None in seg or seg[0] != seg[1] or seg[2] != seg[3]:
            continue
        sats.append(key)
    if len(sats) < 5:
        raise NavError(f"epoch {gps_ns}: {len(sats)} satellites with a continuous carrier, TDCP needs 5")

    def phase(i: int, key: str) -> float:
        entry = carriers[i][key]
        return entry[1]

    sd_a = np.array([phase(0, k) - phase(1, k) for k in sats])
    sd_b = np.array([phase(2, k) - phase(3, k) for k in sats])
    pred_b, grad_b = b.dd.predict_single_differences(b.pos_e, sats)
    pred_a, _ = a.dd.predict_single_differences(a.pos_e, sats)
    y_all = (sd_b - sd_a) - (pred_b - pred_a)
    index = {k: i for i, k in enumerate(b.dd.remote.transmissions.keys)}
    el_r = b.dd.remote.elevation_rad[[index[k] for k in sats]]
    index_m = {k: i for i, k in enumerate(b.dd.master.transmissions.keys)}
    el_m = b.dd.master.elevation_rad[[index_m[k] for k in sats]]
    # two receivers, two epochs
    floor, term = config.phase_sigma_floor_m, config.phase_sigma_elevation_m
    var_all = 2.0 * (batch.elevation_sigmas(el_r, floor, term) ** 2
                     + batch.elevation_sigmas(el_m, floor, term) ** 2)
    return _displacement(sats, y_all, grad_b, var_all, a.pos_e, b.pos_e, span_s, gps_ns, config)


def central_velocities(items: Iterable[tuple[_T, AnyCarrier | None, FloatArray | None, FloatArray | None]],
                       config: TdcpConfig) -> Iterator[tuple[_T, TdcpSolution | None]]:
    """For a stream of (solution, carrier epoch or None, Doppler velocity or None, its
    covariance) yield (solution, TDCP velocity at it or None), one epoch late (see
    :func:`simpson_velocity`). The neighbours must be equally spaced (within 10 %: no epoch
    missing between them)."""
    prev: tuple[_T, AnyCarrier | None, FloatArray | None, FloatArray | None] | None = None
    cur: tuple[_T, AnyCarrier | None, FloatArray | None, FloatArray | None] | None = None
    for nxt in items:
        if cur is not None:
            yield cur[0], _central(prev, cur, nxt, config)
        prev, cur = cur, nxt
    if cur is not None:
        yield cur[0], None


def simpson_velocity(displacement: TdcpSolution, vel_before_e: FloatArray, cov_before: FloatArray,
                     vel_after_e: FloatArray, cov_after: FloatArray) -> TdcpSolution:
    """The velocity at the middle of a TDCP span 2h from the carrier displacement d and the
    Doppler velocities at its ends, by Simpson's rule d = h/3 (v_a + 4 v_k + v_b) + O(h^5 r^(5)):
    v_k = (3 d / h - v_a - v_b) / 4 = 1.5 d / 2h - (v_a + v_b) / 4.

    A plain central difference d / 2h errs by the jerk x h^2 / 6: on an error-free van run
    (format_sample) up to 0.12 m/s against its exact Doppler. Here the Doppler's noise enters
    with weight 1/4 per end and the carrier's with 1.5 (covariance 2.25 C_d + (C_a + C_b) / 16,
    the ends' Doppler errors independent)."""
    vel = 1.5 * displacement.vel_e - 0.25 * (vel_before_e + vel_after_e)
    cov = 2.25 * displacement.cov_e + (cov_before + cov_after) / 16.0
    return dataclasses.replace(displacement, vel_e=vel, cov_e=cov)


def _central(prev: tuple[object, AnyCarrier | None, FloatArray | None, FloatArray | None] | None,
             cur: tuple[object, AnyCarrier | None, FloatArray | None, FloatArray | None],
             nxt: tuple[object, AnyCarrier | None, FloatArray | None, FloatArray | None],
             config: TdcpConfig) -> TdcpSolution | None:
    if prev is None or prev[1] is None or cur[1] is None or nxt[1] is None:
        return None
    if prev[2] is None or prev[3] is None or nxt[2] is None or nxt[3] is None:
        return None
    before, mid, after = prev[1], cur[1], nxt[1]
    t0, t1, t2 = (_epoch_ns(c) for c in (before, mid, after))
    d1, d2 = t1 - t0, t2 - t1
    if d1 <= 0 or d2 <= 0 or abs(d1 - d2) > 0.1 * max(d1, d2):
        return None
    try:
        if isinstance(before, SingleCarrierEpoch) and isinstance(after, SingleCarrierEpoch):
            span = tdcp_velocity_single(before, after, t1, config)
        elif isinstance(before, CarrierEpoch) and isinstance(after, CarrierEpoch):
            span = tdcp_velocity(before, after, t1, config)
        else:
            return None
    except NavError:
        return None
    velocity = simpson_velocity(span, prev[2], prev[3], nxt[2], nxt[3])
    if cur[2] is not None and cur[3] is not None and not _agrees(velocity, cur[2], cur[3], config):
        return None
    return velocity


def _agrees(velocity: TdcpSolution, doppler_vel_e: FloatArray, doppler_cov_e: FloatArray,
            config: TdcpConfig) -> bool:
    """The carrier velocity against the epoch's own Doppler velocity (independent measurements
    of one velocity): chi-square test of the difference with both covariances at the solvers'
    false-alarm probability. With few satellites the carrier's own test cannot find a slip (five
    satellites leave one degree of freedom: nothing to exclude); this catches what it left (on
    the handheld walk, vertical errors of 2 m/s with five carriers)."""
    diff = velocity.vel_e - doppler_vel_e
    cov = velocity.cov_e + doppler_cov_e
    try:
        stat = float(diff @ np.linalg.solve(cov, diff))
    except np.linalg.LinAlgError:
        return False
    return stat <= chi2_isf(config.false_alarm_probability, 3)
