"""Verification on the real static pair (../shared/data/static_pair): GPS L1 C/A only.

DGPS (DD pseudorange, master at base_position.txt) and DD-Doppler velocity of the rover over the
5 minutes, SPP of each receiver: mean and RMS of the east/north/up errors against the reference
coordinates (truth velocity is zero), the formal sigmas and the a-posteriori variance factors
(is the error consistent with the residuals?). Run: ``make bench BENCH=static_pair`` or
``.venv/bin/python benchmarks/run.py static_pair``; config/gnss.yaml as shipped.

Speed: reading (GPS only) and solving (``*_seconds``) and the whole ``insgps gnss``
command as a user runs it (``command_*``: wall and CPU seconds of the process, best of
``COMMAND_RUNS``: the machine's two cores are shared, so the best run is the one least disturbed).
"""

from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from insgps_ros.flows.gnss import receiver_type
from insgps_ros.io.rinex import read_nav_file, read_obs, read_obs_header
from insgps_ros.nav import earth
from insgps_ros.nav.gnss.ephemeris import EphemerisStore, for_signal
from insgps_ros.nav.gnss.pipeline import PipelineStats, dgps_solutions, spp_solutions
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients, path_from_pseudorange
from insgps_ros.nav.gnss.signals import carrier_frequency_hz
from insgps_ros.nav.gnss.smoothing import HatchSmoother
from insgps_ros.nav.gnss.solutions import cov_enu
from insgps_ros.nav.gnss.types import SPEED_OF_LIGHT_MPS, GnssSystem
from insgps_ros.params.gnss import load_gnss_settings

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "static_pair"
COMMAND_RUNS = 3
BASE_ECEF = "-3817681.1213,3562839.4311,3650159.1593"    # base_position.txt in ECEF (m)


def command_seconds(args: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of ``insgps <args>`` in its own process, best of COMMAND_RUNS."""
    insgps = Path(sys.executable).parent / "insgps"
    best = (math.inf, math.inf)
    for _ in range(COMMAND_RUNS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([str(insgps), *args], check=True, capture_output=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        best = min(best, (wall, cpu))
    return round(best[0], 2), round(best[1], 2)


def _reference(name: str) -> np.ndarray:
    lat, lon, h = (float(v) for v in (DATA / name).read_text().split())
    return earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)


def _stats(errors_l: np.ndarray, prefix: str, unit: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for i, axis in enumerate("enu"):
        out[f"{prefix}_mean_{axis}_{unit}"] = round(float(errors_l[:, i].mean()), 4)
        out[f"{prefix}_rms_{axis}_{unit}"] = round(float(np.sqrt(np.mean(errors_l[:, i] ** 2))), 4)
    out[f"{prefix}_rms_3d_{unit}"] = round(float(np.sqrt(np.mean(np.sum(errors_l**2, axis=1)))), 4)
    return out


def _coverage(errors_l: np.ndarray, sigmas_l: np.ndarray, prefix: str) -> dict[str, Any]:
    """Mean formal sigma and the share of errors within 2 sigma, per E/N/U axis (honest sigmas:
    about 0.95)."""
    out: dict[str, Any] = {}
    for i, axis in enumerate("enu"):
        out[f"{prefix}_formal_sigma_{axis}_m"] = round(float(sigmas_l[:, i].mean()), 4)
        inside = np.abs(errors_l[:, i]) <= 2 * sigmas_l[:, i]
        out[f"{prefix}_within_2sigma_{axis}"] = round(float(np.mean(inside)), 3)
    return out


def _smoothed(epochs: Any, settings: Any) -> Any:
    """The epochs carrier-smoothed as ``insgps gnss`` does (config ``carrier_smoothing``)."""
    return epochs if settings.hatch is None else HatchSmoother(settings.hatch).stream(epochs)


def _solution_figures(settings: Any, store: EphemerisStore, iono: KlobucharCoefficients, base: np.ndarray,
                      rover: np.ndarray, tag: str) -> dict[str, Any]:
    """SPP of both receivers, DGPS and DD-Doppler velocity with ``settings``; keys start with ``tag``."""
    systems = tuple(s.system for s in settings.solver.systems())
    lat, lon, _ = earth.ecef_to_geodetic(rover)
    r_l_e = earth.dcm_e_l(lat, lon).T
    figures: dict[str, Any] = {"systems": "+".join(s.name for s in systems)}
    for name, truth in (("base", base), ("rover", rover)):
        t0 = time.perf_counter()
        stats = PipelineStats()
        sols = list(spp_solutions(_smoothed(read_obs(DATA / f"{name}.obs", systems=systems), settings),
                                  store, settings.solver, iono, stats))
        rot = earth.dcm_e_l(*earth.ecef_to_geodetic(truth)[:2]).T
        pos = np.array([rot @ (s.pos_e - truth) for s in sols])
        vel = np.array([rot @ s.vel_e for s in sols if s.vel_e is not None])
        figures[f"spp_{name}_epochs"] = len(sols)
        figures.update(_stats(pos, f"spp_{name}", "m"))
        sigmas = np.array([np.sqrt(np.diag(cov_enu(s.pos_cov_e, s.pos_e))) for s in sols])
        figures.update(_coverage(pos, sigmas, f"spp_{name}"))
        figures.update(_stats(vel, f"spp_{name}_vel", "mps"))
        factors = [s.spp.test_statistic / s.spp.dof for s in sols if s.spp is not None and s.spp.dof > 0]
        figures[f"spp_{name}_variance_factor"] = round(float(np.mean(factors)), 3)
        figures[f"spp_{name}_fde_exclusions"] = sum(len(s.spp.fde.excluded) for s in sols if s.spp)
        figures[f"spp_{name}_seconds"] = round(time.perf_counter() - t0, 2)

    t0 = time.perf_counter()
    stats = PipelineStats()
    sols = list(dgps_solutions(_smoothed(read_obs(DATA / "rover.obs", systems=systems), settings),
                               _smoothed(read_obs(DATA / "base.obs", systems=systems), settings), base, store,
                               settings.solver, settings.dd, iono, stats, settings.tdcp))
    dgps = [s for s in sols if s.dgps is not None]
    pos = np.array([r_l_e @ (s.pos_e - rover) for s in dgps])
    sig = np.array([np.sqrt(np.diag(cov_enu(s.pos_cov_e, s.pos_e))) for s in dgps])
    figures["dgps_epochs"] = len(dgps)
    figures["dgps_fallback_spp"] = stats.fallback_spp
    figures.update(_stats(pos, "dgps", "m"))
    figures.update(_coverage(pos, sig, "dgps"))
    resid = np.concatenate([list(s.dgps.residuals_m.values()) for s in dgps if s.dgps is not None])
    figures["dgps_dd_residual_rms_m"] = round(float(np.sqrt(np.mean(resid**2))), 4)
    figures["dgps_variance_factor"] = round(float(np.mean(
        [s.dgps.test_statistic / s.dgps.dof for s in dgps if s.dgps is not None and s.dgps.dof > 0])), 3)
    figures["dgps_fde_exclusions"] = sum(len(s.dgps.fde.excluded) for s in dgps if s.dgps is not None)
    figures["dgps_mean_satellites"] = round(float(np.mean([s.n_satellites for s in dgps])), 2)
    figures["dgps_mean_hdop"] = round(float(np.mean([s.dgps.dops.hdop for s in dgps if s.dgps])), 3)
    figures["dgps_mean_vdop"] = round(float(np.mean([s.dgps.dops.vdop for s in dgps if s.dgps])), 3)
    figures["reference_switches"] = stats.reference_switches

    vel_sols = [s for s in dgps if s.dd_velocity is not None]
    vel = np.array([r_l_e @ s.vel_e for s in vel_sols if s.vel_e is not None])
    vsig = np.array([np.sqrt(np.diag(cov_enu(s.vel_cov_e, s.pos_e))) for s in vel_sols
                     if s.vel_cov_e is not None])
    figures["ddvel_epochs"] = len(vel)
    figures.update(_stats(vel, "ddvel", "mps"))
    for i, axis in enumerate("enu"):
        figures[f"ddvel_formal_sigma_{axis}_mps"] = round(float(vsig[:, i].mean()), 4)
    vres = np.concatenate([list(s.dd_velocity.residuals_mps.values()) for s in vel_sols
                           if s.dd_velocity is not None])
    figures["ddvel_dd_residual_rms_mps"] = round(float(np.sqrt(np.mean(vres**2))), 4)
    figures["ddvel_variance_factor"] = round(float(np.mean(
        [s.dd_velocity.test_statistic / s.dd_velocity.dof for s in vel_sols
         if s.dd_velocity is not None and s.dd_velocity.dof > 0])), 3)
    figures["ddvel_fde_exclusions"] = sum(len(s.dd_velocity.fde.excluded) for s in vel_sols
                                          if s.dd_velocity is not None)
    figures["dgps_seconds"] = round(time.perf_counter() - t0, 2)

    return {tag + k: v for k, v in figures.items()}


CARRIER_SIGNALS = {GnssSystem.GPS: "1C", GnssSystem.GALILEO: "1C", GnssSystem.BEIDOU: "2I"}
CARRIER_GRID_M = (0.4, 0.02, 0.03, 0.002)     # coarse half-width and step, fine half-width and step


def _carrier_baseline_check(store: EphemerisStore, base: np.ndarray, rover: np.ndarray) -> dict[str, Any]:
    """Is the reference baseline right? The ambiguity function of the L1/E1/B1I carrier double
    differences (one reference satellite per system, present all along): mean cos(2 pi r / lambda)
    of the DD carrier minus the DD range at the reference coordinates shifted by an ENU offset,
    maximised over a grid. It knows nothing of the code: near 1 at a zero offset means the
    reference baseline holds to millimetres, and a constant code-DGPS offset is in the code."""
    rows: dict[tuple[int, str], dict[int, tuple[float, np.ndarray, float, float]]] = {}
    rv = {e.gps_ns: e for e in read_obs(DATA / "rover.obs", systems=tuple(CARRIER_SIGNALS))}
    bs = {e.gps_ns: e for e in read_obs(DATA / "base.obs", systems=tuple(CARRIER_SIGNALS))}
    for t in sorted(set(rv) & set(bs)):
        for system, sig in CARRIER_SIGNALS.items():
            ro, bo = rv[t].signals(system, sig), bs[t].signals(system, sig)
            for prn in set(ro) & set(bo):
                a, b = ro[prn], bo[prn]
                eph = store.select(prn, t, system, sig)
                phases = (a.carrier_phase_cycles, b.carrier_phase_cycles)
                if eph is None or not np.all(np.isfinite(phases)):
                    continue
                eph = for_signal(eph, sig)
                pa = path_from_pseudorange(eph, t, a.pseudorange_m, rover)
                pb = path_from_pseudorange(eph, t, b.pseudorange_m, base)
                if pa.elevation_rad < math.radians(10.0):
                    continue
                lam = SPEED_OF_LIGHT_MPS / carrier_frequency_hz(system, sig)
                sd = lam * (a.carrier_phase_cycles - b.carrier_phase_cycles) - (pa.range_m - pb.range_m)
                rows.setdefault((t, system.rinex_letter), {})[prn] = (
                    sd, (pa.sat_pos_e - rover) / pa.range_m, lam, pa.elevation_rad)
    epochs = len({t for t, _ in rows})
    seen: dict[tuple[str, int], list[float]] = {}
    for (_, letter), sats in rows.items():
        for prn, row in sats.items():
            seen.setdefault((letter, prn), []).append(row[3])
    refs: dict[str, tuple[int, float]] = {}
    for (letter, prn), els in seen.items():
        if len(els) == epochs and (letter not in refs or np.mean(els) > refs[letter][1]):
            refs[letter] = (prn, float(np.mean(els)))
    resid, du, lam = [], [], []
    for (_, letter), sats in rows.items():
        if letter not in refs or refs[letter][0] not in sats:
            continue
        ref = sats[refs[letter][0]]
        for prn, row in sats.items():
            if prn != refs[letter][0]:
                resid.append(row[0] - ref[0])
                du.append(row[1] - ref[1])
                lam.append(row[2])
    r, d, w = np.array(resid), np.array(du), np.array(lam)
    r_e_l = earth.dcm_e_l(*earth.ecef_to_geodetic(rover)[:2])

    def ambiguity(offsets_l: np.ndarray) -> np.ndarray:
        out = np.empty(len(offsets_l))
        for i in range(0, len(offsets_l), 500):
            shift = -(d @ (offsets_l[i:i + 500] @ r_e_l.T).T)     # DD range change for the offset
            out[i:i + 500] = np.cos(2 * np.pi * (r[:, None] - shift) / w[:, None]).mean(axis=0)
        return out

    def grid(half: float, step: float) -> np.ndarray:
        g = np.arange(-half, half + step / 2, step)
        return np.stack([x.ravel() for x in np.meshgrid(g, g, g, indexing="ij")], axis=1)

    coarse = grid(*CARRIER_GRID_M[:2])
    sub = slice(None, None, max(1, len(r) // 600))       # a few hundred DDs find the peak
    r_all, d_all, w_all = r, d, w
    r, d, w = r_all[sub], d_all[sub], w_all[sub]
    start = coarse[int(np.argmax(ambiguity(coarse)))]
    r, d, w = r_all, d_all, w_all
    fine = start + grid(*CARRIER_GRID_M[2:])
    values = ambiguity(fine)
    best = fine[int(np.argmax(values))]
    at_reference = float(ambiguity(np.zeros((1, 3)))[0])
    return {"carrier_check_dds": len(r), "carrier_check_ambiguity_at_reference": round(at_reference, 4),
            "carrier_check_best_offset_e_m": round(float(best[0]), 3),
            "carrier_check_best_offset_n_m": round(float(best[1]), 3),
            "carrier_check_best_offset_u_m": round(float(best[2]), 3),
            "carrier_check_ambiguity_best": round(float(values.max()), 4)}


def run() -> dict[str, Any]:
    if not DATA.is_dir():
        raise FileNotFoundError(f"{DATA} is absent")
    # the C/N0 profile `insgps gnss` picks for these files (receiver_type auto: Septentrio)
    kind = receiver_type(DATA / "rover.obs")
    settings = load_gnss_settings().for_receiver(kind)
    nav = read_nav_file(DATA / "base.nav")
    assert nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None
    iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
    store = EphemerisStore(settings.ephemeris, nav.all_ephemerides + nav.galileo_fnav)   # as insgps gnss
    base, rover = _reference("base_position.txt"), _reference("rover_position.txt")
    figures: dict[str, Any] = {"baseline_reference_m": round(float(np.linalg.norm(rover - base)), 4)}
    header = read_obs_header(DATA / "base.obs").approx_position_e_m
    if header is not None:
        figures["base_header_minus_reference_m"] = round(float(np.linalg.norm(header - base)), 3)

    figures.update(_carrier_baseline_check(store, base, rover))
    figures.update(_solution_figures(settings, store, iono, base, rover, ""))
    gps_only = load_gnss_settings(overrides={"systems": "G"}).for_receiver(kind)
    figures.update(_solution_figures(gps_only, store, iono, base, rover, "gps_only_"))
    for systems, tag in (("R", "glonass_only_"), ("G,E,C,R", "gecr_")):
        figures.update(_solution_figures(load_gnss_settings(overrides={"systems": systems}), store, iono,
                                         base, rover, tag))
    raw = load_gnss_settings(overrides={"carrier_smoothing": False}).for_receiver(kind)
    figures.update(_solution_figures(raw, store, iono, base, rover, "unsmoothed_"))
    # BeiDou B1I in SPP and DD (before the preference lists) / B3I first in SPP as well
    b1i = load_gnss_settings(overrides={"signal_beidou": "2I", "dd_signal_beidou": "2I"}).for_receiver(kind)
    figures.update(_solution_figures(b1i, store, iono, base, rover, "b1i_"))
    b3i = load_gnss_settings(overrides={"signal_beidou": "6I,2I"}).for_receiver(kind)
    figures.update(_solution_figures(b3i, store, iono, base, rover, "b3i_spp_"))

    with tempfile.TemporaryDirectory() as tmp:
        common = ["gnss", "--remote", str(DATA / "rover.obs"), "--nav", str(DATA / "base.nav")]
        wall, cpu = command_seconds([*common, "--master", str(DATA / "base.obs"),
                                     f"--master-position={BASE_ECEF}", "--out", os.path.join(tmp, "d.csv")])
        figures["command_dgps_wall_s"], figures["command_dgps_cpu_s"] = wall, cpu
        wall, cpu = command_seconds([*common, "--out", os.path.join(tmp, "s.csv")])
        figures["command_spp_wall_s"], figures["command_spp_cpu_s"] = wall, cpu
        gps_yaml = Path(tmp) / "gnss_gps_only.yaml"
        shipped = (Path(__file__).resolve().parents[1] / "config" / "gnss.yaml").read_text()
        gps_yaml.write_text(shipped.replace('systems: "G,E,C"', 'systems: "G"'))
        wall, cpu = command_seconds([*common, "--master", str(DATA / "base.obs"),
                                     f"--master-position={BASE_ECEF}", "--config", str(gps_yaml),
                                     "--out", os.path.join(tmp, "g.csv")])
        figures["command_dgps_gps_only_wall_s"], figures["command_dgps_gps_only_cpu_s"] = wall, cpu
        wall, cpu = command_seconds(["--help"])
        figures["command_startup_wall_s"], figures["command_startup_cpu_s"] = wall, cpu
    return figures
