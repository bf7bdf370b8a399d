"""MotionPak sensor model (thesis ch. 2): true rates in, the seven analogue channels in volts out.

For each gyro i (body axes, rad/s) and accelerometer i (m/s^2), at the 640 Hz sample times:

    omega~ = (I + E_g)(1 + k_g dT) omega + d(T) + d_gm(t) + d_on + G f + w_g + fork lines
    f~     = (I + E_a)(1 + k_a dT) f + b(T) + b_gm(t) + b_on + w_a

- E_g, E_a: scale-factor errors and misalignments of eqs. 3.5, 3.4 (constant).
- k dT: scale-factor temperature coefficient, dT = T - temp_ref_C (Table 2.2 bounds).
- d(T), b(T): gyro drift and accelerometer bias as polynomials of the internal temperature T
  (figs. 2.7, 2.8; what the compensation's polynomials remove).
- T(t) = ambient + rise (1 - exp(-t / tau)), t since power-on: the warm-up of fig. 2.6.
- d_gm, b_gm: bias instability, a first-order Gauss-Markov process (sigma, time constant; its
  change over 100 s stays below the "bias short term" bound of Table 2.2, and unlike a random
  walk it stays bounded, as "bias long term" implies); d_on, b_on: a run-to-run bias drawn at
  power-on that no calibration removes. Together they are sized by the post-compensation
  accuracy of §3.2.3: 10 deg/h and 1 mg.
- G f: gyro g-sensitivity, diagonal (Table 2.2 bound).
- w: white noise with density N (unit/sqrt(Hz)), sampled as sigma = N sqrt(fs) (the inertial
  "random walk" convention: the integrated error grows as N sqrt(t)).
- Fork lines (§2.3): sinusoids near 260 Hz in the gyros, amplitudes 0.4, 0.2, 0.3 deg/s (X, Y, Z),
  random phase; evaluated from absolute time, so independent of how samples are chunked.

Then volts = scale_V_per_unit * units + offset_V (the channel calibration, :class:`ChannelCalibration`)
and the DAQ (Table 2.3): bipolar range ±range_V / gain, 16-bit, rounded and clipped.
The temperature channel reads T with its own small noise.

Every default lives in config/imu_sim.yaml with its source (thesis table/section, or "assumed").
Random draws come from independent streams spawned from one seed, each drawn in time order, so a
run is reproducible from its seed regardless of block sizes.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.compensation import NUM_CHANNELS, ChannelCalibration, error_matrix

if TYPE_CHECKING:
    # annotations only: params.imu_sampler imports DaqConfig from here on every command's path, and
    # nav.trajectory (scipy.integrate/interpolate) and scipy.signal cost ~1 s to import
    from insgps_ros.nav.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def _vec(v: object, n: int, name: str) -> FloatArray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise NavError(f"MotionPak model: {name} must be {n} finite numbers, got {v!r}")
    return a


@dataclass(frozen=True)
class DaqConfig:
    """A/D conversion (Table 2.3): bipolar ±range_V, ``bits`` resolution, per-channel gains."""

    range_V: float = 10.0
    bits: int = 16
    gains: FloatArray = field(default_factory=lambda: np.array([2.0] * 6 + [1.0]))

    def __post_init__(self) -> None:
        object.__setattr__(self, "gains", _vec(self.gains, NUM_CHANNELS, "gains"))
        if self.range_V <= 0.0 or not 8 <= self.bits <= 24 or np.any(self.gains <= 0.0):
            raise NavError(f"DAQ: range_V {self.range_V}, bits {self.bits}, gains {self.gains.tolist()} "
                           "must be positive (8..24 bits)")

    @property
    def lsb_V(self) -> FloatArray:
        """Input-referred step of each channel, volts."""
        out: FloatArray = 2.0 * self.range_V / (self.gains * 2.0**self.bits)
        return out

    def quantize(self, volts: FloatArray) -> tuple[FloatArray, int]:
        """Volts as the DAQ reports them (input-referred, rounded to the code), and the clip count."""
        lsb = self.lsb_V
        half = 2 ** (self.bits - 1)
        codes = np.round(np.asarray(volts, dtype=np.float64) / lsb)
        clipped = int(np.count_nonzero((codes < -half) | (codes > half - 1)))
        out: FloatArray = np.clip(codes, -half, half - 1) * lsb
        return out, clipped


@dataclass(frozen=True)
class MotionPakModel:
    """Error model parameters in SI units (rad/s, m/s^2, °C, s); see the module docstring."""

    temp_ref_C: float = 25.0
    gyro_drift_poly: FloatArray = field(default_factory=lambda: np.zeros((3, 1)))   # rad/s per °C^k
    accel_bias_poly: FloatArray = field(default_factory=lambda: np.zeros((3, 1)))   # m/s^2 per °C^k
    gyro_scale_error: FloatArray = field(default_factory=lambda: np.zeros(3))
    gyro_misalignment_rad: FloatArray = field(default_factory=lambda: np.zeros(6))
    accel_scale_error: FloatArray = field(default_factory=lambda: np.zeros(3))
    accel_misalignment_rad: FloatArray = field(default_factory=lambda: np.zeros(6))
    gyro_scale_tc_per_C: FloatArray = field(default_factory=lambda: np.zeros(3))
    accel_scale_tc_per_C: FloatArray = field(default_factory=lambda: np.zeros(3))
    gyro_g_sensitivity_radps_per_mps2: FloatArray = field(default_factory=lambda: np.zeros(3))
    gyro_noise_radps_per_rthz: FloatArray = field(default_factory=lambda: np.zeros(3))
    accel_noise_mps2_per_rthz: FloatArray = field(default_factory=lambda: np.zeros(3))
    gyro_bias_gm_sigma_radps: FloatArray = field(default_factory=lambda: np.zeros(3))
    accel_bias_gm_sigma_mps2: FloatArray = field(default_factory=lambda: np.zeros(3))
    bias_gm_time_constant_s: float = 300.0
    gyro_turn_on_sigma_radps: FloatArray = field(default_factory=lambda: np.zeros(3))
    accel_turn_on_sigma_mps2: FloatArray = field(default_factory=lambda: np.zeros(3))
    fork_amplitude_radps: FloatArray = field(default_factory=lambda: np.zeros(3))
    fork_frequency_hz: FloatArray = field(default_factory=lambda: np.full(3, 260.0))
    temp_ambient_C: float = 25.0
    temp_rise_C: float = 0.0
    temp_time_constant_s: float = 1800.0
    temp_noise_C: float = 0.0
    sample_rate_hz: float = 640.0
    seed: int = 0

    def __post_init__(self) -> None:
        sixes = ("gyro_misalignment_rad", "accel_misalignment_rad")
        threes = ("gyro_scale_error", "accel_scale_error", "gyro_scale_tc_per_C", "accel_scale_tc_per_C",
                  "gyro_g_sensitivity_radps_per_mps2", "gyro_noise_radps_per_rthz",
                  "accel_noise_mps2_per_rthz",
                  "gyro_bias_gm_sigma_radps", "accel_bias_gm_sigma_mps2", "gyro_turn_on_sigma_radps",
                  "accel_turn_on_sigma_mps2", "fork_amplitude_radps", "fork_frequency_hz")
        for name in (*sixes, *threes):
            object.__setattr__(self, name, _vec(getattr(self, name), 6 if name in sixes else 3, name))
        for name in ("gyro_drift_poly", "accel_bias_poly"):
            p = np.atleast_2d(np.asarray(getattr(self, name), dtype=np.float64))
            if p.shape[0] != 3 or not np.all(np.isfinite(p)):
                raise NavError(f"MotionPak model: {name} must have 3 rows, got shape {p.shape}")
            object.__setattr__(self, name, p)
        if self.temp_time_constant_s <= 0.0 or self.bias_gm_time_constant_s <= 0.0:
            raise NavError(f"MotionPak model: time constants {self.temp_time_constant_s}, "
                           f"{self.bias_gm_time_constant_s} s must be > 0")
        if np.any(self.fork_frequency_hz >= self.sample_rate_hz / 2):
            raise NavError(f"MotionPak model: fork_frequency_hz {self.fork_frequency_hz.tolist()} must be "
                           f"below the Nyquist frequency {self.sample_rate_hz / 2} Hz")

    @classmethod
    def ideal(cls, sample_rate_hz: float = 640.0) -> MotionPakModel:
        """No errors at all (the oracle case)."""
        return cls(sample_rate_hz=sample_rate_hz)


def _polyval(coeffs: FloatArray, dt: FloatArray) -> FloatArray:
    out = np.zeros((len(dt), 3))
    for k in range(coeffs.shape[1] - 1, -1, -1):
        out = out * dt[:, None] + coeffs[:, k]
    return out


class MotionPakSimulator:
    """Streams sensor outputs for consecutive blocks of true rates (call in time order)."""

    def __init__(self, model: MotionPakModel, channels: ChannelCalibration, daq: DaqConfig | None = None,
                 power_on_gps_ns: int = 0) -> None:
        self.model = model
        self.channels = channels
        self.daq = daq
        self.power_on_gps_ns = int(power_on_gps_ns)
        seq = np.random.SeedSequence(model.seed)
        (self._rng_on, self._rng_fork, self._rng_gn, self._rng_an, self._rng_grw, self._rng_arw,
         self._rng_tn) = (np.random.default_rng(s) for s in seq.spawn(7))
        self.gyro_turn_on = self._rng_on.standard_normal(3) * model.gyro_turn_on_sigma_radps
        self.accel_turn_on = self._rng_on.standard_normal(3) * model.accel_turn_on_sigma_mps2
        self._fork_phase = self._rng_fork.uniform(0.0, 2.0 * np.pi, 3)
        # Gauss-Markov states start in their stationary distribution.
        self._gyro_gm = self._rng_grw.standard_normal(3) * model.gyro_bias_gm_sigma_radps
        self._accel_gm = self._rng_arw.standard_normal(3) * model.accel_bias_gm_sigma_mps2
        self._last_ns: int | None = None
        self.clipped = 0
        self._m_g = np.eye(3) + error_matrix(model.gyro_scale_error, model.gyro_misalignment_rad)
        self._m_a = np.eye(3) + error_matrix(model.accel_scale_error, model.accel_misalignment_rad)

    def temperature_C(self, gps_ns: IntArray) -> FloatArray:
        """The internal temperature (fig. 2.6 warm-up) at GPS times."""
        m = self.model
        t = (np.asarray(gps_ns, dtype=np.int64) - self.power_on_gps_ns) / NS_PER_S
        out: FloatArray = m.temp_ambient_C + m.temp_rise_C * (1.0 - np.exp(-np.maximum(t, 0.0)
                                                                           / m.temp_time_constant_s))
        return out

    def _gauss_markov(self, state: FloatArray, rng: np.random.Generator, sigma: FloatArray, dt: FloatArray
                      ) -> tuple[FloatArray, FloatArray]:
        """x_k = a x_{k-1} + sigma sqrt(1 - a^2) w_k, a = exp(-dt/tau), as a carried-state IIR filter."""
        w = rng.standard_normal((len(dt), 3))
        if not np.any(sigma):
            return np.zeros((len(dt), 3)), state
        a = float(np.exp(-float(np.median(dt)) / self.model.bias_gm_time_constant_s))
        drive = w * sigma * np.sqrt(1.0 - a * a)
        from scipy import signal  # the simulator only (module imports)

        out, _ = signal.lfilter([1.0], [1.0, -a], drive, axis=0, zi=(a * state)[None, :])
        return np.asarray(out, dtype=np.float64), np.asarray(out[-1], dtype=np.float64).copy()

    def sample_units(self, gps_ns: IntArray, omega_ib_b: FloatArray, f_b: FloatArray) -> FloatArray:
        """Sensor outputs in engineering units (rad/s, m/s^2, °C), (n, 7), errors included."""
        m = self.model
        ns = np.asarray(gps_ns, dtype=np.int64)
        n = len(ns)
        if n == 0:
            return np.empty((0, NUM_CHANNELS))
        if np.any(np.diff(ns) <= 0) or (self._last_ns is not None and ns[0] <= self._last_ns):
            raise NavError("MotionPak simulator: sample times must increase across calls")
        prev = ns[0] - round(NS_PER_S / m.sample_rate_hz) if self._last_ns is None else self._last_ns
        dt = np.diff(np.concatenate([[prev], ns])) / NS_PER_S
        self._last_ns = int(ns[-1])
        temp = self.temperature_C(ns)
        d_temp = temp - m.temp_ref_C
        omega = np.asarray(omega_ib_b, dtype=np.float64)
        f = np.asarray(f_b, dtype=np.float64)
        gyro = (omega @ self._m_g.T) * (1.0 + d_temp[:, None] * m.gyro_scale_tc_per_C)
        accel = (f @ self._m_a.T) * (1.0 + d_temp[:, None] * m.accel_scale_tc_per_C)
        gyro_rw, self._gyro_gm = self._gauss_markov(self._gyro_gm, self._rng_grw,
                                                    m.gyro_bias_gm_sigma_radps, dt)
        accel_rw, self._accel_gm = self._gauss_markov(self._accel_gm, self._rng_arw,
                                                      m.accel_bias_gm_sigma_mps2, dt)
        sqrt_fs = np.sqrt(m.sample_rate_hz)
        t_on = (ns - self.power_on_gps_ns) / NS_PER_S
        fork = m.fork_amplitude_radps * np.sin(2.0 * np.pi * m.fork_frequency_hz * t_on[:, None]
                                               + self._fork_phase)
        gyro = (gyro + _polyval(m.gyro_drift_poly, d_temp) + gyro_rw + self.gyro_turn_on
                + f * m.gyro_g_sensitivity_radps_per_mps2
                + self._rng_gn.standard_normal((n, 3)) * m.gyro_noise_radps_per_rthz * sqrt_fs + fork)
        accel = (accel + _polyval(m.accel_bias_poly, d_temp) + accel_rw + self.accel_turn_on
                 + self._rng_an.standard_normal((n, 3)) * m.accel_noise_mps2_per_rthz * sqrt_fs)
        temp_out = temp + self._rng_tn.standard_normal(n) * m.temp_noise_C
        return np.column_stack([gyro, accel, temp_out])

    def sample_volts(self, gps_ns: IntArray, omega_ib_b: FloatArray, f_b: FloatArray) -> FloatArray:
        """The seven analogue channels in volts as the DAQ reports them (quantized when a DAQ is set)."""
        volts = self.channels.to_volts(self.sample_units(gps_ns, omega_ib_b, f_b))
        if self.daq is None:
            return volts
        out, clipped = self.daq.quantize(volts)
        self.clipped += clipped
        return out


def simulate(traj: Trajectory, sim: MotionPakSimulator, start_s: float = 0.0, end_s: float | None = None,
             block_samples: int = 64_000, volts: bool = True) -> Iterator[tuple[IntArray, FloatArray]]:
    """Blocks of (gps_ns, samples) along a trajectory at the model's rate, in time order.

    ``volts``: DAQ volts (7 channels); else engineering units (rad/s, m/s^2, °C).
    """
    ns_all = traj.sample_times_ns(sim.model.sample_rate_hz, start_s, end_s)
    for i in range(0, len(ns_all), block_samples):
        ns = ns_all[i:i + block_samples]
        truth = traj.sample_gps(ns)
        if volts:
            yield ns, sim.sample_volts(ns, truth.omega_ib_b, truth.f_b)
        else:
            yield ns, sim.sample_units(ns, truth.omega_ib_b, truth.f_b)
