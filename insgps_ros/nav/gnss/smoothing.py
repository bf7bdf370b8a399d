"""Carrier-smoothed code: the Hatch filter (issue 13 item 4).

Per satellite and signal, the pseudorange is smoothed with the change of the carrier phase
(Hatch 1982; Kaplan & Hegarty 2017, eq. 8.92)::

    P_s(k) = a P(k) + (1 - a) (P_s(k-1) + L(k) - L(k-1)),   a = max(1 / k, dt / tau)

with L the carrier phase in metres, k the epochs since the last reset and tau the smoothing time
constant (``window_s``). The carrier's noise is millimetres, so the code noise and the
fast multipath average out over tau while the carrier carries the geometry. On one frequency the
ionosphere moves code and carrier in opposite directions: the smoothed code lags by about
2 tau dI/dt (centimetres for tau = 100 s and dI/dt < 0.1 mm/s on a quiet day); between two nearby
receivers smoothed with the same tau it cancels in the double differences.

Reset (the filter starts again from the raw code) on everything that breaks the carrier:
- a loss-of-lock flag (RINEX LLI bit 0, UBX RAWX trkStat / our ``cycle_slip``);
- a lock time that went down (u-blox reports the lock time; a new lock restarts it);
- a gap longer than ``max_gap_s`` (no phase or no epoch for that signal);
- no carrier phase, or a half cycle not resolved;
- the raw code differing from the carrier prediction by more than ``max_divergence_m`` (an
  undetected slip of hundreds of cycles, or a millisecond clock jump seen by code and not phase).

What smoothing does not do: constant multipath and reflections (a reflection delays the carrier
too, its code-minus-carrier stays constant) are not removed; and the sigmas are not lowered: the
code multipath is correlated over tens of seconds (about tau), so the config sigmas stay.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

from insgps_ros.nav.gnss import signals
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, GnssSystem, ObservationEpoch, SignalObservation
from insgps_ros.nav.gpstime import NS_PER_S


@dataclass(frozen=True, slots=True)
class HatchConfig:
    """Settings of :class:`HatchSmoother` (config/gnss.yaml ``hatch_*``)."""

    window_s: float
    max_gap_s: float
    max_divergence_m: float


@dataclass(slots=True)
class _Track:
    smoothed_m: float
    phase_m: float
    gps_ns: int
    lock_time_s: float
    epochs: int


@dataclass
class HatchSmoother:
    """Hatch filter over a stream of one receiver's epochs (state per satellite and signal)."""

    config: HatchConfig
    tracks: dict[tuple[GnssSystem, int, str], _Track] = field(default_factory=dict)
    resets: Counter[str] = field(default_factory=Counter)

    def _reset_reason(self, track: _Track | None, obs: SignalObservation, gps_ns: int,
                      phase_m: float) -> str | None:
        if track is None:
            return "start"
        if obs.cycle_slip:
            return "loss of lock"
        if math.isfinite(obs.lock_time_s) and math.isfinite(track.lock_time_s) and (
                obs.lock_time_s < track.lock_time_s):
            return "lock time reset"
        if (gps_ns - track.gps_ns) / NS_PER_S > self.config.max_gap_s:
            return "gap"
        predicted = track.smoothed_m + phase_m - track.phase_m
        if abs(obs.pseudorange_m - predicted) > self.config.max_divergence_m:
            return "code-carrier divergence"
        return None

    def smooth(self, epoch: ObservationEpoch) -> ObservationEpoch:
        """A copy of ``epoch`` with every pseudorange that has a continuous carrier smoothed (the
        input epoch and its observations are not changed)."""
        out: list[SignalObservation] = []
        tracks = self.tracks
        gps_ns = epoch.gps_ns
        window_s = self.config.window_s
        isfinite = math.isfinite
        for obs in epoch.observations:
            key = (obs.system, obs.prn, obs.signal)
            freq = obs.frequency_hz
            if not (isfinite(freq) and freq > 0):
                freq = signals.carrier_frequency_hz(obs.system, obs.signal)
            if not (isfinite(obs.pseudorange_m) and isfinite(obs.carrier_phase_cycles)
                    and isfinite(freq) and obs.half_cycle_resolved):
                if tracks.pop(key, None) is not None:
                    self.resets["no carrier"] += 1
                out.append(obs)
                continue
            phase_m = obs.carrier_phase_cycles * SPEED_OF_LIGHT_MPS / freq
            track = tracks.get(key)
            reason = self._reset_reason(track, obs, gps_ns, phase_m)
            if reason is not None or track is None:
                self.resets[reason or "start"] += 1
                tracks[key] = _Track(obs.pseudorange_m, phase_m, gps_ns, obs.lock_time_s, 1)
                out.append(obs)
                continue
            dt_s = (gps_ns - track.gps_ns) / NS_PER_S
            track.epochs += 1
            a = max(1.0 / track.epochs, dt_s / window_s)
            predicted = track.smoothed_m + phase_m - track.phase_m
            track.smoothed_m = a * obs.pseudorange_m + (1.0 - a) * predicted
            track.phase_m, track.gps_ns, track.lock_time_s = phase_m, gps_ns, obs.lock_time_s
            out.append(obs.with_pseudorange(track.smoothed_m))
        # a track seen in this epoch has gps_ns == epoch.gps_ns (gap 0): only the unseen can be stale
        max_gap_s = self.config.max_gap_s
        stale = [k for k, t in tracks.items() if (gps_ns - t.gps_ns) / NS_PER_S > max_gap_s]
        for key in stale:
            del tracks[key]
            self.resets["gap"] += 1
        return dataclasses.replace(epoch, observations=out)

    def stream(self, epochs: Iterable[ObservationEpoch]) -> Iterator[ObservationEpoch]:
        for epoch in epochs:
            yield self.smooth(epoch)
