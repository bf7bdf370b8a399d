"""Epoch-wise GNSS-only solutions over observation streams (what ``insgps gnss`` and the benchmark run).

For every remote epoch: SPP (position, clock, Doppler velocity) and, with a master, DGPS by DD
pseudorange and the DD-Doppler velocity at the DGPS position. Frames: ECEF metres, m/s.

Decisions (a user of a navigation system expects an answer at every epoch it can give one):
- DGPS mode: an epoch without a master epoch within ``max_pair_dt_s``, or whose double
  differences fail (fewer than 3 DDs, FDE could not restore consistency), falls back to SPP and
  is counted in ``PipelineStats.fallback_spp``; the covariance says how good each row is.
- The approximate remote position for forming the DDs is the previous solution, else the
  epoch's SPP, else the master position (the DD model converges from it for any baseline the
  double differences are meant for). It only sets elevations (mask, weights, reference) and the
  starting point of the iteration, so the SPP is computed only when no earlier solution exists
  or DGPS fails (fallback): a metre-level approximation changes the DGPS result by < 1e-6 m.
- Epochs with no solution at all (fewer than 4 satellites, no ephemeris) are skipped and counted
  by reason; the stream goes on.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss.double_difference import (
    DdConfig,
    EpochPair,
    PairingStats,
    ReferenceSelector,
    form_double_differences,
    match_epochs,
)
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.solutions import (
    DdVelocitySolution,
    DgpsSolution,
    SolverConfig,
    SppSolution,
    dd_doppler_velocity,
    dgps_position,
    single_point_position,
)
from insgps_ros.nav.gnss.tdcp import (
    CarrierEpoch,
    LockTracker,
    SingleCarrierEpoch,
    TdcpConfig,
    TdcpSolution,
    central_velocities,
)
from insgps_ros.nav.gnss.types import FloatArray, ObservationEpoch
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS

log = logging.getLogger(__name__)


@dataclass
class EpochSolution:
    gps_ns: int
    mode: str                              # "dgps" or "spp"
    pos_e: FloatArray
    pos_cov_e: FloatArray                  # 3x3 m^2
    vel_e: FloatArray | None
    vel_cov_e: FloatArray | None
    n_satellites: int
    spp: SppSolution | None = None
    dgps: DgpsSolution | None = None
    dd_velocity: DdVelocitySolution | None = None
    carrier: CarrierEpoch | SingleCarrierEpoch | None = None    # what TDCP needs
    tdcp: TdcpSolution | None = None       # the velocity's source when set (else the Doppler)


@dataclass
class PipelineStats:
    epochs: int = 0
    solved: Counter[str] = field(default_factory=Counter)
    fallback_spp: int = 0
    skipped: Counter[str] = field(default_factory=Counter)
    pairing: PairingStats = field(default_factory=PairingStats)
    reference_switches: int = 0
    tdcp_velocities: int = 0               # DGPS epochs whose velocity is the TDCP one


def _spp(epoch: ObservationEpoch, store: EphemerisStore, solver: SolverConfig,
         iono: KlobucharCoefficients, initial: FloatArray | None,
         stats: PipelineStats) -> SppSolution | None:
    try:
        return single_point_position(epoch, store, solver, iono, initial)
    except NavError as err:
        stats.skipped["SPP: " + _reason(err)] += 1
        log.debug("epoch %d: SPP failed: %s", epoch.gps_ns, err)
        return None


def _reason(err: NavError) -> str:
    text = str(err)
    return text.split(": ", 1)[1] if ": " in text else text


def _from_spp(sol: SppSolution) -> EpochSolution:
    vel_cov = None if sol.vel_cov_e is None else sol.vel_cov_e[:3, :3]
    return EpochSolution(sol.gps_ns, "spp", sol.pos_e, sol.cov_e[:3, :3], sol.vel_e, vel_cov,
                         len(sol.prns), spp=sol)


def spp_solutions(epochs: Iterable[ObservationEpoch], store: EphemerisStore, solver: SolverConfig,
                  iono: KlobucharCoefficients, stats: PipelineStats | None = None,
                  tdcp: TdcpConfig | None = None) -> Iterator[EpochSolution]:
    """SPP with the Doppler velocity at every epoch; with ``tdcp`` the velocity of an epoch whose
    neighbours have a continuous carrier and a Doppler velocity is the receiver's own
    time-differenced carrier combined with them instead (:mod:`tdcp`, one epoch late)."""
    solutions = _spp_solutions(epochs, store, solver, iono, stats, None if tdcp is None else tdcp.max_gap_s)
    return _with_tdcp(solutions, lambda s: s.vel_e is not None, tdcp, stats)


def _with_tdcp(solutions: Iterator[EpochSolution], has_velocity: Callable[[EpochSolution], bool],
               tdcp: TdcpConfig | None, stats: PipelineStats | None) -> Iterator[EpochSolution]:
    """``solutions`` as they are without ``tdcp``; with it, the velocity of a solution whose
    neighbours have a continuous carrier and a Doppler velocity (``has_velocity``: the one
    TDCP may be combined with) replaced by the time-differenced carrier one (:mod:`tdcp`,
    one epoch late), counted in ``stats.tdcp_velocities``."""
    if tdcp is None:
        yield from solutions
        return
    items = ((s, s.carrier, s.vel_e, s.vel_cov_e) if has_velocity(s) else (s, None, None, None)
             for s in solutions)
    for sol, velocity in central_velocities(items, tdcp):
        if velocity is not None:
            sol.vel_e, sol.vel_cov_e, sol.tdcp = velocity.vel_e, velocity.cov_e, velocity
            if stats is not None:
                stats.tdcp_velocities += 1
        yield sol


def _spp_solutions(epochs: Iterable[ObservationEpoch], store: EphemerisStore, solver: SolverConfig,
                   iono: KlobucharCoefficients, stats: PipelineStats | None,
                   carrier_max_gap_s: float | None) -> Iterator[EpochSolution]:
    stats = stats if stats is not None else PipelineStats()
    tracker = None if carrier_max_gap_s is None else LockTracker(carrier_max_gap_s)
    atmosphere = solver.atmosphere if solver.apply_troposphere else None
    last: FloatArray | None = None
    for epoch in epochs:
        stats.epochs += 1
        segments = None if tracker is None else tracker.update(epoch)
        sol = _spp(epoch, store, solver, iono, last, stats)
        if sol is None:
            continue
        last = sol.pos_e
        stats.solved["spp"] += 1
        out = _from_spp(sol)
        if segments is not None:
            out.carrier = SingleCarrierEpoch(sol, epoch, sol.pos_e, segments, atmosphere,
                                             solver.tropo_mapping, DEFAULT_LEAP_SECONDS)
        yield out


def dgps_solutions(remote: Iterable[ObservationEpoch], master: Iterable[ObservationEpoch],
                   master_pos_e: FloatArray, store: EphemerisStore, solver: SolverConfig, dd: DdConfig,
                   iono: KlobucharCoefficients, stats: PipelineStats | None = None,
                   tdcp: TdcpConfig | None = None) -> Iterator[EpochSolution]:
    """DGPS with the DD-Doppler velocity at every paired epoch (SPP where it fails); with
    ``tdcp`` the velocity of an epoch whose neighbours have a continuous carrier and a Doppler
    velocity is the time-differenced carrier combined with them instead (:mod:`tdcp`; the
    stream is then one epoch late). Carrier
    segments are tracked on the epochs seen here: a master epoch never paired is not seen (its
    slip flags neither), the lock-time and chi-square checks of :mod:`tdcp` remain."""
    solutions = _dgps_solutions(remote, master, master_pos_e, store, solver, dd, iono, stats,
                                None if tdcp is None else tdcp.max_gap_s)
    return _with_tdcp(solutions, lambda s: s.dd_velocity is not None, tdcp, stats)


def _dgps_solutions(remote: Iterable[ObservationEpoch], master: Iterable[ObservationEpoch],
                    master_pos_e: FloatArray, store: EphemerisStore, solver: SolverConfig, dd: DdConfig,
                    iono: KlobucharCoefficients, stats: PipelineStats | None,
                    carrier_max_gap_s: float | None) -> Iterator[EpochSolution]:
    stats = stats if stats is not None else PipelineStats()
    trackers = None if carrier_max_gap_s is None else (LockTracker(carrier_max_gap_s),
                                                        LockTracker(carrier_max_gap_s))
    selector = ReferenceSelector(dd.reference_min_elevation_rad, dd.reference_switch_margin_rad)
    last: FloatArray | None = None
    master_pos = np.asarray(master_pos_e, dtype=np.float64)
    dd_counts: Counter[str] = Counter()
    for rem, mas in match_epochs(remote, master, dd.max_pair_dt_s, stats.pairing):
        stats.epochs += 1
        spp: SppSolution | None = None
        solution: EpochSolution | None = None
        segments = None
        if trackers is not None and mas is not None:
            segments = (trackers[0].update(rem), trackers[1].update(mas))
        if mas is not None:
            if last is None:
                spp = _spp(rem, store, solver, iono, None, stats)
            approx = last if last is not None else (spp.pos_e if spp is not None else master_pos)
            try:
                dde = form_double_differences(EpochPair(rem, mas), store, master_pos, approx, dd,
                                              selector, counts=dd_counts)
                pos = dgps_position(dde, approx, solver, dict(selector.current))
                vel: DdVelocitySolution | None = None
                try:
                    vel = dd_doppler_velocity(pos.dd, pos.pos_e, solver, dict(selector.current))
                except NavError as err:
                    stats.skipped["DD velocity: " + _reason(err)] += 1
                solution = EpochSolution(rem.gps_ns, "dgps", pos.pos_e, pos.cov_e,
                                         None if vel is None else vel.vel_e,
                                         None if vel is None else vel.cov_e,
                                         len(pos.prns) + 1, spp=spp, dgps=pos, dd_velocity=vel)
                if segments is not None:
                    solution.carrier = CarrierEpoch(pos.dd, EpochPair(rem, mas), pos.pos_e, *segments)
            except NavError as err:
                stats.skipped["DGPS: " + _reason(err)] += 1
                log.debug("epoch %d: DGPS failed: %s", rem.gps_ns, err)
        if solution is None:
            if spp is None:
                spp = _spp(rem, store, solver, iono, last, stats)
            if spp is not None:
                solution = _from_spp(spp)
                stats.fallback_spp += 1
        if solution is None:
            continue
        last = solution.pos_e
        stats.solved[solution.mode] += 1
        stats.reference_switches = selector.switches
        yield solution
    for reason, n in dd_counts.items():
        stats.skipped["DD satellite: " + reason] += n


def enu_sigmas(cov_e: FloatArray | None, pos_e: FloatArray) -> tuple[float, float, float]:
    """Standard deviations east, north, up of a 3x3 ECEF covariance (nan when absent)."""
    from insgps_ros.nav.gnss.solutions import cov_enu

    if cov_e is None:
        return math.nan, math.nan, math.nan
    c = cov_enu(cov_e, pos_e)
    return math.sqrt(c[0, 0]), math.sqrt(c[1, 1]), math.sqrt(c[2, 2])
