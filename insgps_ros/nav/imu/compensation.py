"""Inertial sensor error compensation (§3.2, fig. 3.1): 640 Hz raw channels -> 64 Hz body rates.

Chain, per channel of the seven (gyro x y z, accel x y z, temperature; the RawImuBlock order):

1. Low-pass (§3.2.1): third-order Butterworth at 640 Hz, as second-order sections
   (scipy.signal.butter + sosfilt, bit for bit, by :mod:`insgps_ros.nav.imu.iir`, which spares
   the process the 0.8-1 s import of scipy.signal; the filter state ``zi`` is carried across
   blocks, and the first sample initializes it to the steady state of a constant input, so there
   is no start transient).
2. Average of 10 consecutive filtered samples -> 64 Hz (§3.2.1). Groups start at the first sample
   fed. The sum runs in a fixed order over the buffered samples, so the output is bitwise the same
   whether the input comes sample by sample or in blocks of any size (tested).
3. Channel calibration (volts -> rad/s, m/s^2, °C) when the input is raw DAQ volts.
4. Temperature compensation (§3.2.2): gyro drift and accelerometer bias are polynomials of the
   (filtered, averaged) temperature channel, fitted from static data by
   :mod:`insgps_ros.nav.imu.calibration`.
5. Scale factor and misalignment (§3.2.3, eqs. 3.4, 3.5): the sensors measure (I + E)·x, so the
   compensation applies (I + E)^-1 exactly (not the first-order I - E).
6. Feedback: the integration filter's gyro drift and accelerometer bias estimates (body axes,
   rad/s and m/s^2) are subtracted last: omega_ib^b = (I + E_g)^-1 (omega~ - d(T)) - d_filter.

Time stamps. Sample n of a block is valid at t_n = t_0 + n T (T = 1/640 s = 1 562 500 ns). A
64 Hz output is the mean over the 10 cells [t_n - T/2, t_n + T/2] of its samples, i.e. over an
interval of 1/64 s ending at t_last + T/2. The Butterworth delays low frequencies by its DC group
delay tau (8.108 samples = 12.668 ms at 25 Hz cut-off); the output is stamped with the end of its
interval minus tau, rounded to the ns: ``gps_ns_end = t_first + 9.5 T - tau``. A ramp input then
comes out exactly at its true mean over the stamped interval (tested). The delay is not constant
with frequency: at 5 Hz it is 0.28 ms longer, at 10 Hz 1.3 ms (scipy.signal.group_delay); vehicle
dynamics are below a few Hz.

Cut-off: the thesis gives none. 25 Hz passes vehicle dynamics (< 5 Hz; droop < 0.001 dB, delay
flat to 0.3 ms there) and, with the 10-sample average (zeros at multiples of 64 Hz), attenuates
the 260 Hz fork lines by about 100 dB (they alias to 4 Hz at 64 Hz output) and noise above the
32 Hz output Nyquist by > 10 dB. Figures: benchmarks/bench_ins.py; config/mechanization.yaml.

Units: SI and rad inside; polynomial coefficients in SI (rad/s, m/s^2 per °C^i).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu import iir

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
NUM_CHANNELS = 7
GYRO = slice(0, 3)
ACCEL = slice(3, 6)
TEMP = 6


@dataclass(frozen=True)
class LowpassDesign:
    """Butterworth low-pass and averaging: rates in Hz."""

    sample_rate_hz: float = 640.0
    cutoff_hz: float = 25.0
    order: int = 3
    average: int = 10

    def __post_init__(self) -> None:
        if not 0.0 < self.cutoff_hz < self.sample_rate_hz / 2.0:
            raise NavError(f"low-pass: cutoff_hz {self.cutoff_hz} must be in (0, {self.sample_rate_hz / 2})")
        if self.order < 1 or self.average < 1:
            raise NavError(f"low-pass: order {self.order} and average {self.average} must be >= 1")
        period = NS_PER_S / self.sample_rate_hz
        if abs(period - round(period)) > 1e-6:
            raise NavError(f"low-pass: sample_rate_hz {self.sample_rate_hz} has no whole-ns period")

    @functools.cached_property
    def sos(self) -> FloatArray:
        # cached: butter() costs ~2 ms, and end_offset_ns (every compensated block) goes through it
        return iir.butter_lowpass_sos(self.order, self.cutoff_hz, self.sample_rate_hz)

    @property
    def sample_period_ns(self) -> int:
        return round(NS_PER_S / self.sample_rate_hz)

    @property
    def output_period_ns(self) -> int:
        return self.sample_period_ns * self.average

    @property
    def delay_samples(self) -> float:
        return dc_group_delay_samples(self.sos)

    @property
    def delay_ns(self) -> int:
        return round(self.delay_samples * NS_PER_S / self.sample_rate_hz)

    @property
    def end_offset_ns(self) -> int:
        """gps_ns_end of an output minus the time of its first sample: (average - 1/2) T - tau."""
        return round((self.average - 0.5) * NS_PER_S / self.sample_rate_hz) - self.delay_ns


def dc_group_delay_samples(sos: FloatArray) -> float:
    """Group delay at zero frequency, in samples, of a filter in second-order sections.

    For H(z) = sum b_k z^-k / sum a_k z^-k: tau(0) = sum k b_k / sum b_k - sum k a_k / sum a_k,
    summed over the sections (exact; checked against scipy.signal.group_delay in the tests).
    """
    k = np.arange(3)
    total = 0.0
    for sec in np.asarray(sos, dtype=np.float64):
        b, a = sec[:3], sec[3:]
        total += float(k @ b / b.sum() - k @ a / a.sum())
    return total


@dataclass(frozen=True)
class AveragedBlock:
    """64 Hz interval means of the seven channels (input units), stamped with their interval end."""

    gps_ns_end: IntArray
    values: FloatArray
    dt_ns: int

    def __len__(self) -> int:
        return len(self.gps_ns_end)


def _empty_block(dt_ns: int) -> AveragedBlock:
    return AveragedBlock(np.empty(0, np.int64), np.empty((0, NUM_CHANNELS)), dt_ns)


class LowpassAverager:
    """Streaming Butterworth low-pass + N-sample average over blocks of raw samples.

    ``process(first_gps_ns, samples)`` takes consecutive blocks (rows: samples, columns: the seven
    channels). A block whose first time is not the next sample time (within ``tolerance_ns``) is a
    gap: NavError, unless :meth:`reset` was called (then filtering restarts at that block).
    """

    def __init__(self, design: LowpassDesign = LowpassDesign(), tolerance_ns: int = 100_000) -> None:
        self.design = design
        self.tolerance_ns = int(tolerance_ns)
        self._sos = design.sos
        self._zi_unit = iir.sosfilt_zi(self._sos)  # (sections, 2) for a unit step
        self._end_offset_ns = design.end_offset_ns  # a property that evaluates the filter's delay
        self.reset()

    def reset(self) -> None:
        self._zi: FloatArray | None = None
        self._pending = np.empty((0, NUM_CHANNELS))
        self._pending_first_ns = 0
        self._next_ns: int | None = None

    @property
    def next_sample_ns(self) -> int | None:
        """GPS time expected for the next input sample (None before the first block)."""
        return self._next_ns

    def process(self, first_gps_ns: int, samples: FloatArray) -> AveragedBlock:
        x = np.asarray(samples, dtype=np.float64)
        period = self.design.sample_period_ns
        if x.ndim != 2 or x.shape[1] != NUM_CHANNELS:
            raise NavError(f"low-pass: samples must be (n, {NUM_CHANNELS}), got shape {x.shape}")
        if len(x) == 0:
            return _empty_block(self.design.output_period_ns)
        if not np.all(np.isfinite(x)):
            bad = int(np.argwhere(~np.isfinite(x))[0, 0])
            raise NavError(f"low-pass: non-finite sample at GPS ns {first_gps_ns + bad * period}")
        first_gps_ns = int(first_gps_ns)
        if self._next_ns is None:
            self._zi = self._zi_unit[:, :, None] * x[0][None, None, :]
            self._pending_first_ns = first_gps_ns
        else:
            if abs(first_gps_ns - self._next_ns) > self.tolerance_ns:
                raise NavError(f"low-pass: gap in the samples: expected GPS ns {self._next_ns}, got "
                               f"{first_gps_ns} ({(first_gps_ns - self._next_ns) / period:+.2f} samples)")
            first_gps_ns = self._next_ns  # keep the nominal grid; jitter within tolerance is ignored
        assert self._zi is not None      # set by the first block
        y, self._zi = iir.sosfilt(self._sos, x, self._zi)
        self._next_ns = first_gps_ns + len(x) * period
        buf = np.concatenate([self._pending, y]) if len(self._pending) else y
        n_avg = self.design.average
        m = len(buf) // n_avg
        groups = buf[: m * n_avg].reshape(m, n_avg, NUM_CHANNELS)
        total = groups[:, 0].copy()
        for i in range(1, n_avg):  # fixed summation order: block-size invariant to the bit
            total += groups[:, i]
        means = total / n_avg
        first = self._pending_first_ns
        ends = first + np.arange(m, dtype=np.int64) * self.design.output_period_ns + self._end_offset_ns
        self._pending = buf[m * n_avg:].copy()
        self._pending_first_ns = first + m * self.design.output_period_ns
        return AveragedBlock(ends, means, self.design.output_period_ns)


@dataclass(frozen=True)
class ChannelCalibration:
    """Raw DAQ volts -> engineering units: units = (volts - offset_V) / scale_V_per_unit.

    Units per channel: rad/s (gyros), m/s^2 (accelerometers), °C (temperature).
    """

    scale_V_per_unit: FloatArray
    offset_V: FloatArray

    def __post_init__(self) -> None:
        for name in ("scale_V_per_unit", "offset_V"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.shape != (NUM_CHANNELS,) or not np.all(np.isfinite(v)):
                raise NavError(f"channel calibration: {name} must be {NUM_CHANNELS} finite numbers")
            object.__setattr__(self, name, v)
        if np.any(self.scale_V_per_unit == 0.0):
            raise NavError(f"channel calibration: zero scale in {self.scale_V_per_unit.tolist()}")

    def to_units(self, volts: FloatArray) -> FloatArray:
        out: FloatArray = (np.asarray(volts, dtype=np.float64) - self.offset_V) / self.scale_V_per_unit
        return out

    def to_volts(self, units: FloatArray) -> FloatArray:
        out: FloatArray = np.asarray(units, dtype=np.float64) * self.scale_V_per_unit + self.offset_V
        return out


def error_matrix(scale_error: FloatArray, misalignment_rad: FloatArray) -> FloatArray:
    """E of eqs. 3.4/3.5 from [dKx, dKy, dKz] and misalignments in the order
    [theta_xy, theta_xz, theta_yx, theta_yz, theta_zx, theta_zy].

        E = [[ dKx,      theta_xz, -theta_xy],
             [-theta_yz, dKy,       theta_yx],
             [ theta_zy, -theta_zx, dKz     ]]

    The sensor outputs (I + E) x for the true x (rad, dimensionless scale errors).
    """
    k = np.asarray(scale_error, dtype=np.float64)
    t = np.asarray(misalignment_rad, dtype=np.float64)
    if k.shape != (3,) or t.shape != (6,):
        raise NavError(f"error matrix: need 3 scale errors and 6 misalignments, got {k.shape}, {t.shape}")
    txy, txz, tyx, tyz, tzx, tzy = t
    return np.array([[k[0], txz, -txy], [-tyz, k[1], tyx], [tzy, -tzx, k[2]]])


def _poly_array(p: FloatArray) -> FloatArray:
    a = np.atleast_2d(np.asarray(p, dtype=np.float64))
    if a.shape[0] != 3 or not np.all(np.isfinite(a)):
        raise NavError(f"sensor compensation: temperature polynomials must be 3 rows, got shape {a.shape}")
    return a


@dataclass(frozen=True)
class SensorCompensation:
    """Calibration applied to the 64 Hz means (config/mechanization.yaml), SI units.

    ``gyro_drift_poly[i, k]``: coefficient of (T - temp_ref_C)^k of gyro i's drift, rad/s per °C^k;
    ``accel_bias_poly`` likewise in m/s^2. ``gyro_error`` and ``accel_error``: E of eqs. 3.5, 3.4.
    """

    temp_ref_C: float = 25.0
    gyro_drift_poly: FloatArray = field(default_factory=lambda: np.zeros((3, 1)))
    accel_bias_poly: FloatArray = field(default_factory=lambda: np.zeros((3, 1)))
    gyro_error: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))
    accel_error: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))
    gyro_inverse: FloatArray = field(init=False, repr=False)   # (I + E_g)^-1
    accel_inverse: FloatArray = field(init=False, repr=False)  # (I + E_a)^-1

    def __post_init__(self) -> None:
        object.__setattr__(self, "gyro_drift_poly", _poly_array(self.gyro_drift_poly))
        object.__setattr__(self, "accel_bias_poly", _poly_array(self.accel_bias_poly))
        for name in ("gyro_error", "accel_error"):
            e = np.asarray(getattr(self, name), dtype=np.float64)
            if e.shape != (3, 3) or not np.all(np.isfinite(e)) or np.abs(e).max() >= 0.5:
                raise NavError(f"sensor compensation: {name} must be a 3x3 matrix of small errors, got {e!r}")
            object.__setattr__(self, name, e)
        object.__setattr__(self, "gyro_inverse", np.linalg.inv(np.eye(3) + self.gyro_error))
        object.__setattr__(self, "accel_inverse", np.linalg.inv(np.eye(3) + self.accel_error))

    @property
    def temperature_dependent(self) -> bool:
        """Whether any polynomial has a term of degree >= 1."""
        return bool(np.any(self.gyro_drift_poly[:, 1:]) or np.any(self.accel_bias_poly[:, 1:]))

    def gyro_drift(self, temp_C: FloatArray) -> FloatArray:
        return _polyval(self.gyro_drift_poly, np.asarray(temp_C, dtype=np.float64) - self.temp_ref_C)

    def accel_bias(self, temp_C: FloatArray) -> FloatArray:
        return _polyval(self.accel_bias_poly, np.asarray(temp_C, dtype=np.float64) - self.temp_ref_C)


def _polyval(coeffs: FloatArray, dt: FloatArray) -> FloatArray:
    """Rows of ascending coefficients evaluated at dt: (n,) -> (n, 3) (Horner)."""
    out = np.zeros((*dt.shape, 3))
    for k in range(coeffs.shape[1] - 1, -1, -1):
        out = out * dt[..., None] + coeffs[:, k]
    return out


@dataclass(frozen=True)
class CompensatedBlock:
    """64 Hz body rates ready for the mechanization: interval means ending at ``gps_ns_end``."""

    gps_ns_end: IntArray
    omega_ib_b: FloatArray
    f_b: FloatArray
    temp_C: FloatArray
    dt_ns: int

    def __len__(self) -> int:
        return len(self.gps_ns_end)


def compensate(block: AveragedBlock, comp: SensorCompensation,
               channels: ChannelCalibration | None = None,
               gyro_drift_b: FloatArray | None = None,
               accel_bias_b: FloatArray | None = None) -> CompensatedBlock:
    """Steps 3-6 on averaged samples (pure; the filter's estimates are inputs, rad/s and m/s^2).

    ``channels``: give it when the block holds volts; None when it holds engineering units.
    """
    units = block.values if channels is None else channels.to_units(block.values)
    temp = units[:, TEMP]
    if not np.all(np.isfinite(temp)):
        if comp.temperature_dependent:
            raise NavError("the calibration has temperature polynomials, but the data have no temperature")
        temp = np.full_like(temp, comp.temp_ref_C)   # no temperature channel: constant terms only
    gyro = units[:, GYRO] - comp.gyro_drift(temp)
    accel = units[:, ACCEL] - comp.accel_bias(temp)
    omega = gyro @ comp.gyro_inverse.T
    f = accel @ comp.accel_inverse.T
    if gyro_drift_b is not None:
        omega = omega - np.asarray(gyro_drift_b, dtype=np.float64)
    if accel_bias_b is not None:
        f = f - np.asarray(accel_bias_b, dtype=np.float64)
    return CompensatedBlock(block.gps_ns_end, omega, f, temp, block.dt_ns)


class ImuCompensator:
    """The streaming chain: LowpassAverager + :func:`compensate` with settable feedback.

    ``gyro_drift_b`` / ``accel_bias_b`` hold the integration filter's latest estimates; they apply
    to every output produced after they are set. ``last_averaged`` keeps the most recent averaged
    block so a node can store it and re-compensate after a late correction.
    """

    def __init__(self, design: LowpassDesign, comp: SensorCompensation,
                 channels: ChannelCalibration | None = None, tolerance_ns: int = 100_000) -> None:
        self.averager = LowpassAverager(design, tolerance_ns)
        self.comp = comp
        self.channels = channels
        self.gyro_drift_b = np.zeros(3)
        self.accel_bias_b = np.zeros(3)
        self.last_averaged = _empty_block(design.output_period_ns)

    def process(self, first_gps_ns: int, samples: FloatArray) -> CompensatedBlock:
        self.last_averaged = self.averager.process(first_gps_ns, samples)
        return compensate(self.last_averaged, self.comp, self.channels, self.gyro_drift_b, self.accel_bias_b)


def interval_start_ns(block: CompensatedBlock | AveragedBlock) -> IntArray:
    """Start of each output's interval (end - dt)."""
    out: IntArray = block.gps_ns_end - block.dt_ns
    return out


def frequency_response(design: LowpassDesign, freq_hz: FloatArray) -> FloatArray:
    """|H| of low-pass times the N-sample average at the 640 Hz rate (before decimation).

    The average of N samples has |sin(N pi f / fs) / (N sin(pi f / fs))|; a tone at f appears at the
    64 Hz output, aliased, with this amplitude factor.
    """
    from scipy import signal  # here only: its import costs 0.8-1 s (insgps_ros.nav.imu.iir)

    f = np.asarray(freq_hz, dtype=np.float64)
    _, h = signal.sosfreqz(design.sos, worN=f, fs=design.sample_rate_hz)
    n = design.average
    x = np.pi * f / design.sample_rate_hz
    with np.errstate(invalid="ignore", divide="ignore"):
        box = np.where(np.abs(np.sin(x)) < 1e-15, 1.0, np.sin(n * x) / (n * np.sin(x)))
    return np.asarray(np.abs(h) * np.abs(box), dtype=np.float64)


def attenuation_db(design: LowpassDesign, freq_hz: float) -> float:
    return -20.0 * math.log10(float(frequency_response(design, np.array([freq_hz]))[0]))
