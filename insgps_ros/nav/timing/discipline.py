"""Two-state Kalman filter of a local clock against GPS time (offset and drift).

State at the reference reading ``reference_local_ns`` (the last update):

    x = [offset_ns, drift_ppb]      offset = GPS minus local time (ns), drift = d(offset)/dt (ns/s)

Between updates (dt seconds of local time) the clock follows the standard two-state oscillator
model (Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*, 4th ed.,
§9.3): white frequency noise ``q_wf`` (ns²/s: the phase random walk) and random-walk frequency noise
``q_rwf`` (ppb²/s: the frequency wander of a crystal), so

    Phi = [[1, dt], [0, 1]]
    Q   = [[q_wf dt + q_rwf dt³/3, q_rwf dt²/2], [q_rwf dt²/2, q_rwf dt]]

A measurement is one PPS edge: z = gps_ns(edge) - local_ns(edge) with variance R = jitter² (plus
the label's own uncertainty for coarse time messages). The update is in Joseph form; innovation,
its variance and the normalized distance are exposed (filterpy style), and an update whose
normalized innovation exceeds the gate is refused and reported, not applied.

Tuning (config ``timebase.yaml``, units in the key names): the jitter is the edge timestamping
noise of the PPS source (kernel PPS on a GPIO a few µs, the DCD line of a UART read by a user-space
thread tens of µs); q_wf and q_rwf follow from the oscillator's Allan deviation: for white FM
sigma_y(tau)² = q_wf / tau (q_wf in s²/s, ×1e18 for ns²/s), for random-walk FM sigma_y(tau)² =
q_rwf tau / 3. An uncompensated PC crystal (sigma_y ≈ 1e-9 at 1 s, frequency wander of a few
ppb/√s with temperature) gives q_wf ≈ 1 ns²/s and q_rwf ≈ 1-10 ppb²/s. The holdover sigma grows
as sqrt(P_oo + 2 P_od t + P_dd t² + q_wf t + q_rwf t³/3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DisciplineSettings:
    """Filter tuning; see the module docstring for where each number comes from."""

    pps_jitter_sigma_ns: float = 20_000.0          # timestamp noise of one edge (ns)
    white_frequency_noise_ns2_per_s: float = 1.0    # q_wf
    frequency_random_walk_ppb2_per_s: float = 4.0   # q_rwf
    initial_drift_sigma_ppb: float = 200_000.0      # 200 ppm: any crystal oscillator
    gate_sigma: float = 5.0                         # refuse an edge beyond this many sigma

    def __post_init__(self) -> None:
        for name in ("pps_jitter_sigma_ns", "initial_drift_sigma_ppb", "gate_sigma"):
            if not getattr(self, name) > 0.0:
                raise NavError(f"clock discipline: {name} = {getattr(self, name)!r} must be > 0")
        for name in ("white_frequency_noise_ns2_per_s", "frequency_random_walk_ppb2_per_s"):
            if not getattr(self, name) >= 0.0:
                raise NavError(f"clock discipline: {name} = {getattr(self, name)!r} must be >= 0")


def process_noise(dt_s: float, q_wf: float, q_rwf: float) -> FloatArray:
    """Q of the two-state clock model over ``dt_s`` seconds (ns², ns·ppb, ppb²)."""
    return np.array([[q_wf * dt_s + q_rwf * dt_s**3 / 3.0, q_rwf * dt_s**2 / 2.0],
                     [q_rwf * dt_s**2 / 2.0, q_rwf * dt_s]])


def _propagate(cov: FloatArray, dt_s: float, q_wf: float, q_rwf: float) -> FloatArray:
    phi = np.array([[1.0, dt_s], [0.0, 1.0]])
    out: FloatArray = phi @ cov @ phi.T + process_noise(abs(dt_s), q_wf, q_rwf)
    return out


@dataclass(frozen=True)
class ClockEstimate:
    """The clock model at ``reference_local_ns`` and how to use it at other local times."""

    reference_local_ns: int
    offset_ns: int                       # GPS minus local at the reference (rounded to 1 ns)
    offset_residual_ns: float            # the sub-ns rest, so that no precision is lost in chains
    drift_ppb: float
    covariance: FloatArray               # 2x2: ns², ns·ppb, ppb²
    q_wf: float
    q_rwf: float

    @property
    def offset_sigma_ns(self) -> float:
        return math.sqrt(max(float(self.covariance[0, 0]), 0.0))

    @property
    def drift_sigma_ppb(self) -> float:
        return math.sqrt(max(float(self.covariance[1, 1]), 0.0))

    def gps_ns(self, local_ns: int) -> int:
        """GPS time at a local clock reading."""
        dt = int(local_ns) - self.reference_local_ns
        return int(local_ns) + self.offset_ns + round(self.offset_residual_ns + self.drift_ppb * 1e-9 * dt)

    def gps_ns_array(self, local_ns: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        """:meth:`gps_ns` for many readings (integer arithmetic for the large parts)."""
        local = np.asarray(local_ns, dtype=np.int64)
        dt = (local - self.reference_local_ns).astype(np.float64)
        corr = np.rint(self.offset_residual_ns + self.drift_ppb * 1e-9 * dt).astype(np.int64)
        out: npt.NDArray[np.int64] = local + np.int64(self.offset_ns) + corr
        return out

    def local_ns(self, gps_ns: int) -> int:
        """The local reading at which the clock shows ``gps_ns`` (inverse of :meth:`gps_ns`)."""
        # gps = L + off + r + d (L - ref)  =>  L - ref = (gps - ref - off - r) / (1 + d)
        rest = int(gps_ns) - self.reference_local_ns - self.offset_ns
        scale = 1.0 + self.drift_ppb * 1e-9
        return self.reference_local_ns + round((rest - self.offset_residual_ns) / scale)

    def sigma_ns(self, local_ns: int) -> float:
        """1-sigma of :meth:`gps_ns` at ``local_ns``, grown by the oscillator noise since the reference."""
        dt_s = (int(local_ns) - self.reference_local_ns) / NS_PER_S
        cov = _propagate(self.covariance, dt_s, self.q_wf, self.q_rwf)
        return math.sqrt(max(float(cov[0, 0]), 0.0))


@dataclass(frozen=True)
class ClockUpdate:
    """What one measurement did: innovation (ns), its sigma, normalized distance, accepted or gated."""

    local_ns: int
    innovation_ns: float
    innovation_sigma_ns: float
    normalized: float                    # |innovation| / sigma
    accepted: bool


class ClockDiscipline:
    """Offset and drift of the local clock from time-labelled edges (see the module docstring)."""

    def __init__(self, settings: DisciplineSettings | None = None) -> None:
        self.settings = settings or DisciplineSettings()
        self._ref_local: int | None = None
        self._base_offset = 0                            # integer part of the offset (ns)
        self._x = np.zeros(2)                            # [offset - base (ns), drift (ppb)]
        self._p = np.zeros((2, 2))

    @property
    def initialized(self) -> bool:
        return self._ref_local is not None

    def reset(self, local_ns: int, gps_ns: int, sigma_ns: float | None = None) -> None:
        """Start from one labelled edge: offset from it, drift unknown (initial sigma)."""
        s = self.settings
        sigma = s.pps_jitter_sigma_ns if sigma_ns is None else sigma_ns
        self._ref_local = int(local_ns)
        self._base_offset = int(gps_ns) - int(local_ns)
        self._x = np.zeros(2)
        self._p = np.diag([sigma**2, s.initial_drift_sigma_ppb**2])

    def _predicted(self, local_ns: int) -> tuple[FloatArray, FloatArray]:
        if self._ref_local is None:
            raise NavError("clock discipline: no edge yet (call reset first)")
        dt_s = (int(local_ns) - self._ref_local) / NS_PER_S
        phi = np.array([[1.0, dt_s], [0.0, 1.0]])
        s = self.settings
        return phi @ self._x, _propagate(self._p, dt_s, s.white_frequency_noise_ns2_per_s,
                                         s.frequency_random_walk_ppb2_per_s)

    def update(self, local_ns: int, gps_ns: int, sigma_ns: float | None = None) -> ClockUpdate:
        """One edge at ``local_ns`` known to be at ``gps_ns``; ``sigma_ns``: its noise (default jitter).

        Refused (state unchanged) when the normalized innovation exceeds ``gate_sigma``.
        """
        if self._ref_local is None:
            self.reset(local_ns, gps_ns, sigma_ns)
            return ClockUpdate(int(local_ns), 0.0, math.inf, 0.0, True)
        if int(local_ns) < self._ref_local:
            raise NavError(f"clock discipline: edge at local {local_ns} ns is before the last one "
                           f"({self._ref_local} ns)")
        s = self.settings
        r = (s.pps_jitter_sigma_ns if sigma_ns is None else sigma_ns) ** 2
        x, p = self._predicted(local_ns)
        z = float(int(gps_ns) - int(local_ns) - self._base_offset)
        innovation = z - float(x[0])
        s_var = float(p[0, 0]) + r
        sigma = math.sqrt(s_var)
        normalized = abs(innovation) / sigma
        if normalized > s.gate_sigma:
            return ClockUpdate(int(local_ns), innovation, sigma, normalized, False)
        gain = p[:, 0] / s_var
        x = x + gain * innovation
        ikh = np.eye(2) - np.outer(gain, [1.0, 0.0])
        p = ikh @ p @ ikh.T + r * np.outer(gain, gain)     # Joseph form
        # Keep the float residual small: move its whole nanoseconds into the integer base.
        whole = math.floor(x[0])
        self._base_offset += whole
        x[0] -= whole
        self._x, self._p, self._ref_local = x, 0.5 * (p + p.T), int(local_ns)
        return ClockUpdate(int(local_ns), innovation, sigma, normalized, True)

    def estimate(self) -> ClockEstimate:
        """The model at the last update (use :meth:`ClockEstimate.sigma_ns` for other times)."""
        if self._ref_local is None:
            raise NavError("clock discipline: no edge yet")
        s = self.settings
        whole = math.floor(self._x[0])
        return ClockEstimate(self._ref_local, self._base_offset + whole, float(self._x[0] - whole),
                             float(self._x[1]), self._p.copy(), s.white_frequency_noise_ns2_per_s,
                             s.frequency_random_walk_ppb2_per_s)
