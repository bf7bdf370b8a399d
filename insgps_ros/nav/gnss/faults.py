"""GNSS fault injection on simulated observables (the fault-injection suite, issue 14 item 2).

Applied to the epochs :func:`insgps_ros.nav.gnss.simulate.simulate` makes, before they reach a
filter: what a receiver or a base link would do wrong. Times are seconds after ``start_gps_ns``.

- ``remote_outages_s`` / ``master_outages_s``: (start, end) windows without any epoch of that
  receiver (a tunnel; a base link down);
- ``satellite_limit``: (start, end, n) windows where the remote tracks only its ``n`` highest
  satellites by C/N0 (the strongest signals survive an urban canyon);
- ``pseudorange_blunders``: (time, prn, metres) added to one remote pseudorange at the epoch nearest
  the time, if that epoch is within half an epoch interval of it (a multipath or receiver blunder;
  the epochs may come in chunks, as the simulated receivers make them: a chunk without the time
  gets none);
- ``removed_after``: (time, prn) a satellite gone from both receivers from that time on (it sets,
  or is masked for good: the DD reference satellite when it is the highest);
- :func:`bad_ephemeris`: a broadcast set whose clock term is off by ``range_error_m`` while its
  health word says healthy (what a receiver relays when the control segment uploaded bad data).

:class:`RankedFaults` names the satellites by rank instead (1 = the strongest the remote receives
at that time: the highest, the DD reference), as a config file can (config/gnss_sim.yaml, the
simulated receivers of ``insgps run --simulate``); :func:`resolve` turns it into PRNs.

Pure functions: no rclpy, no files.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from itertools import pairwise

from insgps_ros.nav.gnss.types import GpsEphemeris, ObservationEpoch
from insgps_ros.nav.gpstime import NS_PER_S

SPEED_OF_LIGHT_MPS = 299_792_458.0


@dataclass(frozen=True)
class GnssFaults:
    remote_outages_s: Sequence[tuple[float, float]] = ()
    master_outages_s: Sequence[tuple[float, float]] = ()
    satellite_limit: Sequence[tuple[float, float, int]] = ()
    pseudorange_blunders: Sequence[tuple[float, int, float]] = ()
    removed_after: Sequence[tuple[float, int]] = ()


def _t(epoch: ObservationEpoch, start_gps_ns: int) -> float:
    return (epoch.gps_ns - start_gps_ns) / NS_PER_S


def apply(epochs: Sequence[ObservationEpoch], faults: GnssFaults, start_gps_ns: int,
          remote: bool) -> list[ObservationEpoch]:
    """The epochs of one receiver with the faults in; the inputs are not modified."""
    outages = faults.remote_outages_s if remote else faults.master_outages_s
    blunders = {}
    if remote and faults.pseudorange_blunders and epochs:
        times = [_t(e, start_gps_ns) for e in epochs]
        steps = [b - a for a, b in pairwise(times) if b > a]
        half = 0.5 * min(steps) if steps else float("inf")
        for at, prn, metres in faults.pseudorange_blunders:
            nearest = min(range(len(epochs)), key=lambda i: abs(times[i] - at))
            if abs(times[nearest] - at) <= half:
                blunders[(nearest, prn)] = metres
    out = []
    for i, epoch in enumerate(epochs):
        t = _t(epoch, start_gps_ns)
        if any(a <= t < b for a, b in outages):
            continue
        obs = [o for o in epoch.observations
               if not any(t >= at and o.prn == prn for at, prn in faults.removed_after)]
        if remote:
            for a, b, n in faults.satellite_limit:
                if a <= t < b:
                    keep = {o.prn for o in sorted(obs, key=lambda o: -o.cn0_dbhz)[:n]}
                    obs = [o for o in obs if o.prn in keep]
            obs = [replace(o, pseudorange_m=o.pseudorange_m + blunders[(i, o.prn)])
                   if (i, o.prn) in blunders else o for o in obs]
        out.append(replace(epoch, observations=obs))
    return out


def bad_ephemeris(eph: GpsEphemeris, range_error_m: float) -> GpsEphemeris:
    """``eph`` with its clock bias term off by ``range_error_m`` (metres of range) and flagged healthy."""
    return replace(eph, af0_s=eph.af0_s + range_error_m / SPEED_OF_LIGHT_MPS, health=0)


@dataclass(frozen=True)
class RankedFaults:
    """Faults with the satellites named by rank at a time (1 = the strongest the remote receives).

    ``remote_outages_s`` are the simulator's (``SimulationConfig.remote_outages_s``: epochs
    without satellites), not listed here. Times in seconds from the first epoch.
    """

    master_outages_s: Sequence[tuple[float, float]] = ()
    satellite_limit: Sequence[tuple[float, float, int]] = ()
    pseudorange_blunders: Sequence[tuple[float, int, float]] = ()   # (time, rank, metres)
    satellite_sets: Sequence[tuple[float, int]] = ()                 # (time, rank): gone from then on
    bad_clocks: Sequence[tuple[float, int, float]] = ()              # (time, rank, metres), healthy flag

    @property
    def empty(self) -> bool:
        return not (self.master_outages_s or self.satellite_limit or self.pseudorange_blunders
                    or self.satellite_sets or self.bad_clocks)


def resolve(faults: RankedFaults, prn_of_rank: Callable[[float, int], int]
            ) -> tuple[GnssFaults, dict[int, float]]:
    """(the faults by PRN, PRN -> broadcast clock error in metres); ``prn_of_rank(t_s, rank)``."""
    by_prn = GnssFaults(
        master_outages_s=tuple(faults.master_outages_s),
        satellite_limit=tuple(faults.satellite_limit),
        pseudorange_blunders=tuple((t, prn_of_rank(t, r), m) for t, r, m in faults.pseudorange_blunders),
        removed_after=tuple((t, prn_of_rank(t, r)) for t, r in faults.satellite_sets),
    )
    return by_prn, {prn_of_rank(t, r): m for t, r, m in faults.bad_clocks}
