"""Raw samples at their own times -> the exact GPS sample grid (linear interpolation, streaming).

The compensation (:mod:`insgps_ros.nav.imu.compensation`) takes samples on a uniform grid of the
nominal rate. A DAQ whose sample clock is not GPS-locked (the simulated DAQ on a 100 ppm
oscillator, an NI board started by the PPS but running on its own crystal) samples slightly faster
or slower; the tagger gives every sample its GPS time. This resampler interpolates the values at
the grid times k T (T = 1/640 s = 1 562 500 ns, k integer, so the grid is the same in every
process) between the two samples around each. Interpolation moves a sample by at most one period
and is exact for the low-frequency content the navigation uses (vehicle dynamics < 5 Hz: the
linear-interpolation error is (pi f T)^2 / 2 < 3e-4 of the signal at 5 Hz and far below it at
1 Hz); the Butterworth after it removes what it does to the 260 Hz fork lines.

A gap (consecutive samples further apart than ``max_gap_periods``) is not bridged: the grid
points inside it are not produced and :attr:`gaps` counts it; the consumer sees the jump in the
grid times.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class GridResampler:
    def __init__(self, period_ns: int, max_gap_periods: float = 1.5) -> None:
        if period_ns <= 0:
            raise NavError(f"resampler: period {period_ns} ns must be > 0")
        self.period_ns = int(period_ns)
        self.max_gap_ns = max_gap_periods * period_ns
        self._last_t: int | None = None
        self._last_v: FloatArray | None = None
        self._emitted: int | None = None        # the last grid time produced
        self.gaps = 0

    @property
    def last_time_ns(self) -> int | None:
        """Time of the last sample taken in (None before the first)."""
        return self._last_t

    def process(self, times_ns: IntArray, values: FloatArray) -> list[tuple[IntArray, FloatArray]]:
        """Grid samples covered by this block (and its join to the previous one), as contiguous runs;
        more than one run when the data hold a gap."""
        t = np.asarray(times_ns, dtype=np.int64)
        v = np.asarray(values, dtype=np.float64)
        if len(t) == 0:
            return []
        if np.any(np.diff(t) <= 0) or (self._last_t is not None and t[0] <= self._last_t):
            raise NavError("resampler: sample times must increase")
        if self._last_t is not None and self._last_v is not None:
            t = np.concatenate([[self._last_t], t])
            v = np.vstack([self._last_v[None, :], v])
        self._last_t, self._last_v = int(t[-1]), v[-1].copy()
        p = self.period_ns
        breaks = np.flatnonzero(np.diff(t) > self.max_gap_ns) + 1
        self.gaps += len(breaks)
        out = []
        for seg_t, seg_v in zip(np.split(t, breaks), np.split(v, breaks), strict=True):
            first = -(-int(seg_t[0]) // p) * p
            if self._emitted is not None:
                first = max(first, self._emitted + p)
            last = int(seg_t[-1]) // p * p
            if last < first:
                continue
            grid = np.arange(first, last + 1, p, dtype=np.int64)
            x = (grid - seg_t[0]).astype(np.float64)
            rel = (seg_t - seg_t[0]).astype(np.float64)
            vals = np.empty((len(grid), v.shape[1]))
            for c in range(v.shape[1]):
                vals[:, c] = np.interp(x, rel, seg_v[:, c])
            out.append((grid, vals))
            self._emitted = last
        return out
