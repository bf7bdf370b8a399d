"""Post-mission processing: initialization, the forward filter, alignment, smoothing (pure, no files).

What ``insgps process`` runs after reading its files, and what the benchmarks run on simulated
data. Inputs are 64 Hz compensated rows (:class:`~insgps_ros.nav.filter.engine.ImuRows`), GNSS
observation epochs (remote, optional master), ephemerides and optional dual-antenna headings or,
for the loosely coupled mode, receiver fixes.

Modes: ``dgps`` (a master exists: DD pseudorange and Doppler, eqs. 5.14-5.19; during base-data gaps
the epoch falls back to the undifferenced models with clock states), ``single`` (no master:
undifferenced pseudorange and Doppler), ``loose`` (receiver position/velocity fixes).

Time of a GPS epoch. Receiver time tags are on the receiver clock; the true reception time is
tag - clock bias. It is taken from the signal paths the GPS core already computes: the transmission
time is dated by the pseudorange (t_tx = tag - P/c on the satellite clock, corrected to GPS time),
and t_rx = t_tx + |r_sat - r_rx| / c; the median over satellites is the reception time to within
the atmospheric delays (~30 ns, 0.6 um at 20 m/s). The INS is advanced to exactly that time. Master
epochs keep their own reception times inside the DD model (each receiver's geometry for its own
reception), so millisecond tag differences need no interpolation. Dual-antenna headings are
processed at their own time tags (GPS time).

Initialization (§3.4). At the first GNSS epoch with a fix: position and velocity from GNSS (DGPS +
DD Doppler, else single point). Tilt: eq. 3.6 levelling over the static period that starts there
(up to ``levelling_max_s``), else from the first second's mean specific force with the larger
``moving_tilt_sigma``. Heading: the dual antenna if it has an epoch within 1 s; else the GPS track
when faster than ``gsf_min_speed_mps`` (sigma ``heading_from_track_sigma``); else unknown
(``initial_heading_sigma``, not aligned). The yaw GSF (:mod:`.yaw_gsf`) runs while the heading is
not aligned or its sigma is above the GSF's convergence sigma, and resets the main filter's
heading (with its velocity and position from GNSS) once it has converged and disagrees.
Post-mission, when the heading was aligned only after the start, a second forward pass starts with
the aligned heading carried back to the start through the gyro-integrated heading change (drift
over that time added to its sigma); the smoother runs on that pass. ``forward`` is always the
first pass: what the live system would have had.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import alignment as al
from insgps_ros.nav import earth
from insgps_ros.nav.alignment import AlignmentConfig
from insgps_ros.nav.attitude import quat_to_dcm, wrap_pi
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter import output, smoother
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.config import SPEED_OF_LIGHT_MPS, FilterConfig
from insgps_ros.nav.filter.engine import ImuRows, InsEngine, Steps, initial_covariance
from insgps_ros.nav.filter.kalman import MeasurementSet, UpdateResult, UpdateSummary
from insgps_ros.nav.filter.record import EpochRecord, ForwardRecord, splice
from insgps_ros.nav.filter.yaw_gsf import GsfSettings, YawGsf
from insgps_ros.nav.gnss.double_difference import (
    DdConfig,
    DoubleDifferenceEpoch,
    EpochPair,
    ReferenceSelector,
    form_double_differences,
    match_epochs,
)
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.solutions import (
    SolverConfig,
    dd_doppler_velocity,
    dgps_position,
    single_point_position,
)
from insgps_ros.nav.gnss.types import ObservationEpoch
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.strapdown import StrapdownConfig, StrapdownState, state_from_geodetic

FloatArray = npt.NDArray[np.float64]
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class HeadingObservation:
    """Dual-antenna heading of the body forward axis, clockwise from North (rad), GPS time."""

    gps_ns: int
    heading_rad: float
    sigma_rad: float


@dataclass(frozen=True)
class ReceiverFix:
    """A receiver's antenna position (and velocity) for the loosely coupled mode, ECEF, GPS time."""

    gps_ns: int
    pos_e: FloatArray
    pos_cov_e: FloatArray
    vel_e: FloatArray | None = None
    vel_cov_e: FloatArray | None = None
    num_sats: int = 0


@dataclass
class GnssInputs:
    """Observation epochs in time order and what the models need."""

    store: EphemerisStore
    solver: SolverConfig
    dd: DdConfig
    undifferenced: meas.UndifferencedSettings
    remote: Sequence[ObservationEpoch] = ()
    master: Sequence[ObservationEpoch] | None = None
    master_pos_e: FloatArray | None = None
    # the caller hands the observation epochs over: process() drops them (remote and master
    # emptied) once the forward passes are done, so they are freed before the smoother and the
    # outputs, where the run's memory peaks (insgps process, one IMU part: the epochs as Python
    # objects are ~0.24 MB per minute of a 1 Hz DD run)
    release_after_passes: bool = False


@dataclass(frozen=True)
class ProcessOptions:
    filter: FilterConfig = field(default_factory=FilterConfig)
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    strapdown: StrapdownConfig = field(default_factory=StrapdownConfig)
    levelling_max_s: float = 60.0
    moving_tilt_sigma_rad: float = math.radians(2.0)
    use_gsf: bool = True
    second_pass: bool = True
    smooth: bool = True
    # tests and benchmarks: start with this heading (rad) as if unknown, or as if known
    initial_heading_rad: float | None = None
    initial_heading_known: bool = False
    initial_heading_sigma_rad: float | None = None
    static_gyro_bias: bool = True        # static start: gyro drift from the mean rate
    start_ns: int | None = None  # first GNSS epoch to use (default: the first with a fix)
    end_ns: int | None = None


@dataclass
class PassResult:
    record: ForwardRecord
    stats: Counter[str]
    results: list[UpdateResult | UpdateSummary]    # every update (summaries post-mission)
    aligned_ns: int | None
    aligned_heading_rad: float
    aligned_sigma_rad: float
    start_ns: int
    start_heading_rad: float
    heading_change_to_alignment_rad: float
    engine: InsEngine
    aligned_at_start: bool
    splice_at: tuple[int, int] | None = None   # (this pass's epoch, the first pass's epoch)

    @property
    def nis(self) -> list[tuple[int, str, float, int, int]]:
        """(GPS ns, kind, normalized distance, accepted rows, offered rows) of every update."""
        return [(r.gps_ns, r.kind, r.nis, r.accepted_rows, r.offered_rows) for r in self.results]


@dataclass
class ProcessResult:
    forward: output.Solution
    smoothed: output.Solution | None
    first: PassResult
    final: PassResult
    mode: str

    @property
    def stats(self) -> Counter[str]:
        return self.final.stats


# -- GNSS epochs prepared for the filter ----------------------------------------------------------


@dataclass
class PreparedEpoch:
    tag_ns: int
    reception_ns: int
    dd: DoubleDifferenceEpoch | None = None
    undiff: meas.UndifferencedEpoch | None = None
    fix: ReceiverFix | None = None
    num_sats: int = 0


class GnssSource:
    """Remote epochs (paired with the master) prepared one at a time with the INS position."""

    def __init__(self, gnss: GnssInputs, stats: Counter[str]) -> None:
        self.gnss = gnss
        self.stats = stats
        self.selector = ReferenceSelector(
            gnss.dd.reference_min_elevation_rad, gnss.dd.reference_switch_margin_rad
        )
        if gnss.master is not None:
            if gnss.master_pos_e is None:
                raise NavError("DGPS mode needs the master position")
            pairs: list[tuple[ObservationEpoch, ObservationEpoch | None]] = list(
                match_epochs(gnss.remote, gnss.master, gnss.dd.max_pair_dt_s)
            )
        else:
            pairs = [(r, None) for r in gnss.remote]
        self.pairs = pairs
        self.i = 0
        self.cache: dict[int, PreparedEpoch | None] = {}
        self.keep = True           # False: an epoch's preparation is dropped once the pass moves past it
        self.dd_counts: Counter[str] = Counter()

    def peek_tag(self) -> int | None:
        return None if self.i >= len(self.pairs) else self.pairs[self.i][0].gps_ns

    def prepare(self, approx_pos_e: FloatArray) -> PreparedEpoch | None:
        """The next epoch prepared at ``approx_pos_e`` (cached for a second pass); None if unusable."""
        if self.i in self.cache:
            return self.cache[self.i]
        rem, mas = self.pairs[self.i]
        prepared: PreparedEpoch | None = None
        if mas is not None and self.gnss.master_pos_e is not None:
            try:
                dd = form_double_differences(
                    EpochPair(rem, mas),
                    self.gnss.store,
                    self.gnss.master_pos_e,
                    approx_pos_e,
                    self.gnss.dd,
                    self.selector,
                    counts=self.dd_counts,
                )
                rx = reception_time_ns(dd, approx_pos_e)
                prepared = PreparedEpoch(rem.gps_ns, rx, dd=dd, num_sats=len(dd.remote.transmissions))
            except NavError as err:
                self.stats["epoch: no double differences"] += 1
                log.debug("epoch %d: %s", rem.gps_ns, err)
        elif self.gnss.master is not None:
            self.stats["epoch: no master epoch (base data gap)"] += 1
        if prepared is None:
            try:
                ue = meas.prepare_undifferenced(rem, self.gnss.store, self.gnss.undifferenced, approx_pos_e)
                prepared = PreparedEpoch(rem.gps_ns, ue.reception_gps_ns, undiff=ue, num_sats=len(ue.paths))
            except NavError as err:
                self.stats["epoch: unusable"] += 1
                log.debug("epoch %d: %s", rem.gps_ns, err)
        self.cache[self.i] = prepared
        return prepared

    def advance(self) -> None:
        if not self.keep:
            self.cache.pop(self.i, None)
        self.i += 1

    def rewind(self) -> None:
        self.i = 0

    def keep_no_more(self) -> None:
        """The epochs prepared so far stay (a second pass reads them); later ones are dropped once
        the pass moves past them, and a second pass that reads that far prepares them again."""
        self.keep = False

    def stop_keeping(self) -> None:
        """No later pass reads the epochs again: keep only the current one (re-read within the pass)."""
        self.keep = False
        self.cache = {k: v for k, v in self.cache.items() if k >= self.i}


# -- helpers ---------------------------------------------------------------------------------------


def reception_time_ns(dd: DoubleDifferenceEpoch, remote_pos_e: FloatArray) -> int:
    """True reception time of the remote epoch: transmission time (dated by the pseudorange on the
    satellite clock, corrected to GPS time) plus the light time to ``remote_pos_e``; median over
    the satellites (module docstring)."""
    st = dd.remote.transmissions.states
    # the Earth's rotation during transit changes the range by < 40 m: 0.13 us, left out here
    rng = np.linalg.norm(st.pos_e - np.asarray(remote_pos_e, dtype=np.float64), axis=1)
    transit_s = rng / SPEED_OF_LIGHT_MPS
    return int(np.median(st.gps_ns + np.round(transit_s * NS_PER_S).astype(np.int64)))


def _heading_of_state(state: StrapdownState) -> float:
    return meas.heading_of(state)[0]


def _rotate_heading(state: StrapdownState, delta_rad: float) -> StrapdownState:
    """The same state with its heading increased by delta (rotation about the local vertical)."""
    from insgps_ros.nav.strapdown import apply_correction

    lat, lon, _ = earth.ecef_to_geodetic(state.pos_e)
    up_e = earth.dcm_e_l(lat, lon)[:, 2]
    return apply_correction(state, np.zeros(3), np.zeros(3), -delta_rad * up_e)


def _enu(pos_e: FloatArray) -> FloatArray:
    lat, lon, _ = earth.ecef_to_geodetic(pos_e)
    return earth.dcm_e_l(lat, lon)


@dataclass
class _Fix:
    gps_ns: int
    pos_e: FloatArray  # antenna
    pos_cov: FloatArray
    vel_e: FloatArray | None
    vel_cov: FloatArray | None
    num_sats: int


def _gnss_fix(
    ep: PreparedEpoch, approx: FloatArray, gnss: GnssInputs | None, remote_epoch: ObservationEpoch | None
) -> _Fix | None:
    """A GNSS-only antenna fix of a prepared epoch (initialization, resets, the GSF's velocity)."""
    if ep.fix is not None:
        return _Fix(
            ep.reception_ns, ep.fix.pos_e, ep.fix.pos_cov_e, ep.fix.vel_e, ep.fix.vel_cov_e, ep.fix.num_sats
        )
    if gnss is None:
        return None
    if ep.dd is not None:
        try:
            pos = dgps_position(ep.dd, approx, gnss.solver)
            vel = None
            with contextlib.suppress(NavError):
                vel = dd_doppler_velocity(pos.dd, pos.pos_e, gnss.solver)
            return _Fix(
                ep.reception_ns,
                pos.pos_e,
                pos.cov_e,
                None if vel is None else vel.vel_e,
                None if vel is None else vel.cov_e,
                ep.num_sats,
            )
        except NavError:
            pass
    if remote_epoch is not None:
        try:
            spp = single_point_position(
                remote_epoch,
                gnss.store,
                gnss.solver,
                gnss.undifferenced.klobuchar,
                approx if float(np.linalg.norm(approx)) > 1e6 else None,
            )
            return _Fix(
                ep.reception_ns,
                spp.pos_e,
                spp.cov_e[:3, :3] + np.eye(3) * 9.0,
                spp.vel_e,
                None if spp.vel_cov_e is None else spp.vel_cov_e[:3, :3],
                len(spp.prns),
            )
        except NavError:
            return None
    return None


def _dd_velocity(
    ep: PreparedEpoch, pos_e: FloatArray, gnss: GnssInputs | None
) -> tuple[FloatArray, FloatArray] | None:
    if ep.fix is not None and ep.fix.vel_e is not None and ep.fix.vel_cov_e is not None:
        return ep.fix.vel_e, ep.fix.vel_cov_e
    if ep.dd is not None and gnss is not None:
        try:
            v = dd_doppler_velocity(ep.dd, pos_e, gnss.solver)
            return v.vel_e, v.cov_e
        except NavError:
            return None
    return None


# -- the forward pass --------------------------------------------------------------------------------


class ForwardPass:
    """One forward run of the filter over all inputs (module docstring)."""

    def __init__(
        self,
        rows: ImuRows,
        gnss: GnssInputs | None,
        fixes: Sequence[ReceiverFix] | None,
        headings: Sequence[HeadingObservation],
        options: ProcessOptions,
        source: GnssSource | None,
        progress: Callable[[int], None] | None = None,
    ) -> None:
        self.rows = rows
        self.gnss = gnss
        self.fixes = list(fixes or [])
        self.headings = list(headings)
        self.opt = options
        self.cfg = options.filter
        self.source = source
        self.progress = progress
        self.stats: Counter[str] = Counter()
        # every update (diagnostics; the live filter trims it): in full, or with ``summarize``
        # (post-mission: process()) as an UpdateSummary, without S and dx (~0.5 kB against ~2 kB)
        self.results: list[UpdateResult | UpdateSummary] = []
        self.summarize = False
        self.record = self._new_record()
        self.engine: InsEngine | None = None
        self.aligned = False
        self.gsf: YawGsf | None = None
        self.aligned_ns: int | None = None
        self.aligned_heading = math.nan
        self.aligned_sigma = math.nan
        self.start_heading = math.nan
        self.heading_corrections = 0.0  # sum of heading changes applied by updates/resets
        self.heading_change_to_alignment = 0.0
        self.last_epoch_ns = 0
        self.last_mode = "ins-free"
        self.last_num_sats = 0
        self.last_position_update_ns: int | None = None
        self.rejected_in_row = 0
        self.gsf_dv = np.zeros(3)
        self.gsf_dt = 0.0
        self.clock_initialized = False
        # the next undifferenced update is the first after a mode switch or clock reset: its
        # receiver clock is loosely known, so it is gated with the w-test too (kalman.py, 1b)
        self.undifferenced_w_test = True
        self.aligned_at_start = False
        # second pass: stop once the state agrees with the first pass after its alignment
        self.splice_target: PassResult | None = None
        self.splice_at: tuple[int, int] | None = None
        self._agree = 0
        self._first_index: dict[int, int] = {}
        self._last_fix: ReceiverFix | None = None
        self._gsf_wanted = False

    def _new_record(self) -> ForwardRecord:
        """A record sized for the whole run (an upper bound on epochs and nominal samples: the
        arrays are preallocated address space, only what is written becomes resident)."""
        n_gnss = len(self.source.pairs) if self.source is not None else len(self.fixes)
        span_s = max(self.rows.end_ns - self.rows.start_ns, 0) / NS_PER_S if len(self.rows) else 0.0
        virtual = int(span_s / max(self.cfg.max_propagation_interval_s, 1e-3))
        epochs = n_gnss + len(self.headings) + virtual + 8
        return ForwardRecord(epochs, len(self.rows) + 3 * epochs + 8)

    # -- events -----------------------------------------------------------------------------------

    def _prepared_fixes(self) -> list[PreparedEpoch]:
        return [PreparedEpoch(f.gps_ns, f.gps_ns, fix=f, num_sats=f.num_sats) for f in self.fixes]

    def run(self, start_heading: tuple[float, float] | None = None) -> PassResult:
        src = self.source
        fix_events = self._prepared_fixes() if src is None else []
        fix_i = 0
        head_i = 0
        # initialization
        first = self._initialize(src, fix_events, start_heading)
        if first is None or first == "wait":
            raise NavError("no GNSS epoch with a position fix inside the IMU data")
        start_ns, fix_i = first
        if src is not None and (self.splice_target is not None or self.aligned_at_start
                                or not self.opt.second_pass):
            # the prepared epochs are kept for a second pass only (process()): none follows this one
            src.stop_keeping()
        while head_i < len(self.headings) and self.headings[head_i].gps_ns < start_ns:
            head_i += 1
        end_ns = self.opt.end_ns if self.opt.end_ns is not None else self.rows.end_ns
        end_ns = min(end_ns, self.rows.end_ns)
        cache_ns = round(self.cfg.second_pass_cache_s * NS_PER_S)
        assert self.engine is not None
        while True:
            eng = self.engine
            nxt_gnss: PreparedEpoch | None = None
            if src is not None:
                while src.peek_tag() is not None:
                    approx = eng.state.pos_e + eng.state.dcm_e_b @ self.cfg.lever_arm_b_m
                    ep = src.prepare(approx)
                    if ep is None or ep.reception_ns <= eng.state.gps_ns:
                        if ep is not None:
                            self.stats["epoch: before the filter time"] += 1
                        src.advance()
                        continue
                    nxt_gnss = ep
                    break
            elif fix_i < len(fix_events):
                nxt_gnss = fix_events[fix_i]
            nxt_head = self.headings[head_i] if head_i < len(self.headings) else None
            t_g = nxt_gnss.reception_ns if nxt_gnss is not None else None
            t_h = nxt_head.gps_ns if nxt_head is not None else None
            if t_g is None and t_h is None:
                break
            merge_ns = round(self.cfg.heading_merge_s * NS_PER_S)
            merged = t_g is not None and t_h is not None and abs(t_h - t_g) <= merge_ns
            take_gnss = t_h is None or (t_g is not None and t_g <= t_h) or merged
            t_next = t_g if take_gnss else t_h
            assert t_next is not None
            if t_next > end_ns:
                break
            if t_next <= eng.state.gps_ns:
                if take_gnss:
                    self.stats["epoch: not after the filter time"] += 1
                    if src is not None:
                        src.advance()
                    else:
                        fix_i += 1
                else:
                    head_i += 1
                continue
            self._advance_with_virtual(t_next)
            if take_gnss:
                assert nxt_gnss is not None
                self._gnss_epoch(nxt_gnss, heading=nxt_head if merged else None)
                if merged:
                    head_i += 1
                if src is not None:
                    src.advance()
                else:
                    fix_i += 1
            else:
                assert nxt_head is not None
                self._heading_epoch(nxt_head)
                head_i += 1
            if self.progress is not None:
                self.progress(self.engine.state.gps_ns)
            if self.splice_at is not None:
                break
            if (src is not None and src.keep and self.aligned_ns is not None
                    and self.engine.state.gps_ns > self.aligned_ns + cache_ns):
                src.keep_no_more()     # bounded: a second pass joins long before (ekf.yaml)
        if self.splice_at is not None:
            assert self.engine is not None
            return self._result(start_ns)
        # to the end of the data
        self._advance_with_virtual(end_ns)
        self._epoch(end_ns, "end", None)
        return self._result(start_ns)

    def _result(self, start_ns: int) -> PassResult:
        assert self.engine is not None
        return PassResult(
            self.record,
            self.stats,
            self.results,
            self.aligned_ns,
            self.aligned_heading,
            self.aligned_sigma,
            start_ns,
            self.start_heading,
            self.heading_change_to_alignment,
            self.engine,
            self.aligned_at_start,
            self.splice_at,
        )

    def _check_splice(self, t_ns: int, k: int) -> None:
        """Second pass: agree with the first pass (post-alignment) for a while -> stop, splice there."""
        target = self.splice_target
        eng = self.engine
        assert target is not None and eng is not None
        if target.aligned_ns is None or t_ns < target.aligned_ns + round(self.cfg.splice_min_s * NS_PER_S):
            return
        if not self._first_index:
            self._first_index = {e.gps_ns: i for i, e in enumerate(target.record.epochs)}
        k1 = self._first_index.get(t_ns)
        post1 = None if k1 is None else target.record.epochs[k1].post_nav
        if k1 is None or post1 is None or target.record.epochs[k1].chain_break:
            self._agree = 0
            return
        st = eng.state
        here = np.concatenate([st.pos_e, st.vel_e, st.q_e_b])
        from insgps_ros.nav.filter.record import _nav_difference

        d = _nav_difference(here, post1)[:9]
        p9 = eng.p[:9, :9]
        if float(d @ np.linalg.solve(p9, d)) < self.cfg.splice_max_mahalanobis:
            self._agree += 1
        else:
            self._agree = 0
        if self._agree >= self.cfg.splice_epochs:
            self.splice_at = (k, k1)

    # -- initialization -----------------------------------------------------------------------------

    def _initialize(
        self,
        src: GnssSource | None,
        fix_events: list[PreparedEpoch],
        start_heading: tuple[float, float] | None,
        rows_complete: bool = True,
    ) -> tuple[int, int] | Literal["wait"] | None:
        """Start at the first GNSS epoch with a fix (module docstring). ``rows_complete`` False (the
        live filter: rows still arriving): "wait" while the rows do not reach that epoch or do not
        yet decide the levelling (:func:`~insgps_ros.nav.alignment.start_levelling`); nothing is
        consumed then, so the live start is the post-mission one."""
        rows = self.rows
        approx = np.zeros(3)
        fix_i = 0
        while True:
            if src is not None:
                tag = src.peek_tag()
                if tag is None:
                    return None
                rem = src.pairs[src.i][0]
                if self.opt.start_ns is not None and tag < self.opt.start_ns:
                    src.advance()
                    continue
                spp_seed = _gnss_fix(PreparedEpoch(tag, tag), approx, self.gnss, rem)
                if spp_seed is None:
                    src.advance()
                    continue
                ep = src.prepare(spp_seed.pos_e)
                if ep is None:
                    src.advance()
                    continue
                fix = _gnss_fix(ep, spp_seed.pos_e, self.gnss, rem)
            else:
                if fix_i >= len(fix_events):
                    return None
                ep = fix_events[fix_i]
                if self.opt.start_ns is not None and ep.reception_ns < self.opt.start_ns:
                    fix_i += 1
                    continue
                fix = _gnss_fix(ep, approx, None, None)
            t0 = ep.reception_ns
            if not rows_complete and fix is not None and t0 >= rows.end_ns:
                return "wait"
            if fix is None or t0 < rows.start_ns or t0 >= rows.end_ns:
                if src is not None:
                    src.advance()
                else:
                    fix_i += 1
                continue
            break
        lev = self._levelling(t0, fix, rows_complete)
        if lev is None:
            return "wait"
        self._start(t0, fix, start_heading, lev)
        # the initializing epoch is also the first update
        self._gnss_epoch(ep, first=True)
        if src is not None:
            src.advance()
        else:
            fix_i += 1
        return t0, fix_i

    def _levelling(self, t0: int, fix: _Fix, rows_complete: bool) -> al.StartLevelling | None:
        """The levelling rule at t0 (:func:`~insgps_ros.nav.alignment.start_levelling`)."""
        opt = self.opt
        rows = self.rows
        i0 = int(np.searchsorted(rows.gps_ns_end, t0, side="left"))
        max_rows = int(opt.levelling_max_s * NS_PER_S / rows.dt_ns)
        seg = slice(i0, i0 + max_rows)
        speed = math.inf if fix.vel_e is None else float(np.linalg.norm(fix.vel_e))
        # the GPS speed vetoes a static IMU only when it is clearly above its own noise
        speed_sigma = math.inf if fix.vel_cov is None else math.sqrt(float(np.trace(fix.vel_cov)) / 3.0)
        moving = speed > max(opt.alignment.static_max_gps_speed_mps, 3.0 * speed_sigma)
        return al.start_levelling(rows.gps_ns_end[seg], rows.omega_ib_b[seg], rows.f_b[seg], opt.alignment,
                                  max_rows, int(NS_PER_S / rows.dt_ns), moving, rows_complete)

    def _start(self, t0: int, fix: _Fix, start_heading: tuple[float, float] | None,
               lev: al.StartLevelling) -> None:
        cfg = self.cfg
        opt = self.opt
        rows = self.rows
        i0 = int(np.searchsorted(rows.gps_ns_end, t0, side="left"))
        speed = math.inf if fix.vel_e is None else float(np.linalg.norm(fix.vel_e))
        static = lev.static
        p = lev.period
        if static:
            assert p is not None
            f_mean = rows.f_b[i0 + p.first : i0 + p.stop].mean(axis=0)
            roll, pitch = al.level(f_mean)
            tilt_sigma = math.hypot(cfg.accel_bias_sigma_mps2 / 9.8, cfg.initial_tilt_sigma_rad * 0.1)
            self.stats["init: levelled static (s)"] = int(p.duration_s)
        else:
            roll, pitch = al.level(rows.f_b[i0 : i0 + lev.rows].mean(axis=0))
            tilt_sigma = opt.moving_tilt_sigma_rad
            self.stats["init: levelled moving"] = 1
        # heading
        known = False
        if start_heading is not None:
            heading, h_sigma = start_heading
            known = True
        elif opt.initial_heading_rad is not None:
            heading = opt.initial_heading_rad
            h_sigma = (
                cfg.heading_from_track_sigma_rad
                if opt.initial_heading_known
                else cfg.initial_heading_sigma_rad
            )
            if opt.initial_heading_sigma_rad is not None:
                h_sigma = opt.initial_heading_sigma_rad
            known = opt.initial_heading_known
        else:
            near = [h for h in self.headings if abs(h.gps_ns - t0) <= NS_PER_S]
            if near:
                h0 = min(near, key=lambda h: abs(h.gps_ns - t0))
                heading, h_sigma, known = h0.heading_rad, max(h0.sigma_rad, cfg.heading_sigma_floor_rad), True
                self.stats["init: heading from the dual antenna"] = 1
            elif fix.vel_e is not None and speed > cfg.gsf_min_speed_mps:
                v_l = _enu(fix.pos_e).T @ fix.vel_e
                heading = math.atan2(v_l[0], v_l[1]) % (2 * math.pi)
                h_sigma, known = cfg.heading_from_track_sigma_rad, True
                self.stats["init: heading from the GPS track"] = 1
            else:
                heading, h_sigma = 0.0, cfg.initial_heading_sigma_rad
                self.stats["init: heading unknown (alignment pending)"] = 1
        lat, lon, h = earth.ecef_to_geodetic(fix.pos_e)
        dcm_e_l = earth.dcm_e_l(lat, lon)
        vel_ant = np.zeros(3) if fix.vel_e is None else fix.vel_e
        probe = state_from_geodetic(t0, lat, lon, h, dcm_e_l.T @ vel_ant, roll, pitch, heading)
        omega = rows.omega_ib_b[min(i0, len(rows) - 1)]
        ant = meas.antenna(probe, cfg.lever_arm_b_m, omega)
        state = StrapdownState(
            t0,
            probe.pos_e - (ant.pos_e - probe.pos_e),
            probe.vel_e - (ant.vel_e - probe.vel_e),
            probe.q_e_b,
            omega,
            rows.f_b[min(i0, len(rows) - 1)],
        )
        arm_h = float(np.hypot(cfg.lever_arm_b_m[0], cfg.lever_arm_b_m[1]))
        pos_sigma = math.sqrt(
            max(float(np.trace(fix.pos_cov)) / 3.0, cfg.initial_position_sigma_m**2 * 0.01)
            + (arm_h * min(h_sigma, 2.0)) ** 2
        )
        vel_sigma = (
            cfg.initial_velocity_sigma_mps
            if fix.vel_cov is None
            else max(math.sqrt(float(np.trace(fix.vel_cov)) / 3.0), 0.02)
        )
        p0 = initial_covariance(cfg, pos_sigma, vel_sigma, tilt_sigma, h_sigma, dcm_e_l)
        eng = InsEngine(state, p0, cfg, opt.strapdown)
        eng.set_rows(rows)
        if static and opt.static_gyro_bias:
            assert p is not None
            self._gyro_bias_from_static(eng, rows.omega_ib_b[i0 + p.first : i0 + p.stop],
                                        p.duration_s, lat, dcm_e_l, known)
        self.engine = eng
        self.aligned = known
        self.aligned_at_start = known
        if known:
            self.aligned_ns = t0
            self.aligned_heading = heading
            self.aligned_sigma = h_sigma
        self.start_heading = heading
        self.last_epoch_ns = t0
        self.record.add_samples(np.array([t0]), state.pos_e[None], state.vel_e[None], state.q_e_b[None], 0)
        self.record.add_epoch(
            EpochRecord(
                t0,
                "start",
                np.eye(ix.N_STATES),
                eng.p.copy(),
                eng.p.copy(),
                np.zeros(ix.N_STATES),
                "ins-free",
                0,
                chain_break=True,
            )
        )
        self._gsf_wanted = opt.use_gsf and (not known or h_sigma > cfg.gsf_converged_sigma_rad)
        if self._gsf_wanted:
            if fix.vel_e is not None:
                self._start_gsf(dcm_e_l.T @ (fix.vel_e - (ant.vel_e - probe.vel_e)), vel_sigma)
            elif static:          # a receiver without velocity, standing still
                self._start_gsf(np.zeros(3), cfg.initial_velocity_sigma_mps)
        if not known:
            rec = self.record.epochs[-1]
            extra = self._alignment_uncertainty()
            self.record.amend_last(p_prior=rec.p_prior + extra, p_post=rec.p_post + extra)

    def _gyro_bias_from_static(self, eng: InsEngine, omega: FloatArray, seconds: float, lat: float,
                               dcm_e_l: FloatArray, heading_known: bool) -> None:
        """Static start: the gyro drift estimate is the mean rate minus the Earth's rotation.

        With the heading unknown only the vertical part of the Earth rate is known (from the tilt),
        so the horizontal part (Omega cos lat, 11 deg/h at 51 deg) stays in the drift's sigma, as
        the white noise averaged over the static period does. A large turn-on bias (a MEMS unit's
        0.1-1 deg/s) is removed before the vehicle moves instead of turning into heading error.
        """
        cfg = self.cfg
        c_b_e = eng.state.dcm_e_b.T
        earth_l = earth.OMEGA_IE_RADPS * np.array([0.0, math.cos(lat), math.sin(lat)])
        if heading_known:
            earth_b = c_b_e @ dcm_e_l @ earth_l
            horizontal_var = 0.0
        else:
            up_b = c_b_e @ dcm_e_l[:, 2]
            earth_b = up_b * earth_l[2]
            horizontal_var = earth_l[1] ** 2
        up_b = c_b_e @ dcm_e_l[:, 2]
        bias = omega.mean(axis=0) - earth_b
        noise_var = cfg.gyro_noise_radps_per_rthz**2 / max(seconds, 1.0)
        p_bias = np.eye(3) * noise_var + horizontal_var * (np.eye(3) - np.outer(up_b, up_b))
        # never claim more than the configured prior where it is smaller (a short static period)
        prior = cfg.gyro_drift_sigma_radps**2
        capped = np.minimum(np.diag(p_bias), prior)
        p_bias = np.where(np.eye(3, dtype=bool), capped[:, None] * np.eye(3), p_bias)
        eng.gyro_drift_b = eng.gyro_drift_b + bias
        eng.reset_states(ix.GYRO, np.zeros(3))
        eng.p[ix.GYRO, ix.GYRO] = p_bias
        self.stats["init: gyro drift from the static period (deg/h, norm)"] = round(
            float(np.degrees(np.linalg.norm(bias)) * 3600.0))

    def _start_gsf(self, vel_l: FloatArray, sigma_mps: float) -> None:
        cfg = self.cfg
        self.gsf = YawGsf(
            GsfSettings(
                cfg.gsf_models,
                cfg.accel_noise_mps2_per_rthz,
                cfg.gyro_noise_radps_per_rthz,
                cfg.gyro_drift_sigma_radps,
                cfg.gsf_tilt_sigma_rad,
                cfg.gsf_velocity_sigma_floor_mps,
            ),
            vel_l,
            sigma_mps,
        )

    # -- propagation --------------------------------------------------------------------------------

    def _advance(self, t_ns: int) -> None:
        eng = self.engine
        assert eng is not None
        steps = eng.advance_to(t_ns)
        seg = len(self.record.epochs) - 1
        self.record.add_samples(steps.gps_ns, steps.pos_e, steps.vel_e, steps.q_e_b, seg)
        if self.gsf is not None and len(steps):
            self._gsf_accumulate(steps)

    def _advance_with_virtual(self, t_ns: int) -> None:
        max_ns = round(self.cfg.max_propagation_interval_s * NS_PER_S)
        assert self.engine is not None
        while t_ns - self.last_epoch_ns > max_ns * 1.5:
            t_v = self.last_epoch_ns + max_ns
            self._advance(t_v)
            self._epoch(t_v, "virtual", None)
        self._advance(t_ns)

    def _gsf_accumulate(self, steps: Steps) -> None:
        c = quat_to_dcm(steps.q_e_b)
        dv_e = np.einsum("nij,nj->i", c, steps.f_b * steps.dt_s[:, None])
        self.gsf_dv += dv_e
        self.gsf_dt += float(steps.dt_s.sum())

    # -- epochs -------------------------------------------------------------------------------------

    def _epoch(
        self,
        t_ns: int,
        kind: str,
        build: Callable[[], list[MeasurementSet]] | None,
        num_sats: int = 0,
        positioning: str | None = None,
    ) -> list[UpdateResult]:
        """Record an epoch at the nominal's time with one joint update of the sets ``build`` makes."""
        eng = self.engine
        assert eng is not None and eng.state.gps_ns == t_ns
        phi = eng.propagate_covariance()
        p_prior = eng.p.copy()
        pre = eng.state
        pre_g, pre_a = eng.gyro_drift_b.copy(), eng.accel_bias_b.copy()
        pre_clock = (eng.clock_m, eng.clock_drift_mps)
        out: list[UpdateResult] = []
        sets = build() if build is not None else []
        if sets:
            track = self.gsf is not None or not self.aligned
            h_before = _heading_of_state(eng.state) if track else 0.0
            out = eng.update_many(sets)
            self.results.extend([UpdateSummary.of(r) for r in out] if self.summarize else out)
            if track and any(r.accepted_rows for r in out):
                dh = float(wrap_pi(_heading_of_state(eng.state) - h_before))
                self.heading_corrections += dh
                if self.gsf is not None:
                    self.gsf.shift(dh)
        post = eng.state
        dx = _state_difference(
            pre,
            post,
            pre_g,
            eng.gyro_drift_b,
            pre_a,
            eng.accel_bias_b,
            pre_clock,
            (eng.clock_m, eng.clock_drift_mps),
        )
        accepted_pos = any(
            r.accepted_rows and r.kind in ("dd_pseudorange", "pseudorange", "position") for r in out
        )
        if accepted_pos and positioning is not None:
            self.last_mode = positioning
            self.last_num_sats = num_sats
            self.last_position_update_ns = t_ns
        elif self.last_position_update_ns is None or t_ns - self.last_position_update_ns > 1.5 * NS_PER_S:
            self.last_mode = "ins-free"
            self.last_num_sats = 0
        # the position measurement offered and rejected whole: the state, not the fix, is suspect
        position_sets = [r for r in out if r.kind in ("dd_pseudorange", "pseudorange", "position")]
        if position_sets and not any(r.accepted_rows for r in position_sets):
            self.rejected_in_row += 1
        elif position_sets:
            self.rejected_in_row = 0
        mode = self.last_mode if self.aligned else "ins-align"
        p_post = eng.p.copy()
        if not self.aligned:
            extra = self._alignment_uncertainty()
            p_prior, p_post = p_prior + extra, p_post + extra
        seg = self.record.add_epoch(
            EpochRecord(t_ns, kind, phi, p_prior, p_post, dx, mode, self.last_num_sats, False,
                        np.concatenate([post.pos_e, post.vel_e, post.q_e_b]))
        )
        if self.splice_target is not None and kind == "gnss":
            self._check_splice(t_ns, seg)
        self.record.add_samples(np.array([t_ns]), post.pos_e[None], post.vel_e[None], post.q_e_b[None], seg)
        self.last_epoch_ns = t_ns
        return out

    def _heading_set(self, ho: HeadingObservation) -> MeasurementSet:
        """Heading measurement at the nominal's time; an observation up to ``heading_merge_s`` away is
        brought to it with the heading rate (error ~ heading acceleration x dt^2 / 2)."""
        eng = self.engine
        assert eng is not None
        m = meas.heading(eng.state, ho.heading_rad, ho.sigma_rad, self.cfg, eng.state.gps_ns)
        dt = (ho.gps_ns - eng.state.gps_ns) / NS_PER_S
        if dt != 0.0:
            rate = meas.heading_rate(eng.state, eng.last_omega_ib_b)
            m = replace(m, z=np.array([float(wrap_pi(m.z[0] - rate * dt))]))
        return m

    def _gnss_epoch(
        self, ep: PreparedEpoch, first: bool = False, heading: HeadingObservation | None = None
    ) -> None:
        eng = self.engine
        assert eng is not None
        cfg = self.cfg
        t = ep.reception_ns
        positioning: str | None = None
        if ep.dd is not None:
            positioning = "ins-dgps"
            self.stats["epochs: DGPS"] += 1
            self.undifferenced_w_test = True
        elif ep.undiff is not None:
            self._init_clock(ep.undiff)
            positioning = "ins-spp"
            self.stats["epochs: single receiver"] += 1
        elif ep.fix is not None:
            positioning = "ins-gnss"
            self.stats["epochs: loosely coupled"] += 1

        def build() -> list[MeasurementSet]:
            a = meas.antenna(eng.state, cfg.lever_arm_b_m, eng.last_omega_ib_b)
            sets: list[MeasurementSet] = []
            if ep.dd is not None:
                sets.append(meas.dd_pseudorange(ep.dd, a, cfg, t))
                rr = meas.dd_range_rate(ep.dd, a, cfg, t)
                if rr is not None:
                    sets.append(rr)
            elif ep.undiff is not None and self.gnss is not None:
                sol = self.gnss.solver
                undiff = meas.undifferenced(
                    ep.undiff,
                    a,
                    eng.clock_m,
                    eng.clock_drift_mps,
                    cfg,
                    self.gnss.undifferenced,
                    t,
                    sol.pseudorange_sigma_floor_m,
                    sol.pseudorange_sigma_elevation_m,
                    sol.range_rate_sigma_floor_mps,
                    sol.range_rate_sigma_elevation_mps,
                )
                if self.undifferenced_w_test:
                    undiff = [replace(m, w_test=True) for m in undiff]
                    self.stats["single receiver: w-tested epochs (mode switch, clock reset)"] += 1
                sets.extend(undiff)
            elif ep.fix is not None:
                sets.append(meas.position(a, ep.fix.pos_e, ep.fix.pos_cov_e, cfg, t))
                if ep.fix.vel_e is not None and ep.fix.vel_cov_e is not None:
                    sets.append(meas.velocity(a, ep.fix.vel_e, ep.fix.vel_cov_e, cfg, t))
            if heading is not None:
                sets.append(self._heading_set(heading))
            return sets

        if self.gsf is None and self._gsf_wanted and not self.aligned and ep.fix is not None and not first:
            v = self._velocity_from_fixes(ep.fix)      # a position-only receiver: start when moving
            if v is not None:
                c_e_l = _enu(eng.state.pos_e)
                self._start_gsf(c_e_l.T @ v[0], math.sqrt(float(np.trace(v[1])) / 3.0))
        elif self.gsf is not None and not first:
            self._gsf_step(ep)
        if ep.fix is not None and ep.fix.vel_e is None and self.gsf is None:
            self._last_fix = ep.fix
        out = self._epoch(t, "gnss", build, ep.num_sats, positioning)
        if any(r.kind == "pseudorange" and r.accepted_rows for r in out):
            self.undifferenced_w_test = False
        if heading is not None:
            self.stats["epochs: heading"] += 1
            self._check_heading_alignment(heading.gps_ns)
        if self.rejected_in_row >= cfg.rejected_epochs_before_reset:
            self._reset_from_gnss(ep, "position measurements rejected")

    def _init_clock(self, ue: meas.UndifferencedEpoch) -> None:
        """Set the receiver clock states from the residuals when unknown or after a jump (ms steering)."""
        eng = self.engine
        assert eng is not None and self.gnss is not None
        a = meas.antenna(eng.state, self.cfg.lever_arm_b_m, eng.last_omega_ib_b)
        clock = meas.clock_from_pseudoranges(ue, a.pos_e, self.gnss.undifferenced)
        sigma = math.sqrt(max(eng.p[ix.CLOCK, ix.CLOCK], 0.0))
        if not self.clock_initialized or abs(clock - eng.clock_m) > max(1.0e4, 10.0 * sigma):
            eng.clock_m = clock
            eng.clock_drift_mps = meas.clock_drift_from_range_rates(ue, a)
            eng.reset_states([ix.CLOCK, ix.CLOCK_DRIFT], np.array([100.0**2, 10.0**2]))
            self.undifferenced_w_test = True
            self.clock_initialized = True
            self.stats["clock (re)initialized"] += 1

    def _heading_epoch(self, ho: HeadingObservation) -> None:
        eng = self.engine
        assert eng is not None
        self._epoch(ho.gps_ns, "heading", lambda: [self._heading_set(ho)], self.last_num_sats, None)
        self.stats["epochs: heading"] += 1
        self._check_heading_alignment(ho.gps_ns)

    def _check_heading_alignment(self, t_ns: int) -> None:
        eng = self.engine
        assert eng is not None
        if self.aligned:
            return
        res = next((r for r in reversed(self.results) if r.kind == "heading"), None)
        if res is not None and res.accepted_rows and res.gps_ns == eng.state.gps_ns:
            self.aligned = True
            self.aligned_ns = eng.state.gps_ns
            self.aligned_heading = _heading_of_state(eng.state)
            self.aligned_sigma = self._heading_sigma()
            self.heading_change_to_alignment = self._gyro_heading_change()

    def _heading_sigma(self) -> float:
        eng = self.engine
        assert eng is not None
        _, dh = meas.heading_of(eng.state)
        return math.sqrt(max(float(dh @ eng.p[ix.ATT, ix.ATT] @ dh), 0.0))

    def _alignment_uncertainty(self) -> FloatArray:
        """What the recorded covariance must add while the heading is not aligned (``ins-align`` rows).

        The main filter keeps a heading sigma its linear model can work with (initial_heading_sigma);
        the true heading error is what the yaw GSF says: its weighted offset from the main nominal
        and its spread (before the GSF has a velocity: anything, the variance of a uniform angle,
        pi^2/3). The heading variance is raised to that, and the IMU point's horizontal position,
        which the antenna fixes give only through the lever arm, gets the lever arm's displacement
        for that heading error: E|(R(psi) - I) l_h|^2 = 2 |l_h|^2 (1 - exp(-sigma^2 / 2)) for a
        Gaussian psi, minus the part the filter already carries, on each horizontal axis. Only the
        record (outputs, smoother) sees it; the filter's own P is left to the linear model. Once the
        GSF has aligned the heading (``_reset_heading``) nothing is added.
        """
        eng = self.engine
        assert eng is not None
        extra = np.zeros((ix.N_STATES, ix.N_STATES))
        var_p = self._heading_sigma() ** 2
        uniform = math.pi**2 / 3.0
        if self.gsf is not None:
            offset, sigma = self.gsf.offset()
            target = min(max(var_p, offset**2 + sigma**2), uniform)
        else:
            target = uniform
        if target <= var_p:
            return extra
        c_e_l = _enu(eng.state.pos_e)
        up, east, north = c_e_l[:, 2], c_e_l[:, 0], c_e_l[:, 1]
        extra[ix.ATT, ix.ATT] = (target - var_p) * np.outer(up, up)
        arm_h2 = float(self.cfg.lever_arm_b_m[0] ** 2 + self.cfg.lever_arm_b_m[1] ** 2)
        d_pos = 2.0 * arm_h2 * (math.exp(-var_p / 2.0) - math.exp(-target / 2.0))
        extra[ix.POS, ix.POS] = d_pos * (np.outer(east, east) + np.outer(north, north))
        return extra

    def _gyro_heading_change(self) -> float:
        """Heading change since the start from the gyros alone (nominal change minus corrections)."""
        eng = self.engine
        assert eng is not None
        return float(wrap_pi(_heading_of_state(eng.state) - self.start_heading)) - self.heading_corrections

    # -- heading alignment (GSF) ---------------------------------------------------------------------

    def _gsf_step(self, ep: PreparedEpoch) -> None:
        eng = self.engine
        gsf = self.gsf
        assert eng is not None and gsf is not None
        cfg = self.cfg
        c_e_l = _enu(eng.state.pos_e)
        v_l = c_e_l.T @ eng.state.vel_e
        omega_l = c_e_l.T @ earth.OMEGA_IE_E
        dv_l = c_e_l.T @ self.gsf_dv - 2.0 * np.cross(omega_l, v_l) * self.gsf_dt
        gsf.predict(dv_l[:2], self.gsf_dt)
        self.gsf_dv = np.zeros(3)
        self.gsf_dt = 0.0
        a = meas.antenna(eng.state, cfg.lever_arm_b_m, eng.last_omega_ib_b)
        vel = _dd_velocity(ep, a.pos_e, self.gnss)
        if vel is None and ep.fix is not None:
            vel = self._velocity_from_fixes(ep.fix)
        if vel is None:
            return
        v_ant_l = c_e_l.T @ vel[0]
        sigma = math.sqrt(max(float(np.trace((c_e_l.T @ vel[1] @ c_e_l)[:2, :2])) / 2.0, 0.0))
        u_l = c_e_l.T @ (a.vel_e - eng.state.vel_e)
        gsf.update(v_ant_l[:2], sigma, u_l[:2])
        offset, sig = gsf.offset()
        speed = float(np.hypot(v_ant_l[0], v_ant_l[1]))
        if sig > cfg.gsf_converged_sigma_rad or speed < cfg.gsf_min_speed_mps:
            return
        main_sigma = self._heading_sigma()
        if not self.aligned or abs(offset) > max(
            cfg.gsf_min_reset_difference_rad, cfg.gsf_reset_margin * math.hypot(sig, main_sigma)
        ):
            self._reset_heading(ep, offset, sig)
        elif main_sigma < cfg.gsf_converged_sigma_rad:
            self.gsf = None  # the main filter has the heading: the bank is no longer needed
            self.stats["gsf: stopped (main filter aligned)"] += 1

    def _velocity_from_fixes(self, fix: ReceiverFix) -> tuple[FloatArray, FloatArray] | None:
        """A receiver that gives positions only: the GSF's velocity from this fix and the previous one
        (their mean velocity, dated half an interval back; sigma covers 1 m/s^2 over that lag)."""
        prev = self._last_fix
        self._last_fix = fix
        if prev is None or not 0 < fix.gps_ns - prev.gps_ns <= 2 * NS_PER_S:
            return None
        dt = (fix.gps_ns - prev.gps_ns) / NS_PER_S
        vel = (fix.pos_e - prev.pos_e) / dt
        cov = (fix.pos_cov_e + prev.pos_cov_e) / dt**2 + np.eye(3) * (0.5 * dt) ** 2
        return vel, cov

    def _reset_heading(self, ep: PreparedEpoch, offset: float, sigma: float) -> None:
        eng = self.engine
        assert eng is not None
        heading_before = _heading_of_state(eng.state)
        # the antenna position the DD updates have estimated is kept (the heading error moved only the
        # IMU point, by the lever arm); velocity comes from the epoch's GNSS velocity
        antenna_before = meas.antenna(eng.state, self.cfg.lever_arm_b_m, eng.last_omega_ib_b).pos_e
        eng.replace_state(_rotate_heading(eng.state, offset))
        self.heading_corrections += offset
        if self.gsf is not None:
            self.gsf.shift(offset)
        self.stats["gsf: heading reset"] += 1
        log.info(
            "yaw GSF: heading reset by %.1f deg (sigma %.2f deg) at GPS ns %d",
            math.degrees(offset),
            math.degrees(sigma),
            eng.state.gps_ns,
        )
        self._reset_from_gnss(ep, "heading alignment", heading_sigma=sigma,
                              keep_antenna=(antenna_before, offset))
        if not self.aligned:
            self.aligned = True
        self.aligned_ns = eng.state.gps_ns
        self.aligned_heading = float(wrap_pi(heading_before + offset)) % (2 * math.pi)
        self.aligned_sigma = sigma
        self.heading_change_to_alignment = self._gyro_heading_change()

    def _reset_from_gnss(self, ep: PreparedEpoch, why: str, heading_sigma: float | None = None,
                         keep_antenna: tuple[FloatArray, float] | None = None) -> None:
        """Position/velocity (and heading variance) from a GNSS fix; the smoother does not cross it.

        ``keep_antenna`` (heading reset: the filter's antenna position before the reset, the heading
        offset): the horizontal position is the fix's (the filter's was propagated with the specific
        force turned by the heading error, by an amount its covariance does not know), the height
        the filter's and the fix's combined by their variances: a heading error does not touch the
        height, and a single-epoch DGPS height is 2-4 times worse than the filter's (a reset to it
        put 1.9 m of height error into a 0.13 m solution).
        """
        eng = self.engine
        assert eng is not None
        cfg = self.cfg
        if eng.cov_gps_ns != eng.state.gps_ns:
            eng.propagate_covariance()
        p_pos_before = eng.p[ix.POS, ix.POS].copy()
        a = meas.antenna(eng.state, cfg.lever_arm_b_m, eng.last_omega_ib_b)
        fix = _gnss_fix(ep, a.pos_e, self.gnss, None)
        if fix is None:
            self.stats[f"reset impossible ({why}): no GNSS fix"] += 1
            return
        offset_pos = a.pos_e - eng.state.pos_e
        offset_vel = a.vel_e - eng.state.vel_e
        last = self._last_fix
        if fix.vel_e is None and ep.fix is not None and last is not None and last is not ep.fix:
            dt_s = (ep.fix.gps_ns - last.gps_ns) / NS_PER_S
            if 0.0 < dt_s <= 2.0:       # a position-only receiver: the velocity of its last two fixes
                fix.vel_e = (ep.fix.pos_e - last.pos_e) / dt_s
                fix.vel_cov = np.eye(3) * (0.5 * dt_s) ** 2
        vel = eng.state.vel_e if fix.vel_e is None else fix.vel_e - offset_vel
        pos_ant = fix.pos_e
        arm2 = float(cfg.lever_arm_b_m @ cfg.lever_arm_b_m)
        h_var = heading_sigma**2 if heading_sigma is not None else self._heading_sigma() ** 2
        p_fix = 0.5 * (fix.pos_cov + fix.pos_cov.T)
        if keep_antenna is not None:
            # the height: the filter's antenna height and the epoch's fix combined by their variances
            # (the prior is the filter's before this epoch's update, so the two are independent)
            keep_antenna_e, _ = keep_antenna
            up = _enu(eng.state.pos_e)[:, 2]
            var_keep = float(up @ p_pos_before @ up)
            var_fix = float(up @ p_fix @ up)
            w = var_fix / max(var_keep + var_fix, 1e-12)
            pos_ant = fix.pos_e + up * (w * float(up @ (keep_antenna_e - fix.pos_e)))
            var_up = var_keep * var_fix / max(var_keep + var_fix, 1e-12)
            horizontal = np.eye(3) - np.outer(up, up)
            p_fix = horizontal @ p_fix @ horizontal + var_up * np.outer(up, up)
        eng.replace_state(StrapdownState(eng.state.gps_ns, pos_ant - offset_pos, vel, eng.state.q_e_b))
        pos_var = max(float(np.trace(fix.pos_cov)) / 3.0, 0.01)
        vel_var = (
            cfg.initial_velocity_sigma_mps**2
            if fix.vel_cov is None
            else max(float(np.trace(fix.vel_cov)) / 3.0, 1e-4)
        )
        eng.reset_states(ix.POS, np.full(3, pos_var))
        eng.reset_states(ix.VEL, np.full(3, vel_var))
        # the fix's own covariance (a DGPS fix's vertical sigma is 1.5-2x its horizontal one), plus the
        # lever arm turned by the heading's uncertainty (the fix is the antenna's, the state the IMU's)
        p_pos = p_fix + np.eye(3) * arm2 * h_var
        eng.p[ix.POS, ix.POS] = p_pos + np.diag(np.maximum(0.01 - np.diag(p_pos), 0.0))
        if fix.vel_cov is not None:
            eng.p[ix.VEL, ix.VEL] = 0.5 * (fix.vel_cov + fix.vel_cov.T) + np.eye(3) * 1e-4
        if heading_sigma is not None:
            c_e_l = _enu(eng.state.pos_e)
            tilt = cfg.initial_tilt_sigma_rad
            p_att_l = c_e_l.T @ eng.p[ix.ATT, ix.ATT] @ c_e_l
            tilt_var = np.clip(np.diag(p_att_l)[:2], 1e-10, tilt**2)
            att_l = np.diag([tilt_var[0], tilt_var[1], heading_sigma**2])
            eng.p[ix.ATT, :] = 0.0
            eng.p[:, ix.ATT] = 0.0
            eng.p[ix.ATT, ix.ATT] = c_e_l @ att_l @ c_e_l.T
        self.rejected_in_row = 0
        self.stats[f"reset: {why}"] += 1
        # the record: an epoch that breaks the smoothing chain
        self.record.amend_last(p_post=eng.p, chain_break=True)
        st = eng.state
        self.record.add_samples(
            np.array([st.gps_ns]), st.pos_e[None], st.vel_e[None], st.q_e_b[None], len(self.record.epochs) - 1
        )


def _state_difference(
    pre: StrapdownState,
    post: StrapdownState,
    g0: FloatArray,
    g1: FloatArray,
    a0: FloatArray,
    a1: FloatArray,
    c0: tuple[float, float],
    c1: tuple[float, float],
) -> FloatArray:
    """The prior nominal's error relative to the posterior (error-state coordinates, computed - true)."""
    from insgps_ros.nav.attitude import quat_conj, quat_mult, quat_to_rotvec

    dx = np.zeros(ix.N_STATES)
    dx[ix.POS] = pre.pos_e - post.pos_e
    dx[ix.VEL] = pre.vel_e - post.vel_e
    dx[ix.ATT] = quat_to_rotvec(quat_mult(pre.q_e_b, quat_conj(post.q_e_b)))
    dx[ix.GYRO] = g1 - g0
    dx[ix.ACCEL] = a1 - a0
    dx[ix.CLOCK] = c0[0] - c1[0]
    dx[ix.CLOCK_DRIFT] = c0[1] - c1[1]
    return dx


# -- the whole post-mission run ---------------------------------------------------------------------


def process(
    rows: ImuRows,
    options: ProcessOptions,
    gnss: GnssInputs | None = None,
    fixes: Sequence[ReceiverFix] | None = None,
    headings: Sequence[HeadingObservation] = (),
    progress: Callable[[int], None] | None = None,
) -> ProcessResult:
    """Forward filter (and second pass when alignment came late), smoother, outputs on the grid."""
    if gnss is None and not fixes:
        raise NavError("nothing to integrate: no GNSS observations and no receiver fixes")
    stats: Counter[str] = Counter()
    source = GnssSource(gnss, stats) if gnss is not None else None
    mode = (
        "loose" if source is None else ("dgps" if gnss is not None and gnss.master is not None else "single")
    )
    first = ForwardPass(rows, gnss, fixes, headings, options, source, progress)
    first.stats = stats
    first.summarize = True
    p1 = first.run()
    final = p1
    if options.second_pass and not p1.aligned_at_start and p1.aligned_ns is not None:
        span_s = (p1.aligned_ns - p1.start_ns) / NS_PER_S if p1.aligned_ns is not None else 0.0
        h0 = (p1.aligned_heading_rad - p1.heading_change_to_alignment_rad) % (2 * math.pi)
        s0 = math.hypot(p1.aligned_sigma_rad, options.filter.gyro_drift_sigma_radps * span_s)
        stats2: Counter[str] = Counter()
        if source is not None:
            source.rewind()
            source.stats = stats2
        opt2 = replace(options, use_gsf=False)
        second = ForwardPass(rows, gnss, fixes, headings, opt2, source, None)
        second.stats = stats2
        second.summarize = True
        second.splice_target = p1
        final = second.run(start_heading=(h0, s0))
        stats["second pass from the aligned heading carried back"] = 1
    if source is not None:
        source.cache.clear()          # the prepared GNSS epochs were kept for the second pass only
        if gnss is not None and gnss.release_after_passes:
            source.pairs = []
            gnss.remote = ()
            gnss.master = None if gnss.master is None else ()
    if final.splice_at is not None:
        k2, k1 = final.splice_at
        spans = splice(final.record, p1.record, k2, k1)
        stats["second pass joined the first at (s after start)"] = round(
            (int(spans[1][1].gps_ns[0]) - p1.start_ns) / NS_PER_S)
    else:
        spans = [(final.record.trajectory(), final.record.epoch_arrays())]
    forward = output.on_grid(p1.record.trajectory(), p1.record.epoch_arrays())
    smoothed = None
    if options.smooth:
        smoothed = output.on_grid_spans([(traj, epochs, smoother.rts(epochs)) for traj, epochs in spans])
    return ProcessResult(forward, smoothed, p1, final, mode)
