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

from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.gnss import observables
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import (
    SignalPath,
    StandardAtmosphere,
    day_of_year,
    elevation_sigma,
    path_from_pseudorange,
    tropo_delay_m,
)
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


@dataclass
class DoubleDifferenceEpoch:
    """DD pseudoranges and range rates of one paired epoch, with what predictions need."""

    gps_ns: int                          # remote time tag
    master_gps_ns: int
    ref_prn: int
    pseudorange: DdSet
    range_rate: DdSet | None
    remote_paths: dict[int, SignalPath]
    master_paths: dict[int, SignalPath]
    master_pos_e: FloatArray
    master_vel_e: FloatArray
    config: DdConfig
    excluded: dict[int, str] = field(default_factory=dict)   # PRN -> reason

    def _master_sd_range(self, prn: int) -> float:
        """Master part of the single difference, with the satellite clock at master transmission."""
        path = self.master_paths[prn]
        value = path.range_m - SPEED_OF_LIGHT_MPS * path.sat.clock_bias_s
        if self.config.apply_troposphere:
            value += _tropo(path, self.master_pos_e, self.config, self.gps_ns)
        return value

    def predict_pseudorange(self, pos_r_e: FloatArray,
                            prns: Sequence[int] | None = None, ref_prn: int | None = None
                            ) -> tuple[FloatArray, FloatArray]:
        """(predicted DD pseudoranges (n,), H (n x 3) = d/d r_r) -- eqs. 4.9, 5.14, 5.18.

        Rows follow ``self.pseudorange.prns`` unless ``prns``/``ref_prn`` are given.
        """
        ref = self.pseudorange.ref_prn if ref_prn is None else ref_prn
        rows = self.pseudorange.prns if prns is None else tuple(prns)

        def single(prn: int) -> tuple[float, FloatArray]:
            path = self.remote_paths[prn]
            rng, grad = observables.geometric_range(path, pos_r_e)
            value = rng - SPEED_OF_LIGHT_MPS * path.sat.clock_bias_s
            if self.config.apply_troposphere:
                value += _tropo(path, pos_r_e, self.config, self.gps_ns)
                grad = grad + _tropo_height_gradient(path, pos_r_e, self.config, self.gps_ns)
            return value - self._master_sd_range(prn), grad

        ref_v, ref_g = single(ref)
        pred = np.empty(len(rows))
        jac = np.empty((len(rows), 3))
        for i, prn in enumerate(rows):
            v, g = single(prn)
            pred[i] = v - ref_v
            jac[i] = g - ref_g
        return pred, jac

    def predict_range_rate(self, pos_r_e: FloatArray, vel_r_e: FloatArray,
                           prns: Sequence[int] | None = None, ref_prn: int | None = None
                           ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(predicted DD range rates, d/d r_r, d/d v_r) -- eqs. 4.10, 5.15, 5.19."""
        if self.range_rate is None:
            raise NavError(f"epoch {self.gps_ns}: no DD Doppler at this epoch")
        ref = self.range_rate.ref_prn if ref_prn is None else ref_prn
        rows = self.range_rate.prns if prns is None else tuple(prns)

        def single(prn: int) -> tuple[float, FloatArray, FloatArray]:
            rp, mp = self.remote_paths[prn], self.master_paths[prn]
            r_rate, d_pos, d_vel = observables.range_rate(rp, pos_r_e, vel_r_e)
            m_rate, _, _ = observables.range_rate(mp, self.master_pos_e, self.master_vel_e)
            sat_clock = SPEED_OF_LIGHT_MPS * (rp.sat.clock_drift_sps - mp.sat.clock_drift_sps)
            return r_rate - m_rate - sat_clock, d_pos, d_vel

        ref_v, ref_p, ref_w = single(ref)
        pred = np.empty(len(rows))
        h_pos = np.empty((len(rows), 3))
        h_vel = np.empty((len(rows), 3))
        for i, prn in enumerate(rows):
            v, p, w = single(prn)
            pred[i] = v - ref_v
            h_pos[i] = p - ref_p
            h_vel[i] = w - ref_w
        return pred, h_pos, h_vel

    def without(self, prn: int, reason: str, selector_ref: int | None = None) -> DoubleDifferenceEpoch:
        """The same epoch with one satellite removed (a new reference if it was the reference)."""
        pr_sd = {p: v for p, v in self.pseudorange.sd_values.items() if p != prn}
        if len(pr_sd) < 2:
            raise NavError(f"epoch {self.gps_ns}: removing G{prn:02d} leaves no double difference")
        ref = self.ref_prn
        if prn == ref:
            ref = selector_ref if selector_ref in pr_sd else max(
                pr_sd, key=lambda p: self.remote_paths[p].elevation_rad)
        pr = build_dd_set("pseudorange", ref, pr_sd,
                          {p: v for p, v in self.pseudorange.sd_variances.items() if p != prn})
        rr = None
        if self.range_rate is not None:
            rr_sd = {p: v for p, v in self.range_rate.sd_values.items() if p != prn}
            if ref in rr_sd and len(rr_sd) >= 2:
                rr = build_dd_set("range_rate", ref, rr_sd,
                                  {p: v for p, v in self.range_rate.sd_variances.items() if p != prn})
        return DoubleDifferenceEpoch(self.gps_ns, self.master_gps_ns, ref, pr, rr, self.remote_paths,
                                     self.master_paths, self.master_pos_e, self.master_vel_e, self.config,
                                     {**self.excluded, prn: reason})


def _tropo(path: SignalPath, pos_e: FloatArray, config: DdConfig, gps_ns: int) -> float:
    """Modelled slant troposphere at ``pos_e`` (for baselines with a height difference)."""
    lat, _, h = earth.ecef_to_geodetic(pos_e)
    return tropo_delay_m(lat, h, path.elevation_rad, day_of_year(gps_ns, DEFAULT_LEAP_SECONDS),
                         config.atmosphere)


def _tropo_height_gradient(path: SignalPath, pos_e: FloatArray, config: DdConfig, gps_ns: int) -> FloatArray:
    """d(tropo)/d(pos_e): the delay falls with height (~3e-4 per metre at the zenith); its
    dependence on the elevation angle (~1e-8 per metre) is left out."""
    lat, lon, _ = earth.ecef_to_geodetic(pos_e)
    up_e = earth.dcm_e_l(lat, lon)[:, 2]
    step_m = 1.0
    rate = (_tropo(path, pos_e + step_m * up_e, config, gps_ns)
            - _tropo(path, pos_e - step_m * up_e, config, gps_ns)) / (2.0 * step_m)
    return np.asarray(rate * up_e, dtype=np.float64)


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
    remote_paths: dict[int, SignalPath] = {}
    master_paths: dict[int, SignalPath] = {}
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
        try:
            rp = path_from_pseudorange(eph, pair.remote.gps_ns, r_obs.pseudorange_m, remote_pos_e)
            mp = path_from_pseudorange(eph, pair.master.gps_ns, m_obs.pseudorange_m, master_pos_e)
        except NavError as err:
            counts["bad pseudorange"] += 1
            log.debug("epoch %d: %s", pair.remote.gps_ns, err)
            continue
        if min(rp.elevation_rad, mp.elevation_rad) < config.elevation_mask_rad:
            counts["below elevation mask"] += 1
            continue
        remote_paths[prn] = rp
        master_paths[prn] = mp
    if len(remote_paths) < 2:
        raise NavError(f"epoch {pair.remote.gps_ns}: {len(remote_paths)} common satellites, "
                       "need 2 for a double difference")

    pr_sd: dict[int, float] = {}
    pr_var: dict[int, float] = {}
    rr_sd: dict[int, float] = {}
    rr_var: dict[int, float] = {}
    for prn, rp in remote_paths.items():
        mp = master_paths[prn]
        r_obs, m_obs = rem[prn], mas[prn]
        pr_sd[prn] = r_obs.pseudorange_m - m_obs.pseudorange_m
        pr_var[prn] = sum(elevation_sigma(p.elevation_rad, config.pseudorange_sigma_floor_m,
                                          config.pseudorange_sigma_elevation_m) ** 2 for p in (rp, mp))
        if math.isfinite(r_obs.doppler_hz) and math.isfinite(m_obs.doppler_hz):
            f_r = _frequency(r_obs)
            f_m = _frequency(m_obs)
            rr_sd[prn] = (observables.doppler_to_range_rate_mps(r_obs.doppler_hz, f_r)
                          - observables.doppler_to_range_rate_mps(m_obs.doppler_hz, f_m))
            rr_var[prn] = sum(elevation_sigma(p.elevation_rad, config.range_rate_sigma_floor_mps,
                                              config.range_rate_sigma_elevation_mps) ** 2
                              for p in (rp, mp))
    # The reference must carry both observables when Doppler exists at all.
    candidates = set(rr_sd) if len(rr_sd) >= 2 else set(pr_sd)
    elevations = {p: remote_paths[p].elevation_rad for p in candidates}
    if selector is not None:
        ref = selector.choose(elevations)
    else:
        ref = max(elevations, key=lambda p: elevations[p])
    pr = build_dd_set("pseudorange", ref, pr_sd, pr_var)
    rr = build_dd_set("range_rate", ref, rr_sd, rr_var) if len(rr_sd) >= 2 and ref in rr_sd else None
    vel_m = np.zeros(3) if master_vel_e is None else np.asarray(master_vel_e, float)
    return DoubleDifferenceEpoch(pair.remote.gps_ns, pair.master.gps_ns, ref, pr, rr, remote_paths,
                                 master_paths, np.asarray(master_pos_e, float), vel_m, config)


def _frequency(obs: SignalObservation) -> float:
    from insgps_ros.nav.gnss.types import GPS_L1_HZ, GPS_L2_HZ, GPS_L5_HZ

    if math.isfinite(obs.frequency_hz) and obs.frequency_hz > 0:
        return obs.frequency_hz
    band = obs.signal[:1]
    freq = {"1": GPS_L1_HZ, "2": GPS_L2_HZ, "5": GPS_L5_HZ}.get(band)
    if freq is None:
        raise NavError(f"{obs.sat_id} signal {obs.signal!r}: unknown carrier frequency")
    return freq
