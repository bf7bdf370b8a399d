"""PPS edges + the receiver's time messages -> a disciplined clock with status and counters.

Labelling (which GPS second an edge belongs to) follows the receivers' documented order:

- UBX TIM-TP "contains information on the timing of the next pulse" (u-blox interface
  description, UBX-TIM-TP): it arrives before its edge, so the first edge within
  ``label_window_s`` after a TIM-TP takes its time. Its ``qErr`` is the pulse's quantization error,
  ideal minus actual (it is added to a measured interval to correct it: A. Wallin, "uBlox F9T qErr
  correction", 2019), so the edge happened at ``pulse - qErr``.
- NMEA ZDA/RMC with a whole-second time name the pulse just before them ("previous edge"): the last
  unlabelled edge within ``label_window_s`` before the sentence takes that second. Sentences with a
  fractional second, or without an edge, only give coarse time (their arrival, sigma
  ``message_latency_sigma_ms``) while no PPS was ever seen (free run).

Once locked (sigma below ``max_prediction_sigma_ms``), an edge is labelled by the clock's own
prediction rounded to the second, and labels only cross-check it: a disagreement is counted
(``label_mismatch``); ``max_consecutive_rejects`` of them, or of gated edges, in a row make the
timebase re-acquire from the labels (a receiver that re-synchronized its pulse, a local clock step).

An edge closer than ``min_edge_interval_s`` to the last accepted one is a doubled edge (contact
bounce, both polarities captured): counted, not used. A jump of n seconds between accepted edges
counts n - 1 missed edges. Status: FREE_RUN until ``edges_to_lock`` PPS edges were accepted,
LOCKED while edges keep coming, HOLDOVER once none came for ``holdover_after_s``; in holdover
the covariance keeps growing (:meth:`ClockEstimate.sigma_ns`) and the next good edge re-locks.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, replace
from enum import IntEnum

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.discipline import (
    ClockDiscipline,
    ClockEstimate,
    ClockUpdate,
    DisciplineSettings,
    _propagate,
)


class ClockStatus(IntEnum):
    """As ``insgps_msgs/ClockModel`` STATUS_*."""

    FREE_RUN = 0
    LOCKED = 1
    HOLDOVER = 2


@dataclass(frozen=True)
class TimebaseSettings:
    discipline: DisciplineSettings = field(default_factory=DisciplineSettings)
    holdover_after_s: float = 1.5
    min_edge_interval_s: float = 0.5
    label_window_s: float = 1.0
    message_latency_sigma_ms: float = 100.0
    max_prediction_sigma_ms: float = 50.0
    edges_to_lock: int = 3
    max_consecutive_rejects: int = 5

    def __post_init__(self) -> None:
        if not 0.0 < self.min_edge_interval_s < 1.0:
            raise NavError(f"timebase: min_edge_interval_s = {self.min_edge_interval_s} must be in (0, 1)")
        if self.holdover_after_s < 1.0:
            raise NavError(f"timebase: holdover_after_s = {self.holdover_after_s} must be >= 1 s")
        if not 0.0 < self.label_window_s <= 1.0:
            raise NavError(f"timebase: label_window_s = {self.label_window_s} must be in (0, 1]")
        if not 0.0 < self.max_prediction_sigma_ms < 250.0:
            raise NavError(f"timebase: max_prediction_sigma_ms = {self.max_prediction_sigma_ms} must be "
                           "in (0, 250): the prediction must name the second unambiguously")
        if self.edges_to_lock < 2 or self.max_consecutive_rejects < 1:
            raise NavError(f"timebase: edges_to_lock = {self.edges_to_lock} must be >= 2, "
                           f"max_consecutive_rejects = {self.max_consecutive_rejects} >= 1")


def propagated(estimate: ClockEstimate, local_ns: int) -> ClockEstimate:
    """The same model re-referenced to ``local_ns``, covariance grown by the oscillator noise."""
    dt = int(local_ns) - estimate.reference_local_ns
    exact = estimate.offset_residual_ns + estimate.drift_ppb * 1e-9 * dt
    whole = math.floor(exact)
    cov = _propagate(estimate.covariance, dt / NS_PER_S, estimate.q_wf, estimate.q_rwf)
    return replace(estimate, reference_local_ns=int(local_ns), offset_ns=estimate.offset_ns + whole,
                   offset_residual_ns=exact - whole, covariance=cov)


class Timebase:
    """Feed edges (:meth:`on_edge`) and time messages (:meth:`on_time_pulse`, :meth:`on_time_message`)
    in local-time order; read :meth:`status`, :meth:`estimate` and :attr:`counts`."""

    def __init__(self, settings: TimebaseSettings | None = None) -> None:
        self.settings = settings or TimebaseSettings()
        self.discipline = ClockDiscipline(self.settings.discipline)
        self.counts: Counter[str] = Counter()
        self.last_update: ClockUpdate | None = None
        self._pps_seen = False              # the discipline holds a PPS edge (not only coarse time)
        self._accepted_since_reset = 0
        self._last_edge: tuple[int, int] | None = None   # (local, gps) of the last accepted edge
        self._last_labelled_gps: int | None = None       # GPS second of the last edge seen (any fate)
        self._pending_pulse: tuple[int, int] | None = None   # TIM-TP: (arrival local, edge gps)
        self._pending_edge: int | None = None                 # unlabelled edge awaiting NMEA
        self._consecutive_bad = 0          # gated edges in a row
        self._consecutive_mismatch = 0     # labels disagreeing with the prediction in a row
        self._ever_locked = False

    # ----------------------------------------------------------------- inputs
    def on_time_pulse(self, arrival_local_ns: int, pulse_gps_ns: int,
                      quantization_error_s: float = 0.0) -> None:
        """UBX TIM-TP: the next edge will be at ``pulse_gps_ns`` (corrected by qErr)."""
        self.counts["time_pulse_messages"] += 1
        self._pending_pulse = (int(arrival_local_ns), int(pulse_gps_ns) - round(quantization_error_s * 1e9))
        if not self._pps_seen:
            # Coarse time until PPS: the edge is at most one second after the message.
            self._coarse(arrival_local_ns + NS_PER_S // 2, self._pending_pulse[1],
                         NS_PER_S / 2 / math.sqrt(3))

    def on_time_message(self, arrival_local_ns: int, gps_ns: int) -> None:
        """NMEA ZDA/RMC (or any message naming the time of the edge before it)."""
        self.counts["time_messages"] += 1
        arrival, gps = int(arrival_local_ns), int(gps_ns)
        whole_second = gps % NS_PER_S == 0
        window = round(self.settings.label_window_s * NS_PER_S)
        if whole_second and self._pending_edge is not None and 0 <= arrival - self._pending_edge <= window:
            edge, self._pending_edge = self._pending_edge, None
            self._use_edge(edge, gps)
            return
        if whole_second and self._last_edge is not None and 0 <= arrival - self._last_edge[0] <= window:
            if gps != self._last_edge[1]:
                self._mismatch()
            else:
                self._consecutive_mismatch = 0
        if not self._pps_seen:
            self._coarse(arrival, gps, self.settings.message_latency_sigma_ms * 1e6)

    def on_edge(self, local_ns: int) -> None:
        """A PPS edge timestamped on the local clock."""
        local = int(local_ns)
        self.counts["pps_edges"] += 1
        s = self.settings
        if self._last_edge is not None and local - self._last_edge[0] < s.min_edge_interval_s * NS_PER_S:
            self.counts["pps_doubled"] += 1
            return
        label = None
        if self._pending_pulse is not None:
            arrival, pulse_gps = self._pending_pulse
            if 0 <= local - arrival <= s.label_window_s * NS_PER_S:
                label = pulse_gps
            self._pending_pulse = None
        predicted = self._predicted_second(local)
        if predicted is not None:
            if label is not None and abs(label - predicted) >= NS_PER_S // 2:
                self._mismatch()
                # After enough mismatches in a row the labels win (re-acquisition); until then the
                # prediction does (one late or stale message must not move the clock by a second).
                self._use_edge(local, label if not self._pps_seen else predicted)
                return
            if label is not None:
                self._consecutive_mismatch = 0
            # A TIM-TP label keeps its sub-second part (qErr); otherwise the predicted second.
            self._use_edge(local, label if label is not None else predicted)
            return
        if label is not None:
            self._use_edge(local, label)
            return
        if self._pending_edge is not None:
            self.counts["pps_unlabelled"] += 1
        self._pending_edge = local                 # NMEA may label it

    # ----------------------------------------------------------------- internals
    def _predicted_second(self, local: int) -> int | None:
        if not self._pps_seen or self._accepted_since_reset < 1:
            return None
        estimate = self.discipline.estimate()
        if estimate.sigma_ns(local) > self.settings.max_prediction_sigma_ms * 1e6:
            return None
        gps = estimate.gps_ns(local)
        return (gps + NS_PER_S // 2) // NS_PER_S * NS_PER_S

    def _coarse(self, local: int, gps: int, sigma_ns: float) -> None:
        self.counts["coarse_updates"] += 1
        if not self.discipline.initialized:
            self.discipline.reset(local, gps, sigma_ns)
            return
        last = self.discipline.estimate().reference_local_ns
        if local >= last:
            update = self.discipline.update(local, gps, sigma_ns)
            if not update.accepted:
                self.discipline.reset(local, gps, sigma_ns)

    def _mismatch(self) -> None:
        self.counts["label_mismatch"] += 1
        self._consecutive_mismatch += 1
        if self._consecutive_mismatch >= self.settings.max_consecutive_rejects:
            self._reacquire()

    def _reacquire(self) -> None:
        self.counts["reacquisitions"] += 1
        self._pps_seen = False
        self._accepted_since_reset = 0
        self._last_edge = None
        self._last_labelled_gps = None
        self._consecutive_bad = 0
        self._consecutive_mismatch = 0

    def _use_edge(self, local: int, gps: int) -> None:
        if not self._pps_seen:
            self.discipline.reset(local, gps)
            self._pps_seen = True
            update = ClockUpdate(local, 0.0, math.inf, 0.0, True)
        else:
            if self._last_edge is not None and gps <= self._last_edge[1]:
                self.counts["pps_doubled"] += 1         # same second labelled twice
                return
            update = self.discipline.update(local, gps)
        if self._last_labelled_gps is not None:
            gap = round((gps - self._last_labelled_gps) / NS_PER_S)
            if gap > 1:
                self.counts["pps_missed"] += gap - 1
        self._last_labelled_gps = gps
        self.last_update = update
        if not update.accepted:
            self.counts["pps_rejected"] += 1
            self._consecutive_bad += 1
            if self._consecutive_bad >= self.settings.max_consecutive_rejects:
                self._reacquire()
            return
        self._consecutive_bad = 0
        self._last_edge = (local, gps)
        self._accepted_since_reset += 1
        self.counts["pps_accepted"] += 1
        if self._accepted_since_reset >= self.settings.edges_to_lock:
            self._ever_locked = True

    # ----------------------------------------------------------------- outputs
    @property
    def has_time(self) -> bool:
        """True once any time (coarse or PPS) is known."""
        return self.discipline.initialized

    def status(self, local_now_ns: int) -> ClockStatus:
        if not self._pps_seen or self._last_edge is None:
            return ClockStatus.HOLDOVER if self._ever_locked and self.discipline.initialized \
                else ClockStatus.FREE_RUN
        recent = int(local_now_ns) - self._last_edge[0] <= self.settings.holdover_after_s * NS_PER_S
        if recent and self._accepted_since_reset >= self.settings.edges_to_lock:
            return ClockStatus.LOCKED
        return ClockStatus.HOLDOVER if self._ever_locked else ClockStatus.FREE_RUN

    def estimate(self, local_now_ns: int | None = None) -> ClockEstimate:
        """The clock model at the last edge, or re-referenced to ``local_now_ns`` (sigma grown)."""
        estimate = self.discipline.estimate()
        if local_now_ns is None or local_now_ns <= estimate.reference_local_ns:
            return estimate
        return propagated(estimate, local_now_ns)

