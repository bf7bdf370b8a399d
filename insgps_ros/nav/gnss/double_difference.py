"""Double differences of pseudorange and Doppler between a master and a remote receiver.

Thesis section 4.3 (eqs. 4.6-4.10) and the measurement model of section 5.3.2 (eqs. 5.14, 5.15,
5.18, 5.19). Frames and units: ECEF metres and m/s; covariances m^2 and (m/s)^2; Doppler is used
as a range rate (m/s, rho_dot = -lambda D).

Conventions (the thesis leaves them open, DESIGN.md asks to get them right):

- Differencing: DD^j = (obs_r^j - obs_m^j) - (obs_r^ref - obs_m^ref), j over the non-reference
  satellites, ``ref`` the reference satellite (thesis eq. 4.9 with s1 = j, s2 = ref).
- Covariance: undifferenced errors independent, sigma(el) per receiver and satellite; the single
  differences share nothing, the double differences share the reference satellite's single
  difference, so Cov(DD) = D diag(sigma_SD^2) D^T with C_jj = s_j^2 + s_ref^2 and
  C_jk = s_ref^2 (j != k): *not* diagonal.
- Epochs: a remote epoch is paired with the master epoch nearest in time within a tolerance; the
  time tags may differ by milliseconds. Nothing is interpolated: each receiver's signal paths are
  computed for its own reception (transmission time from its own pseudorange), so the prediction
  is exact for any tag difference the receivers' clocks produce.
- One ephemeris per satellite per pair: both receivers use the data set selected at the remote
  time, so an ephemeris cut-over between the two time tags cannot leave an orbit difference.
- Reference satellite: the highest one (at the remote) with both observables at both receivers;
  kept while it stays observed above ``reference_min_elevation``, replaced when it drops or when
  another is higher by ``reference_switch_margin``. Because the full covariance is used, any
  reference gives the same least-squares estimate and the same filter update, so a switch causes
  no jump; :func:`change_reference` re-expresses DD quantities (and their covariance) exactly for
  states that are tied to a reference (e.g. carrier ambiguities).
- Predictions and Jacobians (eqs. 5.14, 5.15, 5.18, 5.19) are w.r.t. the remote antenna position
  and velocity; the master is fixed at its known position (velocity zero unless given).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss import batch, observables, signals
from insgps_ros.nav.gnss.ephemeris import EphemerisStore, for_signal
from insgps_ros.nav.gnss.propagation import StandardAtmosphere, day_of_year
from insgps_ros.nav.gnss.types import (
    SPEED_OF_LIGHT_MPS,
    FloatArray,
    GlonassEphemeris,
    GnssSystem,
    ObservationEpoch,
    SignalObservation,
    SystemSignal,
    sat_key,
)
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class DdConfig:
    """Double-difference settings (config/gnss.yaml, node ``gnss``)."""

    elevation_mask_rad: float
    pseudorange_sigma_floor_m: float         # a in sigma^2 = a^2 + (b / sin el)^2, per receiver
    pseudorange_sigma_elevation_m: float     # b
    range_rate_sigma_floor_mps: float
    range_rate_sigma_elevation_mps: float
    reference_min_elevation_rad: float
    reference_switch_margin_rad: float
    max_pair_dt_s: float
    apply_troposphere: bool
    atmosphere: StandardAtmosphere
    signal: str = "1C"
    constellations: tuple[SystemSignal, ...] = ()   # empty: GPS with ``signal``
    # C/N0 weighting of each receiver's undifferenced pseudorange (receiver type's profile, the
    # SPP's model: batch.pseudorange_noise_variances); sigma 0: elevation weights alone
    cn0_sigma_remote_m: float = 0.0
    cn0_reference_remote_dbhz: float = 45.0
    cn0_sigma_master_m: float = 0.0
    cn0_reference_master_dbhz: float = 45.0

    def systems(self) -> tuple[SystemSignal, ...]:
        return self.constellations or (SystemSignal(GnssSystem.GPS, self.signal),)


@dataclass(frozen=True, slots=True)
class EpochPair:
    remote: ObservationEpoch
    master: ObservationEpoch

    @property
    def tag_difference_s(self) -> float:
        """Remote tag minus master tag."""
        return (self.remote.gps_ns - self.master.gps_ns) / 1e9


@dataclass
class PairingStats:
    paired: int = 0
    remote_unpaired: int = 0
    master_unused: int = 0


def match_epochs(remote: Iterable[ObservationEpoch], master: Iterable[ObservationEpoch],
                 max_dt_s: float, stats: PairingStats | None = None
                 ) -> Iterator[tuple[ObservationEpoch, ObservationEpoch | None]]:
    """Each remote epoch with the nearest master epoch within ``max_dt_s``, or None.

    Both streams in time order; read lazily (a short window of master epochs is held).
    """
    stats = stats if stats is not None else PairingStats()
    max_dt_ns = round(max_dt_s * 1e9)
    master_it = iter(master)
    window: list[ObservationEpoch] = []
    used: set[int] = set()
    master_done = False

    def drop_first() -> None:
        old = window.pop(0)
        if id(old) not in used:
            stats.master_unused += 1
        used.discard(id(old))

    for rem in remote:
        while not master_done and (not window or window[-1].gps_ns <= rem.gps_ns + max_dt_ns):
            nxt = next(master_it, None)
            if nxt is None:
                master_done = True
            else:
                window.append(nxt)
        while window and window[0].gps_ns < rem.gps_ns - max_dt_ns:
            drop_first()
        best = min(window, key=lambda m: abs(m.gps_ns - rem.gps_ns), default=None)
        if best is None or abs(best.gps_ns - rem.gps_ns) > max_dt_ns:
            stats.remote_unpaired += 1
            yield rem, None
            continue
        used.add(id(best))
        stats.paired += 1
        yield rem, best
    while window:
        drop_first()
    for _ in master_it:
        stats.master_unused += 1


def pair_epochs(remote: Iterable[ObservationEpoch], master: Iterable[ObservationEpoch],
                max_dt_s: float, stats: PairingStats | None = None) -> Iterator[EpochPair]:
    """The paired epochs of :func:`match_epochs` (unpaired remote epochs counted, not yielded)."""
    for rem, mas in match_epochs(remote, master, max_dt_s, stats):
        if mas is not None:
            yield EpochPair(rem, mas)


def system_of(sat: str) -> str:
    """The system letter of a satellite key ('G05' -> 'G')."""
    return sat[0]


@dataclass(frozen=True, slots=True)
class DdSet:
    """One kind of double difference at one epoch, one reference satellite per system.

    Row i is SD(prns[i]) - SD(row_refs[i]); rows are grouped by system in the order of ``refs``
    (system letter -> reference), satellites sorted within a system. ``ref_prn`` is the first
    system's reference (the only one for a single-system set). Keys are satellite ids ("G05").
    """

    kind: str                       # "pseudorange" (m) or "range_rate" (m/s)
    ref_prn: str
    prns: tuple[str, ...]
    values: FloatArray              # observed DDs
    cov: FloatArray                 # full covariance (n x n)
    sd_variances: dict[str, float]  # single-difference variance per satellite incl. refs
    sd_values: dict[str, float]     # single differences (remote - master) incl. refs
    refs: dict[str, str] = field(default_factory=dict)
    row_refs: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.prns)

    @property
    def satellites(self) -> tuple[str, ...]:
        """The references then the rows' satellites: the columns of :meth:`differencing`."""
        return (*self.refs.values(), *self.prns)

    def differencing(self) -> FloatArray:
        """D (rows x satellites): single differences (``satellites`` order) -> these DDs."""
        sats = self.satellites
        col = {p: i for i, p in enumerate(sats)}
        d = np.zeros((len(self.prns), len(sats)))
        for r, (p, ref) in enumerate(zip(self.prns, self.row_refs, strict=True)):
            d[r, col[p]] = 1.0
            d[r, col[ref]] = -1.0
        return d


def differencing_matrix(n_sats: int, ref_index: int) -> FloatArray:
    """D ((n-1) x n): single differences -> double differences against the satellite ref_index."""
    rows = [i for i in range(n_sats) if i != ref_index]
    d = np.zeros((len(rows), n_sats))
    for r, i in enumerate(rows):
        d[r, i] = 1.0
        d[r, ref_index] = -1.0
    return d


def build_dd_set(kind: str, refs: str | dict[str, str], sd_values: dict[str, float],
                 sd_variances: dict[str, float]) -> DdSet:
    """Form DDs and their full covariance D diag(sd var) D^T from single differences.

    ``refs``: one reference per system (letter -> satellite), or a single reference. Satellites
    of a system without a reference, and systems with a reference only, give no row.
    """
    ref_map = {system_of(refs): refs} if isinstance(refs, str) else dict(refs)
    for ref in ref_map.values():
        if ref not in sd_values:
            raise NavError(f"{kind}: reference satellite {ref} has no single difference")
    prns: list[str] = []
    row_refs: list[str] = []
    for letter, ref in ref_map.items():
        mine = sorted(p for p in sd_values if system_of(p) == letter and p != ref)
        prns += mine
        row_refs += [ref] * len(mine)
    out = DdSet(kind, next(iter(ref_map.values())), tuple(prns), np.zeros(len(prns)), np.zeros((0, 0)),
                {}, {}, ref_map, tuple(row_refs))
    sats = out.satellites
    d = out.differencing()
    sd = np.array([sd_values[p] for p in sats])
    var = np.array([sd_variances[p] for p in sats])
    return DdSet(kind, out.ref_prn, out.prns, d @ sd, (d * var) @ d.T, {p: sd_variances[p] for p in sats},
                 {p: sd_values[p] for p in sats}, ref_map, out.row_refs)


def change_reference(dd: DdSet, new_ref: str) -> DdSet:
    """Re-express a DD set with ``new_ref`` as its system's reference (exact, no jump).

    Rows of that system: DD'^j = DD^j - DD^new (j != new), DD'^old = -DD^new; other rows as they
    were; Cov' = T Cov T^T for the same linear map.
    """
    letter = system_of(new_ref)
    old_ref = dd.refs.get(letter)
    if old_ref == new_ref:
        return dd
    if new_ref not in dd.prns or old_ref is None:
        raise NavError(f"{dd.kind}: {new_ref} is not in the DD set (references {dd.refs})")
    refs = {**dd.refs, letter: new_ref}
    shape = build_dd_set(dd.kind, refs, {p: 0.0 for p in dd.sd_values}, {p: 1.0 for p in dd.sd_values})
    k = dd.prns.index(new_ref)
    t = np.zeros((len(shape.prns), len(dd.prns)))
    for r, (p, ref) in enumerate(zip(shape.prns, shape.row_refs, strict=True)):
        if ref != new_ref:                      # another system: the same row
            t[r, dd.prns.index(p)] = 1.0
            continue
        if p != old_ref:
            t[r, dd.prns.index(p)] = 1.0
        t[r, k] -= 1.0
    ref_prn = refs[next(iter(refs))]
    return DdSet(dd.kind, ref_prn, shape.prns, t @ dd.values, t @ dd.cov @ t.T, dict(dd.sd_variances),
                 dict(dd.sd_values), refs, shape.row_refs)


class ReferenceSelector:
    """Keeps one reference satellite per system across epochs (highest; switched only when needed).

    ``current``: system letter -> the reference last chosen.
    """

    def __init__(self, min_elevation_rad: float, switch_margin_rad: float) -> None:
        self.min_elevation_rad = min_elevation_rad
        self.switch_margin_rad = switch_margin_rad
        self.current: dict[str, str] = {}
        self.switches = 0

    def choose(self, elevations_rad: dict[str, float]) -> dict[str, str]:
        """References (letter -> satellite) for the systems with at least two candidates."""
        if not elevations_rad:
            raise NavError("no common satellite to choose a reference from")
        out: dict[str, str] = {}
        for letter in dict.fromkeys(system_of(p) for p in elevations_rad):
            mine = {p: e for p, e in elevations_rad.items() if system_of(p) == letter}
            if len(mine) < 2:
                continue
            highest = max(mine, key=lambda p: mine[p])
            cur = self.current.get(letter)
            keep = (cur is not None and cur in mine and mine[cur] >= self.min_elevation_rad
                    and mine[highest] - mine[cur] <= self.switch_margin_rad)
            if not keep:
                if cur is not None and cur != highest:
                    self.switches += 1
                    log.debug("reference satellite %s -> %s", cur, highest)
                self.current[letter] = highest
            out[letter] = self.current[letter]
        if not out:
            raise NavError(f"no system with two common satellites among {sorted(elevations_rad)}")
        return out


@dataclass(frozen=True)
class ReceiverView:
    """The satellites of one epoch pair as one receiver saw them (rows in ``keys`` order).

    ``transmissions`` are the satellite states at this receiver's transmission instants;
    ``elevation_rad`` / ``azimuth_rad`` are seen from the position the set was formed at (the
    approximate remote position, or the master position).
    """

    transmissions: batch.Transmissions
    elevation_rad: FloatArray
    azimuth_rad: FloatArray

    def take(self, rows: npt.NDArray[np.intp]) -> ReceiverView:
        return ReceiverView(self.transmissions.take(rows), self.elevation_rad[rows], self.azimuth_rad[rows])


@dataclass
class DoubleDifferenceEpoch:
    """DD pseudoranges and range rates of one paired epoch, with what predictions need."""

    gps_ns: int                          # remote time tag
    master_gps_ns: int
    ref_prn: str                         # the first system's reference (``pseudorange.refs``: all)
    pseudorange: DdSet
    range_rate: DdSet | None
    remote: ReceiverView
    master: ReceiverView
    master_pos_e: FloatArray
    master_vel_e: FloatArray
    config: DdConfig
    excluded: dict[str, str] = field(default_factory=dict)   # satellite -> reason
    _index: dict[str, int] = field(default_factory=dict, repr=False)
    _day_of_year: float = field(default=math.nan, repr=False)
    _master_range_m: FloatArray | None = field(default=None, repr=False)
    _master_rate_mps: FloatArray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._index = {k: i for i, k in enumerate(self.remote.transmissions.keys)}
        self._day_of_year = day_of_year(self.gps_ns, DEFAULT_LEAP_SECONDS)

    @property
    def remote_elevation_rad(self) -> dict[str, float]:
        return dict(zip(self.remote.transmissions.keys, self.remote.elevation_rad.tolist(), strict=True))

    @property
    def master_elevation_rad(self) -> dict[str, float]:
        return dict(zip(self.master.transmissions.keys, self.master.elevation_rad.tolist(), strict=True))

    def _rows(self, prns: Sequence[str]) -> npt.NDArray[np.intp]:
        return np.array([self._index[p] for p in prns], dtype=np.intp)

    def _pairs(self, dd: DdSet, prns: Sequence[str] | None,
               ref_prn: str | None) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        """Rows of (satellite, reference) for a prediction: the set's rows, or ``prns`` against
        ``ref_prn`` (default: each satellite's system reference of the set)."""
        if prns is None and ref_prn is None:
            sats, refs = dd.prns, dd.row_refs
        else:
            sats = tuple(dd.prns if prns is None else prns)
            refs = tuple(ref_prn if ref_prn is not None else dd.refs[system_of(p)] for p in sats)
        return self._rows(sats), self._rows(refs)

    def _master_sd_range(self) -> FloatArray:
        """Master part of every single difference, with the satellite clock at master transmission."""
        if self._master_range_m is None:
            st = self.master.transmissions.states
            rng, _ = batch.sagnac_ranges(st.pos_e, self.master_pos_e)
            value = rng - SPEED_OF_LIGHT_MPS * st.clock_bias_s
            if self.config.apply_troposphere:
                value = value + _tropo(self.master.elevation_rad, self.master_pos_e, self.config,
                                       self._day_of_year)[0]
            self._master_range_m = value
        return self._master_range_m

    def _master_sd_rate(self) -> FloatArray:
        if self._master_rate_mps is None:
            st = self.master.transmissions.states
            self._master_rate_mps, _, _ = batch.range_rates(st.pos_e, st.vel_e, self.master_pos_e,
                                                            self.master_vel_e)
        return self._master_rate_mps

    def predict_pseudorange(self, pos_r_e: FloatArray,
                            prns: Sequence[str] | None = None, ref_prn: str | None = None
                            ) -> tuple[FloatArray, FloatArray]:
        """(predicted DD pseudoranges (n,), H (n x 3) = d/d r_r) -- eqs. 4.9, 5.14, 5.18.

        Rows follow ``self.pseudorange`` (each against its system's reference) unless
        ``prns``/``ref_prn`` are given.
        """
        rows, refs = self._pairs(self.pseudorange, prns, ref_prn)
        sd, grad = self._single_differences(np.concatenate([rows, refs]), pos_r_e)
        n = len(rows)
        return sd[:n] - sd[n:], grad[:n] - grad[n:]

    def predict_single_differences(self, pos_r_e: FloatArray,
                                   prns: Sequence[str]) -> tuple[FloatArray, FloatArray]:
        """(predicted single differences remote - master of range, satellite clock and modelled
        troposphere (n,), d/d r_r (n x 3)) of ``prns``: what time-differenced carrier needs (the
        receiver clocks and the ambiguities are left to the caller)."""
        return self._single_differences(self._rows(prns), pos_r_e)

    def _single_differences(self, rows: npt.NDArray[np.intp],
                            pos_r_e: FloatArray) -> tuple[FloatArray, FloatArray]:
        pos = np.asarray(pos_r_e, dtype=np.float64)
        st = self.remote.transmissions.states
        geo = batch.geometric_ranges(st.pos_e[rows], pos)
        value = geo.range_m - SPEED_OF_LIGHT_MPS * st.clock_bias_s[rows]
        grad = geo.grad_e
        if self.config.apply_troposphere:
            tropo, up_e, rate = _tropo(self.remote.elevation_rad[rows], pos, self.config, self._day_of_year)
            value = value + tropo
            grad = grad + rate[:, None] * up_e[None, :]
        return value - self._master_sd_range()[rows], grad

    def predict_range_rate(self, pos_r_e: FloatArray, vel_r_e: FloatArray,
                           prns: Sequence[str] | None = None, ref_prn: str | None = None
                           ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(predicted DD range rates, d/d r_r, d/d v_r) -- eqs. 4.10, 5.15, 5.19."""
        if self.range_rate is None:
            raise NavError(f"epoch {self.gps_ns}: no DD Doppler at this epoch")
        rows, refs = self._pairs(self.range_rate, prns, ref_prn)
        both = np.concatenate([rows, refs])
        st = self.remote.transmissions.states
        rate, d_pos, d_vel = batch.range_rates(st.pos_e[both], st.vel_e[both],
                                               np.asarray(pos_r_e, dtype=np.float64),
                                               np.asarray(vel_r_e, dtype=np.float64))
        sat_clock = SPEED_OF_LIGHT_MPS * (st.clock_drift_sps[both]
                                          - self.master.transmissions.states.clock_drift_sps[both])
        sd = rate - self._master_sd_rate()[both] - sat_clock
        n = len(rows)
        return sd[:n] - sd[n:], d_pos[:n] - d_pos[n:], d_vel[:n] - d_vel[n:]

    def with_pseudorange_variances(self, sd_variances: dict[str, float]) -> DoubleDifferenceEpoch:
        """The same epoch with new single-difference pseudorange variances (same satellites and
        references; e.g. an M-estimator's reweighting): the DD covariance rebuilt from them."""
        pr = self.pseudorange
        new = build_dd_set("pseudorange", pr.refs, pr.sd_values, {p: sd_variances[p] for p in pr.sd_values})
        out = DoubleDifferenceEpoch(self.gps_ns, self.master_gps_ns, new.ref_prn, new, self.range_rate,
                                    self.remote, self.master, self.master_pos_e, self.master_vel_e,
                                    self.config, dict(self.excluded))
        out._master_range_m, out._master_rate_mps = self._master_range_m, self._master_rate_mps
        return out

    def without(self, prn: str, reason: str,
                selector_refs: dict[str, str] | None = None) -> DoubleDifferenceEpoch:
        """The same epoch with one satellite removed (a new reference for its system if it was
        the reference: the selector's choice when given, else the highest)."""
        letter = system_of(prn)
        pr_sd = {p: v for p, v in self.pseudorange.sd_values.items() if p != prn}
        refs = dict(self.pseudorange.refs)
        mine = [p for p in pr_sd if system_of(p) == letter]
        if len(mine) < 2:
            refs.pop(letter, None)
            pr_sd = {p: v for p, v in pr_sd.items() if system_of(p) != letter}
        elif refs.get(letter) == prn:
            preferred = (selector_refs or {}).get(letter)
            refs[letter] = preferred if preferred in mine else max(
                mine, key=lambda p: float(self.remote.elevation_rad[self._index[p]]))
        if not refs or len(pr_sd) - len(refs) < 1:
            raise NavError(f"epoch {self.gps_ns}: removing {prn} leaves no double difference")
        pr = build_dd_set("pseudorange", refs, pr_sd,
                          {p: v for p, v in self.pseudorange.sd_variances.items() if p in pr_sd})
        rr = None
        if self.range_rate is not None:
            rr_sd = {p: v for p, v in self.range_rate.sd_values.items() if p != prn and p in pr_sd}
            rr_refs = {k: r for k, r in refs.items() if r in rr_sd
                       and sum(system_of(p) == k for p in rr_sd) >= 2}
            if rr_refs:
                rr_sd = {p: v for p, v in rr_sd.items() if system_of(p) in rr_refs}
                rr = build_dd_set("range_rate", rr_refs, rr_sd,
                                  {p: v for p, v in self.range_rate.sd_variances.items() if p in rr_sd})
        out = DoubleDifferenceEpoch(self.gps_ns, self.master_gps_ns, pr.ref_prn, pr, rr, self.remote,
                                    self.master, self.master_pos_e, self.master_vel_e, self.config,
                                    {**self.excluded, prn: reason})
        out._master_range_m, out._master_rate_mps = self._master_range_m, self._master_rate_mps
        return out


def _tropo(elevation_rad: FloatArray, pos_e: FloatArray, config: DdConfig,
           day_of_yr: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Modelled slant troposphere at ``pos_e`` (for baselines with a height difference), the up
    direction there and d(tropo)/d(height): the delay falls with height (~3e-4 per metre at the
    zenith); its dependence on the elevation angle (~1e-8 per metre) is left out."""
    lat, lon, h = earth.ecef_to_geodetic(pos_e)
    delay, rate = batch.tropo_delays_with_height_rate(lat, h, elevation_rad, day_of_yr, config.atmosphere)
    return delay, earth.dcm_e_l(lat, lon)[:, 2], rate


class SignalIndex:
    """One epoch's observations by (system, signal) and PRN, in one pass: what
    :meth:`ObservationEpoch.signals` and :meth:`SystemSignal.choose` give, without a pass over
    every observation for each system and preference (a duplicate PRN: the last one, as there)."""

    __slots__ = ("_by_signal", "_ranged")

    def __init__(self, epoch: ObservationEpoch) -> None:
        by_signal: dict[tuple[GnssSystem, str], dict[int, SignalObservation]] = {}
        ranged: set[tuple[GnssSystem, str]] = set()
        isfinite = math.isfinite
        for o in epoch.observations:
            key = (o.system, o.signal)
            mine = by_signal.get(key)
            if mine is None:
                mine = by_signal[key] = {}
            mine[o.prn] = o
            if isfinite(o.pseudorange_m):
                ranged.add(key)
        self._by_signal = by_signal
        self._ranged = ranged

    def signals(self, system: GnssSystem, signal: str) -> dict[int, SignalObservation]:
        """:meth:`ObservationEpoch.signals` (do not modify the dictionary returned)."""
        return self._by_signal.get((system, signal), {})

    def has_pseudorange(self, system: GnssSystem, signal: str) -> bool:
        """Some satellite of ``system`` has a pseudorange on ``signal``."""
        return (system, signal) in self._ranged


def form_double_differences(pair: EpochPair, store: EphemerisStore, master_pos_e: FloatArray,
                            remote_pos_e: FloatArray, config: DdConfig,
                            selector: ReferenceSelector | None = None,
                            master_vel_e: FloatArray | None = None,
                            counts: Counter[str] | None = None) -> DoubleDifferenceEpoch:
    """DD pseudoranges and range rates of one epoch pair: every system of ``config.systems()``
    with its signal, one reference satellite per system (no inter-system bias left to estimate).

    ``remote_pos_e`` is an approximate remote position (SPP, the INS, the last fix): it sets the
    elevations (mask, weights, reference) and the Earth-rotation angles; predictions recompute
    the geometry for whatever position they are given. Satellites without ephemeris, below the
    mask or missing at either receiver are left out and counted in ``counts``; a system with a
    single common satellite gives no double difference ("alone in its system").
    """
    counts = counts if counts is not None else Counter()
    keys: list[str] = []
    ephemerides = []
    rem: dict[str, SignalObservation] = {}
    mas: dict[str, SignalObservation] = {}
    r_index, m_index = SignalIndex(pair.remote), SignalIndex(pair.master)
    isfinite = math.isfinite
    t_remote = pair.remote.gps_ns
    lo, hi = batch.PSEUDORANGE_MIN_M, batch.PSEUDORANGE_MAX_M
    n_missing = 0
    for sysig in config.systems():
        system = sysig.system
        signal = sysig.choose_in(r_index, m_index)          # the same signal at both receivers
        r_sig = r_index.signals(system, signal)
        m_sig = m_index.signals(system, signal)
        for prn in sorted(r_sig.keys() | m_sig.keys()):
            r_obs, m_obs = r_sig.get(prn), m_sig.get(prn)
            if r_obs is None or m_obs is None or not (isfinite(r_obs.pseudorange_m)
                                                      and isfinite(m_obs.pseudorange_m)):
                n_missing += 1
                continue
            eph = store.select(prn, t_remote, system, signal)
            if eph is None:
                counts["no valid ephemeris"] += 1
                continue
            eph = for_signal(eph, signal)
            if isinstance(eph, GlonassEphemeris):
                signals.fill_glonass_frequency(r_obs, eph.frequency_channel)
                signals.fill_glonass_frequency(m_obs, eph.frequency_channel)
            key = sat_key(system, prn)
            if not (lo < r_obs.pseudorange_m < hi and lo < m_obs.pseudorange_m < hi):
                counts["bad pseudorange"] += 1          # batch.pseudorange_plausible (finite: above)
                log.debug("epoch %d: %s: pseudorange out of range", t_remote, key)
                continue
            keys.append(key)
            ephemerides.append(eph)
            rem[key], mas[key] = r_obs, m_obs
    if n_missing:
        counts["not at both receivers"] += n_missing
    remote_pos = np.asarray(remote_pos_e, dtype=np.float64)
    master_pos = np.asarray(master_pos_e, dtype=np.float64)
    # both receivers' transmissions in one batch: rows 0..n-1 remote, n..2n-1 master
    n = len(keys)
    both = batch.transmissions_from_pseudoranges(
        keys + keys, ephemerides + ephemerides,
        np.array([pair.remote.gps_ns] * n + [pair.master.gps_ns] * n, dtype=np.int64),
        [rem[k].pseudorange_m for k in keys] + [mas[k].pseudorange_m for k in keys])
    rx_pos = np.vstack([np.broadcast_to(remote_pos, (n, 3)), np.broadcast_to(master_pos, (n, 3))])
    _, transit = batch.sagnac_ranges(both.states.pos_e, rx_pos)
    sat_rx_e = batch.rotate_earth(both.states.pos_e, transit)
    views = []
    for rows, pos in ((np.arange(n), remote_pos), (np.arange(n, 2 * n), master_pos)):
        el, az = batch.look_angles(batch.Site.at(pos), sat_rx_e[rows])
        views.append(ReceiverView(both.take(rows), el, az))
    above = np.flatnonzero(np.minimum(views[0].elevation_rad, views[1].elevation_rad)
                           >= config.elevation_mask_rad)
    counts["below elevation mask"] += len(keys) - len(above)
    letters = [keys[i][0] for i in above.tolist()]         # system_of
    per_system = Counter(letters)
    paired = np.array([i for i, letter in zip(above.tolist(), letters, strict=True)
                       if per_system[letter] >= 2], dtype=np.intp)
    counts["alone in its system"] += len(above) - len(paired)
    remote_view, master_view = views[0].take(paired), views[1].take(paired)
    keys = [keys[i] for i in paired]
    if len(keys) < 2:
        raise NavError(f"epoch {pair.remote.gps_ns}: {len(keys)} common satellites, "
                       "need 2 of one system for a double difference")

    pr_sd: dict[str, float] = {}
    pr_var: dict[str, float] = {}
    rr_sd: dict[str, float] = {}
    rr_var: dict[str, float] = {}
    # single-difference variances: each receiver's own noise (elevation, and C/N0 with its profile)
    pr_sigma2 = (
        batch.pseudorange_noise_variances(
            remote_view.elevation_rad, np.array([rem[k].cn0_dbhz for k in keys], dtype=np.float64),
            config.pseudorange_sigma_floor_m, config.pseudorange_sigma_elevation_m,
            config.cn0_sigma_remote_m, config.cn0_reference_remote_dbhz)
        + batch.pseudorange_noise_variances(
            master_view.elevation_rad, np.array([mas[k].cn0_dbhz for k in keys], dtype=np.float64),
            config.pseudorange_sigma_floor_m, config.pseudorange_sigma_elevation_m,
            config.cn0_sigma_master_m, config.cn0_reference_master_dbhz))
    rr_sigma2 = (batch.elevation_sigmas(remote_view.elevation_rad, config.range_rate_sigma_floor_mps,
                                        config.range_rate_sigma_elevation_mps) ** 2
                 + batch.elevation_sigmas(master_view.elevation_rad, config.range_rate_sigma_floor_mps,
                                          config.range_rate_sigma_elevation_mps) ** 2)
    for i, key in enumerate(keys):
        r_obs, m_obs = rem[key], mas[key]
        pr_sd[key] = r_obs.pseudorange_m - m_obs.pseudorange_m
        pr_var[key] = float(pr_sigma2[i])
        if math.isfinite(r_obs.doppler_hz) and math.isfinite(m_obs.doppler_hz):
            rr_sd[key] = (observables.doppler_to_range_rate_mps(r_obs.doppler_hz, _frequency(r_obs))
                          - observables.doppler_to_range_rate_mps(m_obs.doppler_hz, _frequency(m_obs)))
            rr_var[key] = float(rr_sigma2[i])
    # Per system, the reference must carry both observables when Doppler exists at all there.
    elevations: dict[str, float] = {}
    remote_el = dict(zip(keys, remote_view.elevation_rad.tolist(), strict=True))
    by_system: dict[str, list[str]] = {}
    for k in keys:
        by_system.setdefault(k[0], []).append(k)           # system_of
    for mine in by_system.values():
        with_rate = [k for k in mine if k in rr_sd]
        candidates = with_rate if len(with_rate) >= 2 else mine
        elevations.update({k: remote_el[k] for k in candidates})
    if selector is not None:
        refs = selector.choose(elevations)
    else:
        refs = {}
        for k, e in elevations.items():
            letter = system_of(k)
            if letter not in refs or e > elevations[refs[letter]]:
                refs[letter] = k
    pr = build_dd_set("pseudorange", refs, pr_sd, pr_var)
    rr_refs = {k: r for k, r in refs.items() if r in rr_sd and sum(system_of(p) == k for p in rr_sd) >= 2}
    rr = (build_dd_set("range_rate", rr_refs, {p: v for p, v in rr_sd.items() if system_of(p) in rr_refs},
                       rr_var) if rr_refs else None)
    vel_m = np.zeros(3) if master_vel_e is None else np.asarray(master_vel_e, float)
    return DoubleDifferenceEpoch(pair.remote.gps_ns, pair.master.gps_ns, pr.ref_prn, pr, rr, remote_view,
                                 master_view, master_pos, vel_m, config)


def _frequency(obs: SignalObservation) -> float:
    freq = signals.observation_frequency_hz(obs)
    if not math.isfinite(freq):
        raise NavError(f"{obs.sat_id} signal {obs.signal!r}: unknown carrier frequency")
    return freq
