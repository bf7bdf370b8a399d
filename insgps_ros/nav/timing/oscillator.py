"""A simulated local oscillator and its PPS edges: the truth for the clock-discipline tests and demo.

The oscillator's fractional frequency error is y(t) = y0 + w(t): a constant error (``frequency_error_ppm``,
100 ppm in the issue's test: a poor crystal) plus a random walk (``frequency_random_walk_ppb_per_rts``,
ppb/√s) and white frequency noise (``white_frequency_noise_ns_per_rts``: the phase random walk,
ns/√s). The frequency is piecewise constant on a one-second grid of true (GPS) time, so the local
reading is a continuous, piecewise-linear, strictly increasing function of GPS time, cheap to
evaluate and invert for any time, in any process, from the same seed:

    local(t) = local_at_epoch + (t - epoch) + phase(t),   phase(t) = integral of y over [epoch, t]

(both in ns). PPS edges happen at whole GPS seconds; their local timestamps carry white jitter
(``pps_jitter_sigma_ns``), drawn per edge from the seed and the edge's second, so a live and an offline
run see the same edges. Outages (no edges) and doubled edges are injected by configuration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
_CHUNK_S = 3600


@dataclass(frozen=True)
class OscillatorSettings:
    frequency_error_ppm: float = 100.0
    frequency_random_walk_ppb_per_rts: float = 2.0
    white_frequency_noise_ns_per_rts: float = 1.0
    pps_jitter_sigma_ns: float = 20_000.0
    seed: int = 11

    def __post_init__(self) -> None:
        if abs(self.frequency_error_ppm) >= 1e4:
            raise NavError(f"oscillator: frequency_error_ppm {self.frequency_error_ppm} must be below 1e4")
        for name in ("frequency_random_walk_ppb_per_rts", "white_frequency_noise_ns_per_rts",
                     "pps_jitter_sigma_ns"):
            if getattr(self, name) < 0.0:
                raise NavError(f"oscillator: {name} = {getattr(self, name)} must be >= 0")


class SimulatedOscillator:
    """Local readings of a drifting oscillator as a function of GPS time (see the module docstring)."""

    def __init__(self, settings: OscillatorSettings, epoch_gps_ns: int, local_at_epoch_ns: int) -> None:
        self.settings = settings
        self.epoch_gps_ns = int(epoch_gps_ns)
        self.local_at_epoch_ns = int(local_at_epoch_ns)
        self._phase = np.zeros(1)          # phase (ns) at whole seconds since the epoch
        self._freq_ppb = np.zeros(0)       # frequency error during second k (ppb)
        self._last_rw = 0.0
        self._knots = np.zeros(1)          # local - epoch reading at whole second k (gps_ns's search)

    def _extend(self, seconds: int) -> None:
        s = self.settings
        while len(self._freq_ppb) < seconds:
            chunk = len(self._freq_ppb) // _CHUNK_S
            rng = np.random.default_rng([s.seed, chunk])
            steps = rng.standard_normal(_CHUNK_S) * s.frequency_random_walk_ppb_per_rts
            rw = self._last_rw + np.cumsum(steps)
            white = rng.standard_normal(_CHUNK_S) * s.white_frequency_noise_ns_per_rts   # ns over 1 s
            self._last_rw = float(rw[-1])
            freq = s.frequency_error_ppm * 1e3 + rw + white
            self._freq_ppb = np.concatenate([self._freq_ppb, freq])
            self._phase = np.concatenate([self._phase, self._phase[-1] + np.cumsum(freq)])
            self._knots = np.arange(len(self._phase)) * float(NS_PER_S) + self._phase

    def _seconds_index(self, since_epoch_ns: FloatArray) -> IntArray:
        """Second index of each time; before the epoch the oscillator runs at its first second's
        frequency (index 0, extrapolated backwards), so processes started early read a clock too."""
        k = np.maximum(np.floor(since_epoch_ns / NS_PER_S), 0).astype(np.int64)
        self._extend(int(k.max(initial=0)) + 1)
        return k

    def local_ns(self, gps_ns: IntArray | int) -> IntArray:
        """Local readings at GPS times."""
        dt = np.asarray(gps_ns, dtype=np.int64) - self.epoch_gps_ns
        k = self._seconds_index(dt.astype(np.float64))
        frac_s = (dt - k * NS_PER_S) / NS_PER_S
        phase = self._phase[k] + self._freq_ppb[k] * frac_s
        out: IntArray = self.local_at_epoch_ns + dt + np.rint(phase).astype(np.int64)
        return out

    def gps_ns(self, local_ns: IntArray | int) -> IntArray:
        """GPS times at local readings (the inverse of :meth:`local_ns`, to 1 ns)."""
        rel = (np.asarray(local_ns, dtype=np.int64) - self.local_at_epoch_ns).astype(np.float64)
        # local-rel at whole second k: k*1e9 + phase[k]; find k by search, then invert the linear piece.
        guess = rel / (1.0 + self.settings.frequency_error_ppm * 1e-6)
        self._seconds_index(np.maximum(guess, 0.0) + 10 * NS_PER_S)
        knots = self._knots  # built when the tables grow, not at every call (64 Hz in the sampler)
        k = np.clip(np.searchsorted(knots, rel, side="right") - 1, 0, len(self._freq_ppb) - 1)
        # (before the epoch, rel < 0: k = 0 and frac_s < 0, the same linear piece extended)
        frac_s = (rel - knots[k]) / (NS_PER_S * (1.0 + self._freq_ppb[k] * 1e-9))
        out: IntArray = self.epoch_gps_ns + k * NS_PER_S + np.rint(frac_s * NS_PER_S).astype(np.int64)
        return out

    def frequency_error_ppb(self, gps_ns: int) -> float:
        k = self._seconds_index(np.array([float(int(gps_ns) - self.epoch_gps_ns)]))
        return float(self._freq_ppb[k[0]])


@dataclass(frozen=True)
class PpsFaults:
    """Injected faults: outages (start s after the epoch, duration s), extra (doubled) edges."""

    outages_s: Sequence[tuple[float, float]] = ()
    doubled_every_s: int = 0              # every n-th second an extra edge (0: never)
    doubled_delay_ns: int = 2_000_000     # the extra edge this long after the true one


def pps_edges(osc: SimulatedOscillator, start_s: float, end_s: float,
              faults: PpsFaults | None = None) -> list[tuple[int, int]]:
    """``(true_gps_ns, local_stamp_ns)`` of the edges at whole GPS seconds in [start_s, end_s] after
    the epoch. Outages are in seconds after the epoch; a doubled edge is a second entry with the same
    true second, ``doubled_delay_ns`` later.
    """
    faults = faults or PpsFaults()
    s = osc.settings
    first = -(-(osc.epoch_gps_ns + round(start_s * NS_PER_S)) // NS_PER_S)
    last = (osc.epoch_gps_ns + round(end_s * NS_PER_S)) // NS_PER_S
    out: list[tuple[int, int]] = []
    for sec in range(first, last + 1):
        gps = sec * NS_PER_S
        since = (gps - osc.epoch_gps_ns) / NS_PER_S
        if any(start <= since < start + dur for start, dur in faults.outages_s):
            continue
        rng = np.random.default_rng([s.seed, 1_000_003, sec])
        jitter = round(rng.standard_normal() * s.pps_jitter_sigma_ns)
        local = int(osc.local_ns(gps)[()]) + jitter
        out.append((gps, local))
        if faults.doubled_every_s and sec % faults.doubled_every_s == 0:
            out.append((gps, local + faults.doubled_delay_ns))
    return out
