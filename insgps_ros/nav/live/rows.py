"""64 Hz compensated rows from raw samples with GPS times: the input both live nodes share.

Raw samples -> :class:`~.resample.GridResampler` (the exact 640 Hz GPS grid) ->
:class:`~insgps_ros.nav.imu.compensation.ImuCompensator` -> rows *without* the filter's feedback
(the engine subtracts its own estimates: :mod:`insgps_ros.nav.filter.engine`) kept for a window.
A gap in the samples, or sample times that go back (the clock model jumped), restarts the low-pass
at the next sample and the store at the next row; the caller learns it from ``joined = False``.

Units (RawImuBlock ``units``, DESIGN.md "Files that users bring"): raw DAQ volts get the channel
calibration and the sensor compensation of this unit (the compensator the builder is given);
samples already in engineering units (rad/s, m/s², °C) are used as they are (low-pass and
averaging only; the filter estimates the residual biases), exactly as ``insgps replay`` does. A
change of units inside a stream restarts the chain like a gap (one physical unit per stream).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter.engine import ImuRows
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.compensation import ImuCompensator, SensorCompensation
from insgps_ros.nav.live.resample import GridResampler

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def first_on_output_grid(grid_ns: IntArray, group_ns: int) -> int | None:
    """Index of the first sample that starts an averaging group on the absolute GPS grid of the
    output rate (None: none in these samples). Every consumer of the samples (both live nodes, the
    offline replay) starts its groups there after a (re)start, so rows are at the same times in
    every process and a block cut there completes one."""
    keep = np.asarray(grid_ns, dtype=np.int64) % group_ns == 0
    return int(np.argmax(keep)) if keep.any() else None


class RowStore:
    """64 Hz rows in time order, trimmed to a window; contiguous (a gap clears it).

    Appended in place into arrays with room to spare (a 64 Hz block copies its own rows, not the
    window: with 120 s kept, ~430 kB a block before); :attr:`t`, :attr:`w`, :attr:`f` and
    :meth:`rows` are views. A view handed out earlier keeps its rows: appends write past it only,
    and a restart, a trim or a growth moves the rows to new arrays.
    """

    def __init__(self, dt_ns: int, keep_ns: int) -> None:
        self.dt_ns = dt_ns
        self.keep_ns = keep_ns
        self._n = 0
        self._t = np.empty(0, np.int64)
        self._w = np.empty((0, 3))
        self._f = np.empty((0, 3))

    @property
    def t(self) -> IntArray:
        return self._t[: self._n]

    @property
    def w(self) -> FloatArray:
        return self._w[: self._n]

    @property
    def f(self) -> FloatArray:
        return self._f[: self._n]

    def _move(self, first: int, last: int, capacity: int) -> None:
        """Rows first..last-1 into new arrays of ``capacity`` rows."""
        t, w, f = np.empty(capacity, np.int64), np.empty((capacity, 3)), np.empty((capacity, 3))
        n = last - first
        t[:n], w[:n], f[:n] = self._t[first:last], self._w[first:last], self._f[first:last]
        self._t, self._w, self._f, self._n = t, w, f, n

    def add(self, t: IntArray, w: FloatArray, f: FloatArray) -> bool:
        """Append; False (and the store restarts with these rows) when they do not follow on."""
        joined = True
        n, m = self._n, len(t)
        if n and m and int(t[0]) - int(self._t[n - 1]) != self.dt_ns:
            self._move(0, 0, 0)
            n = 0
            joined = False
        if n + m > len(self._t):
            self._move(0, n, max(2 * (n + m), 64))
        self._t[n : n + m], self._w[n : n + m], self._f[n : n + m] = t, w, f
        self._n = n = n + m
        if n and int(self._t[n - 1]) - int(self._t[0]) > 1.25 * self.keep_ns:
            cut = int(np.searchsorted(self._t[:n], int(self._t[n - 1]) - self.keep_ns))
            self._move(cut, n, 2 * (n - cut))
        return joined

    def rows(self) -> ImuRows:
        return ImuRows(self.t, self.w, self.f, self.dt_ns)

    @property
    def start_ns(self) -> int:
        return int(self.t[0]) - self.dt_ns if len(self.t) else 0

    @property
    def end_ns(self) -> int:
        return int(self.t[-1]) if len(self.t) else 0


class RowBuilder:
    def __init__(self, compensator: ImuCompensator, history_s: float) -> None:
        self.compensator = compensator
        design = compensator.averager.design
        self.resampler = GridResampler(design.sample_period_ns)
        self.store = RowStore(design.output_period_ns, round(history_s * NS_PER_S))
        self.counts: Counter[str] = Counter()
        self._group_ns = design.sample_period_ns * design.average
        # the unit's calibration, for volts; engineering units: identity (module docstring)
        self._volts_calibration = (compensator.channels, compensator.comp)
        self._identity = SensorCompensation()
        self.volts: bool | None = None

    def _set_units(self, volts: bool) -> bool:
        """Switch the compensation to the block's units; False when they changed mid-stream."""
        if volts == self.volts:
            return True
        changed = self.volts is not None
        self.volts = volts
        c = self.compensator
        if volts:
            c.channels, c.comp = self._volts_calibration
            if c.channels is None:
                raise NavError("IMU samples in volts, but no channel calibration is configured")
        else:
            c.channels, c.comp = None, self._identity
        if changed:
            self.counts["units_changed"] += 1
            self.resampler = GridResampler(self.resampler.period_ns)
            c.averager.reset()
            return False
        return True

    def add_samples(self, times_ns: IntArray, samples: FloatArray, volts: bool = True) -> tuple[int, bool]:
        """(new rows, joined): joined is False when the new rows do not follow the stored ones.
        ``volts``: the samples are raw DAQ volts (else engineering units; module docstring)."""
        new = 0
        joined = self._set_units(volts)
        averager = self.compensator.averager
        t = np.asarray(times_ns, dtype=np.int64)
        last = self.resampler.last_time_ns
        if len(t) and last is not None and int(t[0]) <= last:
            # the sample times went back: the clock model jumped (the first PPS edge after a free run
            # on coarse time, a re-acquisition). Start over from these samples, not across the jump.
            self.counts["time_jumps_back"] += 1
            self.resampler = GridResampler(self.resampler.period_ns)
            averager.reset()
            joined = False
        for grid, values in self.resampler.process(t, samples):
            if averager.next_sample_ns is not None and int(grid[0]) != averager.next_sample_ns:
                self.counts["sample_gaps"] += 1
                averager.reset()  # restart the low-pass after the gap
            if averager.next_sample_ns is None:
                start = first_on_output_grid(grid, self._group_ns)
                if start is None:
                    continue
                grid, values = grid[start:], values[start:]
            block = self.compensator.process(int(grid[0]), values)
            if len(block) == 0:
                continue
            w = block.omega_ib_b + self.compensator.gyro_drift_b
            f = block.f_b + self.compensator.accel_bias_b
            if not self.store.add(block.gps_ns_end, w, f):
                self.counts["row_gaps"] += 1
                joined = False
            new += len(block)
        return new, joined
