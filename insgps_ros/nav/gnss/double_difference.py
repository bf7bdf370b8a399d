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
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import StandardAtmosphere, day_of_year
from insgps_ros.nav.gnss.types import (
    SPEED_OF_LIGHT_MPS,
    FloatArray,
    GnssSystem,
    ObservationEpoch,
    SignalObservation,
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


@dataclass(frozen=True, slots=True)
class DdSet:
    """One kind of double difference at one epoch: rows in ``prns`` order against ``ref_prn``."""

    kind: str                       # "pseudorange" (m) or "range_rate" (m/s)
    ref_prn: int
    prns: tuple[int, ...]
    values: FloatArray              # observed DDs
    cov: FloatArray                 # full covariance (n x n)
    sd_variances: dict[int, float]  # single-difference variance per satellite incl. ref
    sd_values: dict[int, float]     # single differences (remote - master) incl. ref

    def __len__(self) -> int:
        return len(self.prns)


def differencing_matrix(n_sats: int, ref_index: int) -> FloatArray:
    """D ((n-1) x n): single differences -> double differences against the satellite ref_index."""
    rows = [i for i in range(n_sats) if i != ref_index]
    d = np.zeros((len(rows), n_sats))
    for r, i in enumerate(rows):
        d[r, i] = 1.0
        d[r, ref_index] = -1.0
    return d


def build_dd_set(kind: str, ref_prn: int, sd_values: dict[int, float],
                 sd_variances: dict[int, float]) -> DdSet:
    """Form DDs and their full covariance D diag(sd var) D^T from single differences."""
    if ref_prn not in sd_values:
        raise NavError(f"{kind}: reference satellite G{ref_prn:02d} has no single difference")
    prns = [ref_prn, *sorted(p for p in sd_values if p != ref_prn)]
    sd = np.array([sd_values[p] for p in prns])
    var = np.array([sd_variances[p] for p in prns])
    d = differencing_matrix(len(prns), 0)
    return DdSet(kind, ref_prn, tuple(prns[1:]), d @ sd, (d * var) @ d.T,
                 {p: sd_variances[p] for p in prns}, {p: sd_values[p] for p in prns})


def change_reference(dd: DdSet, new_ref: int) -> DdSet:
    """Re-express a DD set against another reference satellite (exact, no jump).

    DD'^j = DD^j - DD^new (j != new), DD'^old = -DD^new; Cov' = T Cov T^T for the same linear map.
    """
    if new_ref == dd.ref_prn:
        return dd
    if new_ref not in dd.prns:
        raise NavError(f"{dd.kind}: G{new_ref:02d} is not in the DD set (reference G{dd.ref_prn:02d})")
    new_prns = tuple(sorted([p for p in dd.prns if p != new_ref] + [dd.ref_prn]))
    k = dd.prns.index(new_ref)
    t = np.zeros((len(new_prns), len(dd.prns)))
    for r, p in enumerate(new_prns):
        if p != dd.ref_prn:
            t[r, dd.prns.index(p)] = 1.0
        t[r, k] -= 1.0
    return DdSet(dd.kind, new_ref, new_prns, t @ dd.values, t @ dd.cov @ t.T, dict(dd.sd_variances),
                 dict(dd.sd_values))


class ReferenceSelector:
    """Keeps the reference satellite across epochs (highest; switched only when needed)."""

    def __init__(self, min_elevation_rad: float, switch_margin_rad: float) -> None:
        self.min_elevation_rad = min_elevation_rad
        self.switch_margin_rad = switch_margin_rad
        self.current: int | None = None
        self.switches = 0

    def choose(self, elevations_rad: dict[int, float]) -> int:
        if not elevations_rad:
            raise NavError("no common satellite to choose a reference from")
        highest = max(elevations_rad, key=lambda p: elevations_rad[p])
        cur = self.current
        keep = (cur is not None and cur in elevations_rad
                and elevations_rad[cur] >= self.min_elevation_rad
                and elevations_rad[highest] - elevations_rad[cur] <= self.switch_margin_rad)
        if not keep:
            if cur is not None and cur != highest:
                self.switches += 1
                log.debug("reference satellite G%s -> G%02d", cur, highest)
            self.current = highest
        assert self.current is not None
        return self.current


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
    ref_prn: int
    pseudorange: DdSet
    range_rate: DdSet | None
    remote: ReceiverView
    master: ReceiverView
    master_pos_e: FloatArray
    master_vel_e: FloatArray
    config: DdConfig
    excluded: dict[int, str] = field(default_factory=dict)   # PRN -> reason
    _index: dict[int, int] = field(default_factory=dict, repr=False)
    _day_of_year: float = field(default=math.nan, repr=False)
    _master_range_m: FloatArray | None = field(default=None, repr=False)
    _master_rate_mps: FloatArray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._index = {k: i for i, k in enumerate(self.remote.transmissions.keys)}
        self._day_of_year = day_of_year(self.gps_ns, DEFAULT_LEAP_SECONDS)

    @property
    def remote_elevation_rad(self) -> dict[int, float]:
        return dict(zip(self.remote.transmissions.keys, self.remote.elevation_rad.tolist(), strict=True))

    @property
    def master_elevation_rad(self) -> dict[int, float]:
        return dict(zip(self.master.transmissions.keys, self.master.elevation_rad.tolist(), strict=True))

    def _rows(self, prns: Sequence[int]) -> npt.NDArray[np.intp]:
        return np.array([self._index[p] for p in prns], dtype=np.intp)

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
                            prns: Sequence[int] | None = None, ref_prn: int | None = None
                            ) -> tuple[FloatArray, FloatArray]:
        """(predicted DD pseudoranges (n,), H (n x 3) = d/d r_r) -- eqs. 4.9, 5.14, 5.18.

        Rows follow ``self.pseudorange.prns`` unless ``prns``/``ref_prn`` are given.
        """
        ref = self.pseudorange.ref_prn if ref_prn is None else ref_prn
        rows = self._rows((ref, *(self.pseudorange.prns if prns is None else prns)))
        pos = np.asarray(pos_r_e, dtype=np.float64)
        st = self.remote.transmissions.states
        geo = batch.geometric_ranges(st.pos_e[rows], pos)
        value = geo.range_m - SPEED_OF_LIGHT_MPS * st.clock_bias_s[rows]
        grad = geo.grad_e
        if self.config.apply_troposphere:
            tropo, up_e, rate = _tropo(self.remote.elevation_rad[rows], pos, self.config, self._day_of_year)
            value = value + tropo
            grad = grad + rate[:, None] * up_e[None, :]
        sd = value - self._master_sd_range()[rows]
        return sd[1:] - sd[0], grad[1:] - grad[0]

    def predict_range_rate(self, pos_r_e: FloatArray, vel_r_e: FloatArray,
                           prns: Sequence[int] | None = None, ref_prn: int | None = None
                           ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(predicted DD range rates, d/d r_r, d/d v_r) -- eqs. 4.10, 5.15, 5.19."""
        if self.range_rate is None:
            raise NavError(f"epoch {self.gps_ns}: no DD Doppler at this epoch")
        ref = self.range_rate.ref_prn if ref_prn is None else ref_prn
        rows = self._rows((ref, *(self.range_rate.prns if prns is None else prns)))
        st = self.remote.transmissions.states
        rate, d_pos, d_vel = batch.range_rates(st.pos_e[rows], st.vel_e[rows],
                                               np.asarray(pos_r_e, dtype=np.float64),
                                               np.asarray(vel_r_e, dtype=np.float64))
        sat_clock = SPEED_OF_LIGHT_MPS * (st.clock_drift_sps[rows]
                                          - self.master.transmissions.states.clock_drift_sps[rows])
        sd = rate - self._master_sd_rate()[rows] - sat_clock
        return sd[1:] - sd[0], d_pos[1:] - d_pos[0], d_vel[1:] - d_vel[0]

    def without(self, prn: int, reason: str, selector_ref: int | None = None) -> DoubleDifferenceEpoch:
        """The same epoch with one satellite removed (a new reference if it was the reference)."""
        pr_sd = {p: v for p, v in self.pseudorange.sd_values.items() if p != prn}
        if len(pr_sd) < 2:
            raise NavError(f"epoch {self.gps_ns}: removing G{prn:02d} leaves no double difference")
        ref = self.ref_prn
        if prn == ref:
            ref = selector_ref if selector_ref in pr_sd else max(
                pr_sd, key=lambda p: float(self.remote.elevation_rad[self._index[p]]))
        pr = build_dd_set("pseudorange", ref, pr_sd,
                          {p: v for p, v in self.pseudorange.sd_variances.items() if p != prn})
        rr = None
        if self.range_rate is not None:
            rr_sd = {p: v for p, v in self.range_rate.sd_values.items() if p != prn}
            if ref in rr_sd and len(rr_sd) >= 2:
                rr = build_dd_set("range_rate", ref, rr_sd,
                                  {p: v for p, v in self.range_rate.sd_variances.items() if p != prn})
        out = DoubleDifferenceEpoch(self.gps_ns, self.master_gps_ns, ref, pr, rr, self.remote, self.master,
                                    self.master_pos_e, self.master_vel_e, self.config,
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


def _usable(obs: SignalObservation | None) -> bool:
    return obs is not None and math.isfinite(obs.pseudorange_m)


def form_double_differences(pair: EpochPair, store: EphemerisStore, master_pos_e: FloatArray,
                            remote_pos_e: FloatArray, config: DdConfig,
                            selector: ReferenceSelector | None = None,
                            master_vel_e: FloatArray | None = None,
                            counts: Counter[str] | None = None) -> DoubleDifferenceEpoch:
    """DD pseudoranges and range rates of one epoch pair (GPS, signal ``config.signal``).

    ``remote_pos_e`` is an approximate remote position (SPP, the INS, the last fix): it sets the
    elevations (mask, weights, reference) and the Earth-rotation angles; predictions recompute
    the geometry for whatever position they are given. Satellites without ephemeris, below the
    mask or missing at either receiver are left out and counted in ``counts``.
    """
    counts = counts if counts is not None else Counter()
    rem = pair.remote.signals(GnssSystem.GPS, config.signal)
    mas = pair.master.signals(GnssSystem.GPS, config.signal)
    keys: list[int] = []
    ephemerides = []
    for prn in sorted(set(rem) | set(mas)):
        r_obs, m_obs = rem.get(prn), mas.get(prn)
        if not (_usable(r_obs) and _usable(m_obs)):
            counts["not at both receivers"] += 1
            continue
        assert r_obs is not None and m_obs is not None
        eph = store.select(prn, pair.remote.gps_ns)
        if eph is None:
            counts["no valid ephemeris"] += 1
            continue
        if not (batch.pseudorange_plausible(r_obs.pseudorange_m)
                and batch.pseudorange_plausible(m_obs.pseudorange_m)):
            counts["bad pseudorange"] += 1
            log.debug("epoch %d: G%02d: pseudorange out of range", pair.remote.gps_ns, prn)
            continue
        keys.append(prn)
        ephemerides.append(eph)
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
    remote_view, master_view = views[0].take(above), views[1].take(above)
    keys = [keys[i] for i in above]
    if len(keys) < 2:
        raise NavError(f"epoch {pair.remote.gps_ns}: {len(keys)} common satellites, "
                       "need 2 for a double difference")

    pr_sd: dict[int, float] = {}
    pr_var: dict[int, float] = {}
    rr_sd: dict[int, float] = {}
    rr_var: dict[int, float] = {}
    pr_sigma2, rr_sigma2 = (
        batch.elevation_sigmas(remote_view.elevation_rad, floor, term) ** 2
        + batch.elevation_sigmas(master_view.elevation_rad, floor, term) ** 2
        for floor, term in ((config.pseudorange_sigma_floor_m, config.pseudorange_sigma_elevation_m),
                            (config.range_rate_sigma_floor_mps, config.range_rate_sigma_elevation_mps)))
    for i, prn in enumerate(keys):
        r_obs, m_obs = rem[prn], mas[prn]
        pr_sd[prn] = r_obs.pseudorange_m - m_obs.pseudorange_m
        pr_var[prn] = float(pr_sigma2[i])
        if math.isfinite(r_obs.doppler_hz) and math.isfinite(m_obs.doppler_hz):
            f_r = _frequency(r_obs)
            f_m = _frequency(m_obs)
            rr_sd[prn] = (observables.doppler_to_range_rate_mps(r_obs.doppler_hz, f_r)
                          - observables.doppler_to_range_rate_mps(m_obs.doppler_hz, f_m))
            rr_var[prn] = float(rr_sigma2[i])
    # The reference must carry both observables when Doppler exists at all.
    candidates = set(rr_sd) if len(rr_sd) >= 2 else set(pr_sd)
    elevations = {p: float(remote_view.elevation_rad[i]) for i, p in enumerate(keys) if p in candidates}
    if selector is not None:
        ref = selector.choose(elevations)
    else:
        ref = max(elevations, key=lambda p: elevations[p])
    pr = build_dd_set("pseudorange", ref, pr_sd, pr_var)
    rr = build_dd_set("range_rate", ref, rr_sd, rr_var) if len(rr_sd) >= 2 and ref in rr_sd else None
    vel_m = np.zeros(3) if master_vel_e is None else np.asarray(master_vel_e, float)
    return DoubleDifferenceEpoch(pair.remote.gps_ns, pair.master.gps_ns, ref, pr, rr, remote_view,
                                 master_view, master_pos, vel_m, config)


def _frequency(obs: SignalObservation) -> float:
    freq = signals.observation_frequency_hz(obs)
    if not math.isfinite(freq):
        raise NavError(f"{obs.sat_id} signal {obs.signal!r}: unknown carrier frequency")
    return freq
