"""GNSS-only solutions from the files a user brings (what ``insgps gnss`` runs).

:func:`solve_gnss` reads the remote (and master) observations and the broadcast navigation, runs
:mod:`insgps_ros.nav.gnss.pipeline` and returns the rows in the trajectory layout
(:func:`gnss_rows`: antenna position, velocity from the Doppler, no attitude, ``solution`` =
``dgps`` / ``spp``, ``num_sats``, east/north/up sigmas of position and velocity).

The master position is the one given, else the master file's header (RINEX APPROX POSITION XYZ,
or the station position a log reports): a header position is only as good as whoever wrote it,
and the DGPS result inherits its error. A given position further than
:data:`MASTER_HEADER_WARN_M` from the header's is reported in :attr:`GnssResult.warnings`.
"""

from __future__ import annotations

import datetime as dt
import logging
import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from insgps_ros.io import gnss_files
from insgps_ros.io.errors import DataError
from insgps_ros.io.rinex import read_nav_file
from insgps_ros.io.trajectory.rows import TrajectoryRows
from insgps_ros.nav import earth
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.pipeline import EpochSolution, PipelineStats, dgps_solutions, spp_solutions
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.smoothing import HatchSmoother
from insgps_ros.nav.gnss.solutions import cov_enu
from insgps_ros.nav.gnss.types import Ephemeris, FloatArray, GnssSystem, ObservationEpoch, ReceiverRole
from insgps_ros.nav.gpstime import NS_PER_S, to_unix_ns
from insgps_ros.params.gnss import GnssSettings

log = logging.getLogger(__name__)

Mode = Literal["spp", "dgps"]
# A master position this far from the master file's own header position is probably a mistake
# (another station, a typo, a wrong datum): say so. Header positions of real stations are good to
# metres, often better; 100 m leaves room for a rough header.
MASTER_HEADER_WARN_M = 100.0


@dataclass(frozen=True)
class Broadcast:
    """Ephemerides (GPS, Galileo, BeiDou) and Klobuchar coefficients of navigation files or logs."""

    ephemerides: list[Ephemeris]
    iono: KlobucharCoefficients
    iono_source: str


def load_broadcast(paths: Path | Sequence[Path], default_iono: KlobucharCoefficients) -> Broadcast:
    """Ephemerides of RINEX navigation files or receiver logs (one per system or mixed); the
    Klobuchar set of the first file that has one, else the default."""
    ephemerides: list[Ephemeris] = []
    iono: KlobucharCoefficients | None = None
    source = "config (no navigation file or log has broadcast coefficients)"
    for path in [paths] if isinstance(paths, Path) else list(paths):
        if gnss_files.sniff_format(path) == "rinex_nav":
            nav = read_nav_file(path)
            ephemerides += nav.all_ephemerides + nav.galileo_fnav   # F/NAV: where I/NAV is absent
            if iono is None and nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None:
                iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
                source = str(path)
            elif iono is None:
                source = "config (the file has none)"
        else:
            from_log, log_iono = gnss_files.load_log_broadcast(path)
            ephemerides += from_log
            if iono is None and log_iono is not None:
                iono, source = log_iono, f"{path} (GPS LNAV subframe 4 page 18)"
    return Broadcast(ephemerides, default_iono if iono is None else iono, source)


@dataclass
class GnssResult:
    mode: Mode
    rows: TrajectoryRows
    stats: PipelineStats
    master_pos_e: FloatArray | None
    master_source: str
    iono_source: str
    comments: list[str]
    warnings: list[str] = field(default_factory=list)


def gnss_rows(solutions: Iterable[EpochSolution]) -> TrajectoryRows:
    """Trajectory rows of epoch solutions: geodetic position, ENU velocity, ENU sigmas."""
    sols = list(solutions)
    n = len(sols)
    pos = np.array([s.pos_e for s in sols], dtype=np.float64).reshape(n, 3)
    lat, lon, h = earth.ecef_to_geodetic_array(pos)
    vel = np.full((n, 3), math.nan)
    sd_pos = np.full((n, 3), math.nan)
    sd_vel = np.full((n, 3), math.nan)
    for i, s in enumerate(sols):
        r_l_e = earth.dcm_e_l(float(lat[i]), float(lon[i])).T
        sd_pos[i] = np.sqrt(np.diag(cov_enu(s.pos_cov_e, s.pos_e)))
        if s.vel_e is not None:
            vel[i] = r_l_e @ s.vel_e
        if s.vel_cov_e is not None:
            sd_vel[i] = np.sqrt(np.diag(cov_enu(s.vel_cov_e, s.pos_e)))
    return TrajectoryRows.build([s.gps_ns for s in sols], lat, lon, h, vel_enu=vel,
                                solution=[s.mode for s in sols], num_sats=[s.n_satellites for s in sols],
                                sd_enu_m=sd_pos, sd_vel_enu=sd_vel)


def master_position(master: Path, given_e: Sequence[float] | None) -> tuple[FloatArray, str, list[str]]:
    """The master position to use, where it came from, and warnings about it."""
    header = gnss_files.load_station_position(master)
    header_ok = header is not None and float(np.linalg.norm(header)) > 6.0e6
    if given_e is None:
        if not header_ok:
            raise DataError(f"{master}: no station position in the header; give the master position")
        assert header is not None
        return np.asarray(header, dtype=np.float64), f"header of {master}", []
    pos = np.asarray(given_e, dtype=np.float64)
    warnings = []
    if header_ok:
        assert header is not None
        off = float(np.linalg.norm(pos - np.asarray(header, dtype=np.float64)))
        if off > MASTER_HEADER_WARN_M:
            warnings.append(f"the master position given is {off:.0f} m from the position in the header of "
                            f"{master}; check that both name the same station (the DGPS result inherits "
                            "any error of the master position)")
    return pos, "given", warnings


def solve_gnss(settings: GnssSettings, remote: Path, nav: Path | Sequence[Path], master: Path | None = None,
               master_pos_e: Sequence[float] | None = None, mode: Mode | None = None,
               select: Callable[[Iterable[ObservationEpoch]], Iterable[ObservationEpoch]] | None = None
               ) -> GnssResult:
    """SPP (no master) or DGPS with DD-Doppler velocity over whole files; rows for every epoch solved.

    ``select``: which remote epochs to solve (a time window), default all."""
    mode = mode or ("dgps" if master is not None else "spp")
    if mode == "dgps" and master is None:
        raise DataError("DGPS needs master (base) observations")
    if master_pos_e is not None and master is None:
        raise DataError("a master position was given without master observations")
    settings = settings.for_receiver(receiver_type(remote), None if master is None else receiver_type(master))
    navs = [nav] if isinstance(nav, Path) else list(nav)
    nav_names = ", ".join(map(str, navs))
    broadcast = load_broadcast(navs, settings.solver.klobuchar_default)
    store = EphemerisStore(settings.ephemeris, broadcast.ephemerides)
    systems = tuple(s.system for s in settings.solver.systems())     # what the solvers use
    if not any(system in systems for system, _ in store.satellites):
        raise DataError(f"{nav_names}: no usable {'/'.join(s.name for s in systems)} ephemeris")
    wanted = used_signals(settings)
    remote_epochs: Iterable[ObservationEpoch] = gnss_files.load_observation_epochs(
        remote, ReceiverRole.REMOTE, "remote", systems, wanted)
    if select is not None:
        remote_epochs = select(remote_epochs)
    if settings.hatch is not None:
        remote_epochs = HatchSmoother(settings.hatch).stream(remote_epochs)
    seen: list[int] = []

    def observed(epochs: Iterable[ObservationEpoch]) -> Iterator[ObservationEpoch]:
        for epoch in epochs:
            if not seen:
                seen.append(epoch.gps_ns)
            seen[1:] = [epoch.gps_ns]
            yield epoch

    remote_epochs = observed(remote_epochs)
    stats = PipelineStats()
    comments = [f"insgps gnss --mode {mode}: remote {remote}, nav {nav_names}"]
    master_pos: FloatArray | None = None
    source = ""
    warnings: list[str] = []
    if mode == "dgps":
        assert master is not None
        master_pos, source, warnings = master_position(master, master_pos_e)
        comments.append(f"master {master} at ECEF {master_pos.round(4).tolist()} m ({source})")
        master_epochs = gnss_files.load_observation_epochs(master, ReceiverRole.MASTER, "master", systems,
                                                           wanted)
        if settings.hatch is not None:
            master_epochs = HatchSmoother(settings.hatch).stream(master_epochs)
        solutions = dgps_solutions(remote_epochs, master_epochs, master_pos, store, settings.solver,
                                   settings.dd, broadcast.iono, stats, settings.tdcp)
    else:
        solutions = spp_solutions(remote_epochs, store, settings.solver, broadcast.iono, stats, settings.tdcp)
    rows = gnss_rows(solutions)
    comments.append(f"remote receiver type {settings.profile} (C/N0 weighting), robust estimator "
                    f"{settings.solver.robust}, carrier smoothing "
                    + (f"{settings.hatch.window_s:g} s" if settings.hatch is not None else "off")
                    + ", velocity " + ("TDCP where continuous, else Doppler" if settings.tdcp else "Doppler"))
    if len(rows) == 0:
        if not seen:
            raise DataError(f"{remote}: no GPS observation epoch" + (" in the time window" if select else ""))
        toes = [e.toe_gps_ns for e in broadcast.ephemerides]
        valid = (min(toes) - FIT_HALF_NS, max(toes) + FIT_HALF_NS)
        if seen[-1] < valid[0] or seen[0] > valid[1]:
            raise DataError(f"{nav_names}: its ephemerides are valid {_span(*valid)}, the observations of "
                            f"{remote} are {_span(seen[0], seen[-1])}: a navigation file of another date?")
        raise DataError(f"{remote}: no epoch could be solved ({stats.epochs} epochs read; "
                        f"{summary_skipped(stats)})")
    return GnssResult(mode, rows, stats, master_pos, source, broadcast.iono_source, comments, warnings)


def used_signals(settings: GnssSettings) -> dict[GnssSystem, frozenset[str]]:
    """The signals the solvers can use, per system: SPP's and the double differences' preference
    lists (config ``signal_*``, ``dd_signal_*``). A RINEX reader asked for these decodes their
    code, carrier, Doppler and C/N0 and only the carrier phase of the other signals (TDCP takes
    each satellite's first carrier, whatever its signal): about half the fields of a multi-band
    file. Carrier smoothing and the carrier segments work per signal: those of the signals used
    do not change."""
    out: dict[GnssSystem, set[str]] = {}
    for sysig in (*settings.solver.systems(), *settings.dd.systems()):
        out.setdefault(sysig.system, set()).update(sysig.preferences)
    return {system: frozenset(sigs) for system, sigs in out.items()}


def receiver_type(path: Path) -> str:
    """The C/N0 weighting profile of an observation file's receiver (params.gnss.RECEIVER_TYPES):
    ublox for UBX logs and RINEX headers whose receiver type names u-blox, septentrio for
    headers naming Septentrio, generic for anything else."""
    fmt = gnss_files.sniff_format(path)
    if fmt == "ubx":
        return "ublox"
    if fmt == "rinex_obs":
        from insgps_ros.io.rinex import read_obs_header

        name = read_obs_header(path).receiver_type.upper().replace("-", "").replace(" ", "")
        if "UBLOX" in name or name.startswith("UBX") or " UBX" in f" {name}":
            return "ublox"
        if "SEPT" in name:
            return "septentrio"
    return "generic"


FIT_HALF_NS = 2 * 3600 * NS_PER_S       # half the standard 4 h fit interval


def _span(first_ns: int, last_ns: int) -> str:
    def utc(t: int) -> str:
        return dt.datetime.fromtimestamp(to_unix_ns(t) / NS_PER_S, tz=dt.UTC).strftime("%Y-%m-%d %H:%M")
    return f"{utc(first_ns)} .. {utc(last_ns)} UTC"


def summary_skipped(stats: PipelineStats) -> str:
    return ", ".join(f"{k}: {v}" for k, v in sorted(stats.skipped.items())) or "nothing skipped"
