"""The ekf node's filter: the forward filter of ``insgps process`` fed live, one epoch at a time.

:class:`~insgps_ros.nav.filter.process.ForwardPass` is the forward filter (initialization, DD
pseudorange and Doppler, dual-antenna heading, gate, feedback, yaw alignment, resets); here its
event loop runs on data as they arrive instead of on whole files, so live and post-mission
results come from the same code:

- rows: :class:`~.rows.RowBuilder` from the raw samples (the same compensation as the
  mechanization node, so both integrate identical rows);
- remote epochs are paired with the master epoch nearest in time within ``max_pair_dt_s`` as soon
  as a master epoch at or after the remote one has arrived, or after ``max_master_wait_s`` of IMU
  data without one (a base-data gap: the epoch is processed single-receiver); a master epoch that
  arrives later still re-pairs its remote epoch if the filter has not processed it yet (the start
  epoch waits for the levelling: a base stream a few seconds late does not start the filter
  single-receiver);
- an event (GNSS epoch or heading) at time t is processed once the rows reach t + ``hold_s`` and
  no remote epoch before t still waits for its master, so that events are applied in time order
  (one whose time has already been passed is counted and dropped, never applied out of order);
- initialization is the post-mission one, with the same parameters (``levelling_max_s`` and the
  static detector's): it happens at the first epoch with a fix as soon as the rows decide the
  levelling there (:func:`~insgps_ros.nav.alignment.start_levelling`: the end of the static
  period that starts at the epoch, at most ``levelling_max_s``; one second when moving) and the
  dual-antenna headings of the second around it can have arrived (one second plus ``hold_s``), so
  the live filter starts from the state ``insgps replay`` starts from, not from a shorter levelling;
- a heading within ``heading_merge_s`` of a GNSS epoch is applied with it, as post-mission; so
  once headings are streaming, a GNSS epoch also waits (up to ``max_master_wait_s`` of data) until
  a heading message at or after its time minus ``heading_merge_s`` has been seen (valid or not:
  :meth:`LiveFilter.saw_heading`): a heading that arrives after its GNSS epoch would otherwise be
  applied as its own update, not merged as post-mission (measured on the live demo bag in arrival
  order: 3 of 144 epochs, 2.4 mm, before this wait).

After each step, :attr:`LiveFilter.due_ns` says when another step can make progress without a new
message: the IMU data time (the rows' end) the next event waits for (its time plus ``hold_s``, the
end of a master or heading wait, the next levelling try), or None when only a new message can;
the ekf node steps when that block is in instead of at every 64 Hz block.

After each epoch :meth:`LiveFilter.step` returns an :class:`EpochResult`: the corrected state at
the epoch, its covariance, the sensor-error estimates and what the updates did. The forward
record is trimmed to its last epoch (live runs do not smooth). :meth:`initialize_from` restarts
the filter from a running INS (the mechanization node's state and covariance) instead of GNSS:
what a restarted ekf process does.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.engine import InsEngine
from insgps_ros.nav.filter.kalman import UpdateResult, UpdateSummary
from insgps_ros.nav.filter.process import (
    ForwardPass,
    GnssInputs,
    GnssSource,
    HeadingObservation,
    ProcessOptions,
)
from insgps_ros.nav.filter.record import EpochRecord, ForwardRecord
from insgps_ros.nav.gnss.types import Ephemeris, ObservationEpoch
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.live.rows import RowBuilder
from insgps_ros.nav.strapdown import StrapdownState

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
# reception times differ from the tags by the receiver clock bias (ms steering keeps it below 1 ms)
_UNPAIRED_MARGIN_NS = 10_000_000


@dataclass(frozen=True)
class LiveSettings:
    max_master_wait_s: float = 2.0
    hold_s: float = 0.2

    def __post_init__(self) -> None:
        for name in ("max_master_wait_s", "hold_s"):
            if not getattr(self, name) >= 0.0:
                raise NavError(f"live filter: {name} = {getattr(self, name)} must be >= 0")


@dataclass(frozen=True)
class EpochResult:
    gps_ns: int
    kind: str                        # "start", "gnss", "heading", "virtual", "restart"
    state: StrapdownState            # after the update and feedback
    covariance: FloatArray
    gyro_drift_b: FloatArray
    accel_bias_b: FloatArray
    mode: str                        # "ins-dgps", "ins-spp", "ins-free", "ins-align"
    num_sats: int
    updates: tuple[UpdateResult | UpdateSummary, ...]
    dx: FloatArray                   # the correction applied at this epoch (prior minus posterior)


class LiveFilter:
    def __init__(self, options: ProcessOptions, gnss: GnssInputs, rows: RowBuilder,
                 settings: LiveSettings | None = None) -> None:
        self.settings = settings or LiveSettings()
        self.rows = rows
        self.gnss = gnss
        self.stats: Counter[str] = Counter()
        self.source = GnssSource(gnss, self.stats)
        self.source.pairs = []
        self._remote: deque[ObservationEpoch] = deque()
        self._master: deque[ObservationEpoch] = deque()
        self._headings: deque[HeadingObservation] = deque()
        empty = rows.store.rows()
        self.fp = ForwardPass(empty, gnss, None, [], options, self.source, None)
        self.fp.stats = self.stats
        self._seen_results = 0
        self._next_init_ns = 0
        self._heading_seen_ns: int | None = None
        self.due_ns: int | None = None      # step(): the data time the next step waits for
        self._pair_due_ns: int | None = None

    # ----------------------------------------------------------------- inputs
    def add_samples(self, times_ns: IntArray, samples: FloatArray, volts: bool = True) -> None:
        """Raw samples (volts or engineering units: :mod:`.rows`) with their GPS times."""
        _, joined = self.rows.add_samples(times_ns, samples, volts)
        if not joined and self.fp.engine is not None:
            self.stats["filter lost: gap in the IMU data"] += 1
            self._restart_pass()

    def add_remote(self, epoch: ObservationEpoch) -> None:
        if self._remote and epoch.gps_ns <= self._remote[-1].gps_ns:
            self.stats["remote epoch out of order (dropped)"] += 1
            return
        self._remote.append(epoch)

    def add_master(self, epoch: ObservationEpoch) -> None:
        if self._master and epoch.gps_ns <= self._master[-1].gps_ns:
            self.stats["master epoch out of order (dropped)"] += 1
            return
        self._master.append(epoch)
        if epoch.station_position_e_m is not None and self.gnss.master_pos_e is None:
            self.set_master_position(epoch.station_position_e_m)
        self._repair(epoch)

    def _repair(self, master: ObservationEpoch) -> None:
        """A master epoch that arrives after its remote epoch was paired without it (the wait ran
        out) replaces the pairing while the filter has not yet processed that epoch: the pairing the
        post-mission pass makes (the nearest master epoch within ``max_pair_dt_s``). The start
        epoch waits for the levelling (up to ``levelling_max_s`` of data) after its pairing: a master
        stream that starts or reaches the ekf a few seconds after the remote one (measured in a CI
        run at load ~10: more than 2 s of data late at the start of a live replay at 3x) would
        otherwise start the filter single-receiver (3.1 m off the post-mission start there)."""
        max_dt = round(self.gnss.dd.max_pair_dt_s * NS_PER_S)
        src = self.source
        for k in range(len(src.pairs) - 1, src.i - 1, -1):
            rem, best = src.pairs[k]
            dt = abs(master.gps_ns - rem.gps_ns)
            if rem.gps_ns < master.gps_ns - max_dt:
                break                                   # older remote epochs are farther still
            if dt <= max_dt and (best is None or dt < abs(best.gps_ns - rem.gps_ns)):
                src.pairs[k] = (rem, master)
                src.cache.pop(k, None)                  # prepared with the old pairing
                self.stats["master epoch: late, re-paired before its epoch was processed"] += 1

    def set_master_position(self, pos_e: FloatArray) -> None:
        self.gnss.master_pos_e = np.asarray(pos_e, dtype=np.float64)
        if self.gnss.master is None:
            self.gnss.master = []

    def add_ephemeris(self, eph: Ephemeris) -> None:
        self.gnss.store.add(eph)

    def add_heading(self, heading: HeadingObservation) -> None:
        self._headings.append(heading)
        self.saw_heading(heading.gps_ns)

    def saw_heading(self, gps_ns: int) -> None:
        """A heading message for ``gps_ns`` arrived (also one without a valid heading)."""
        if self._heading_seen_ns is None or gps_ns > self._heading_seen_ns:
            self._heading_seen_ns = gps_ns

    # ----------------------------------------------------------------- pairing
    def _pair_ready(self, data_now_ns: int) -> None:
        max_dt = round(self.gnss.dd.max_pair_dt_s * NS_PER_S)
        wait = round(self.settings.max_master_wait_s * NS_PER_S)
        dgps = self.gnss.master_pos_e is not None
        while self._remote:
            rem = self._remote[0]
            while self._master and self._master[0].gps_ns < rem.gps_ns - max_dt:
                self._master.popleft()                     # too old for any later remote epoch
            later = any(m.gps_ns >= rem.gps_ns for m in self._master)
            if dgps and not later and data_now_ns - rem.gps_ns < wait:
                self._pair_due_ns = rem.gps_ns + wait
                return                                     # its master epoch may still come
            near = [m for m in self._master if abs(m.gps_ns - rem.gps_ns) <= max_dt]
            best = min(near, key=lambda m: abs(m.gps_ns - rem.gps_ns)) if near and dgps else None
            self.source.pairs.append((rem, best))
            self._remote.popleft()

    # ----------------------------------------------------------------- the loop
    def _restart_pass(self) -> None:
        self._next_init_ns = 0
        self.fp.engine = None
        self.fp.gsf = None
        self.fp.aligned = False
        self.fp.record = ForwardRecord()

    def initialize_from(self, state: StrapdownState, covariance: FloatArray, gyro_drift_b: FloatArray,
                        accel_bias_b: FloatArray) -> bool:
        """Start from a running INS at ``state.gps_ns`` (within the stored rows); False if impossible."""
        rows = self.rows.store.rows()
        if len(rows) == 0 or not rows.start_ns <= state.gps_ns <= rows.end_ns:
            return False
        fp = self.fp
        fp.rows = rows
        eng = InsEngine(state, covariance, fp.cfg, fp.opt.strapdown, gyro_drift_b, accel_bias_b)
        eng.set_rows(rows)
        fp.engine = eng
        fp.aligned = True
        fp.aligned_at_start = True
        fp.aligned_ns = state.gps_ns
        fp.last_epoch_ns = state.gps_ns
        fp.last_mode = "ins-free"
        fp.record = ForwardRecord()
        n = ix.N_STATES
        fp.record.add_epoch(EpochRecord(state.gps_ns, "start", np.eye(n), eng.p.copy(), eng.p.copy(),
                                        np.zeros(n), "ins-free", 0, chain_break=True))
        # epochs older than the state can no longer be used
        self.source.pairs = [p for p in self.source.pairs[self.source.i:] if p[0].gps_ns > state.gps_ns]
        self.source.i = 0
        self.source.cache.clear()
        self.stats["initialized from the running INS"] += 1
        return True

    @property
    def initialized(self) -> bool:
        return self.fp.engine is not None

    def step(self) -> list[EpochResult]:
        """Every event that can be processed with the rows and messages so far; sets :attr:`due_ns`."""
        self.due_ns = None
        self._pair_due_ns = None
        out = self._step()
        if self._pair_due_ns is not None:
            self.due_ns = self._pair_due_ns if self.due_ns is None else min(self.due_ns, self._pair_due_ns)
        return out

    def _step(self) -> list[EpochResult]:
        rows = self.rows.store.rows()
        if len(rows) == 0:
            return []
        fp = self.fp
        fp.rows = rows
        data_now = rows.end_ns
        self._pair_ready(data_now)
        hold = round(self.settings.hold_s * NS_PER_S)
        merge = round(fp.cfg.heading_merge_s * NS_PER_S)
        wait = round(self.settings.max_master_wait_s * NS_PER_S)
        out: list[EpochResult] = []
        if fp.engine is None:
            tag = self.source.peek_tag()
            # the start takes a dual-antenna heading within a second of the epoch (ForwardPass._start)
            if tag is None or data_now < tag + NS_PER_S + hold:
                self.due_ns = None if tag is None else tag + NS_PER_S + hold
                return []
            if tag < rows.start_ns:
                self.source.advance()
                self.stats["epoch: before the stored IMU rows"] += 1
                self.due_ns = data_now                  # the next epoch may be ready now
                return []
            if data_now < self._next_init_ns:
                self.due_ns = self._next_init_ns
                return []
            fp.headings = list(self._headings)
            try:
                first = fp._initialize(self.source, [], None, rows_complete=False)
            except NavError as err:
                self.stats[f"initialization failed: {err}"] += 1
                return []
            if first is None or first == "wait":
                # the levelling decision changes only with a new static-detector window, and once
                # made it stays the same: try again a window later (a try costs two fixes and the
                # detector over up to levelling_max_s of rows; every 64 Hz block would be too much)
                self._next_init_ns = data_now + round(fp.opt.alignment.static_window_s * NS_PER_S)
                self.due_ns = self._next_init_ns
                return []
            out.append(self._result("start"))
        eng = fp.engine
        assert eng is not None
        eng.set_rows(rows)
        while True:
            src = self.source
            nxt = None
            while src.peek_tag() is not None:
                approx = meas.antenna(eng.state, fp.cfg.lever_arm_b_m, eng.last_omega_ib_b).pos_e
                ep = src.prepare(approx)
                if ep is None or ep.reception_ns <= eng.state.gps_ns:
                    if ep is not None:
                        self.stats["epoch: before the filter time"] += 1
                    src.advance()
                    continue
                nxt = ep
                break
            while self._headings and self._headings[0].gps_ns <= eng.state.gps_ns:
                self._headings.popleft()
                self.stats["heading: late (dropped)"] += 1
            head = self._headings[0] if self._headings else None
            t_g = nxt.reception_ns if nxt is not None else None
            t_h = head.gps_ns if head is not None else None
            if t_g is None and t_h is None:
                break
            # as ForwardPass.run: a heading this close to the GNSS epoch is applied with it
            merged = t_g is not None and t_h is not None and abs(t_h - t_g) <= merge
            take_gnss = t_h is None or (t_g is not None and t_g <= t_h) or merged
            t_next = t_g if take_gnss else t_h
            assert t_next is not None
            if max(t_next, t_h if merged and t_h is not None else t_next) + hold > data_now:
                self.due_ns = max(t_next, t_h if merged and t_h is not None else t_next) + hold
                break                                    # wait for the rows (and late messages)
            if self._remote and t_next > self._remote[0].gps_ns - _UNPAIRED_MARGIN_NS:
                break                                    # a remote epoch still waits for its master
            if (take_gnss and not merged and t_g is not None and self._heading_seen_ns is not None
                    and self._heading_seen_ns < t_g - merge and data_now - t_g < wait):
                self.due_ns = t_g + wait
                break                                    # the heading of this epoch may still come
            try:
                fp._advance_with_virtual(t_next)
                if take_gnss:
                    assert nxt is not None
                    fp._gnss_epoch(nxt, heading=head if merged else None)
                    if merged:
                        self._headings.popleft()
                    src.advance()
                else:
                    assert head is not None
                    self._headings.popleft()
                    fp._heading_epoch(head)
            except NavError as err:
                self.stats[f"filter error: {err}"] += 1
                self._restart_pass()
                self.due_ns = data_now                  # the restarted pass may start now
                return out
            eng = fp.engine
            assert eng is not None
            out.append(self._result("gnss" if take_gnss else "heading"))
        self._trim()
        return out

    def _result(self, kind: str) -> EpochResult:
        fp = self.fp
        eng = fp.engine
        assert eng is not None
        new = tuple(fp.results[self._seen_results:])
        self._seen_results = len(fp.results)
        mode = fp.last_mode if fp.aligned else "ins-align"
        last = fp.record.epochs[-1] if fp.record.epochs else None
        dx = last.dx.copy() if last is not None and last.gps_ns == eng.state.gps_ns else np.zeros(ix.N_STATES)
        return EpochResult(eng.state.gps_ns, kind, eng.state, eng.p.copy(), eng.gyro_drift_b.copy(),
                           eng.accel_bias_b.copy(), mode, fp.last_num_sats, new, dx)

    def _trim(self) -> None:
        fp = self.fp
        if len(fp.record.epochs) > 2:
            last = fp.record.epochs[-1]
            fp.record = ForwardRecord()
            fp.record.add_epoch(last)
        if len(fp.results) > 1000:
            fp.results = fp.results[-10:]
            self._seen_results = len(fp.results)
        src = self.source
        if src.i > 200:
            src.pairs = src.pairs[src.i:]
            src.cache = {k - src.i: v for k, v in src.cache.items() if k >= src.i}
            src.i = 0

