"""Urban robust estimation (issue 13 item 3): SPP on reflected signals, step by step.

Steps, each on top of the one before: ``fde`` (elevation weights, chi-square FDE with
``max_exclusions``: main before this work), ``fde_more_exclusions`` (the same FDE allowed 6
exclusions: iterative multiple exclusion), ``cn0`` (C/N0 weighting of the receiver type),
``robust`` (MSAC start + Tukey IRLS + FDE: config/gnss.yaml as shipped).

Data:
- the GPS simulator with reflections (config/gnss_sim.yaml, nlos_probability 0.05 zenith /
  0.4 horizon: ~27 % of the satellites, 10-60 m, C/N0 0-6 dB down), a vehicle at 8.5 m/s, real
  GPS broadcast orbits of static_pair, 300 epochs;
- walk_0827 (u-blox, GPS+Galileo, handheld) against the receiver's RTK;
- static_pair rover (Septentrio, open sky, G+E+C) against its reference coordinates: what the
  robust estimator costs where there is nothing to reject.
Figures: epochs solved, 95 % and RMS horizontal error, share of east/north errors inside
2 sigma, SPP seconds per epoch (CPU of this process). The simulation also runs DGPS against its
open-sky master (``dgps_*``: the same steps in the double differences, with ``dgps_epochs`` the
epochs solved by DGPS rather than its SPP fallback). Run: ``python benchmarks/run.py urban``.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

URBAN = {"nlos_probability_zenith": 0.05, "nlos_probability_horizon": 0.4}
N_SIM = 300


def _steps(settings: Any, kind: str) -> dict[str, Any]:
    s = settings.for_receiver("generic").solver
    c = settings.for_receiver(kind).solver
    return {
        "fde": dataclasses.replace(s, robust="fde"),
        "fde_more_exclusions": dataclasses.replace(s, robust="fde", max_exclusions=6),
        "cn0": dataclasses.replace(c, robust="fde"),
        "robust": dataclasses.replace(c, robust="m_estimator"),
    }


def _figures(errors: np.ndarray, sigmas: np.ndarray, n_epochs: int, seconds: float,
             bias_removed: bool = False) -> dict[str, float]:
    h = np.hypot(errors[:, 0], errors[:, 1])
    out = {"epochs_solved": len(errors), "epochs": n_epochs,
           "horizontal_95_m": round(float(np.percentile(h, 95)), 2),
           "horizontal_rms_m": round(float(np.sqrt(np.mean(h ** 2))), 2),
           "vertical_95_m": round(float(np.percentile(np.abs(errors[:, 2]), 95)), 2),
           "within_2sigma_e": round(float(np.mean(np.abs(errors[:, 0]) <= 2 * sigmas[:, 0])), 3),
           "within_2sigma_n": round(float(np.mean(np.abs(errors[:, 1]) <= 2 * sigmas[:, 1])), 3),
           "ms_per_epoch": round(1e3 * seconds / max(n_epochs, 1), 2)}
    if bias_removed:
        centred = errors[:, :2] - errors[:, :2].mean(axis=0)
        hb = np.hypot(centred[:, 0], centred[:, 1])
        out["bias_removed_horizontal_rms_m"] = round(float(np.sqrt(np.mean(hb ** 2))), 2)
        out["bias_removed_horizontal_95_m"] = round(float(np.percentile(hb, 95)), 2)
    return out


def _solve(epochs: list, truth_at: Any, store: Any, solver: Any,
           iono: Any) -> tuple[np.ndarray, np.ndarray, float]:
    from insgps_ros.nav import earth
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.gnss.solutions import cov_enu, single_point_position

    errors, sigmas = [], []
    cpu = 0.0
    last = None
    for epoch in epochs:
        t0 = time.process_time()
        try:
            sol = single_point_position(epoch, store, solver, iono, last)
        except NavError:
            continue
        finally:
            cpu += time.process_time() - t0
        last = sol.pos_e
        truth = truth_at(epoch.gps_ns)
        if truth is None:
            continue
        lat, lon, _ = earth.ecef_to_geodetic(truth)
        errors.append(earth.dcm_e_l(lat, lon).T @ (sol.pos_e - truth))
        sigmas.append(np.sqrt(np.diag(cov_enu(sol.cov_e[:3, :3], sol.pos_e))))
    return np.array(errors), np.array(sigmas), cpu


def simulated() -> dict[str, Any]:
    from insgps_ros.nav.gnss.simulate import simulate
    from insgps_ros.params.gnss import load_gnss_settings
    from insgps_ros.params.gnss_sim import load_simulation_config
    from tests.nav.gnss import helpers

    store, iono = helpers.nav_store()
    cfg = load_simulation_config(overrides=URBAN)
    traj = helpers.linear_trajectory(helpers.MASTER_POS_E, np.array([8.0, -3.0, 0.2]), helpers.SIM_START_NS,
                                     np.array([300.0, 400.0, 15.0]))
    res = simulate(store, iono, cfg, helpers.SIM_START_NS, N_SIM, traj, helpers.MASTER_POS_E)
    truth = dict(zip(res.truth.gps_ns, res.truth.remote_pos_e, strict=True))
    settings = load_gnss_settings(overrides={"systems": "G"})
    out: dict[str, Any] = {
        "reflected_share": round(sum(len(d) for d in res.truth.remote_nlos_m)
                                 / sum(res.truth.visible_remote), 3),
        "satellites_per_epoch": round(float(np.mean(res.truth.visible_remote)), 1),
    }
    for name, solver in _steps(settings, "ublox").items():
        errors, sigmas, cpu = _solve(res.remote, truth.get, store, solver, iono)
        out[name] = _figures(errors, sigmas, len(res.remote), cpu)
    # DGPS against the simulated master (open sky) on the same epochs: the same steps, the
    # robust estimator and C/N0 weighting shared with SPP (nav/gnss/solutions.py)
    for name, (solver, dd) in _dgps_steps(settings, "ublox").items():
        errors, sigmas, cpu, n_dgps = _solve_dgps(res.remote, res.master, helpers.MASTER_POS_E, truth.get,
                                                  store, solver, dd, iono)
        out["dgps_" + name] = {**_figures(errors, sigmas, len(res.remote), cpu), "dgps_epochs": n_dgps}
    return out


def _dgps_steps(settings: Any, kind: str) -> dict[str, Any]:
    """DGPS steps, each on top of the one before: ``fde``, ``fde_more_exclusions``, ``cn0`` (the
    receiver type's C/N0 weighting in the double differences, ``dd_cn0_weighting``), ``robust``
    (MSAC + Tukey + FDE with C/N0), and ``robust_no_cn0`` (config/gnss.yaml as shipped)."""
    plain = settings.for_receiver("generic")
    cn0 = dataclasses.replace(settings, dd_cn0_weighting=True).for_receiver(kind)
    shipped = settings.for_receiver(kind)
    return {
        "fde": (dataclasses.replace(plain.solver, robust="fde"), plain.dd),
        "fde_more_exclusions": (dataclasses.replace(plain.solver, robust="fde", max_exclusions=6), plain.dd),
        "cn0": (dataclasses.replace(cn0.solver, robust="fde"), cn0.dd),
        "robust": (dataclasses.replace(cn0.solver, robust="m_estimator"), cn0.dd),
        "robust_no_cn0": (dataclasses.replace(shipped.solver, robust="m_estimator"), shipped.dd),
    }


def _solve_dgps(remote: list, master: list, master_pos_e: Any, truth_at: Any, store: Any, solver: Any,
                dd: Any, iono: Any) -> tuple[np.ndarray, np.ndarray, float, int]:
    from insgps_ros.nav import earth
    from insgps_ros.nav.gnss.pipeline import dgps_solutions
    from insgps_ros.nav.gnss.solutions import cov_enu

    errors, sigmas = [], []
    t0 = time.process_time()
    sols = list(dgps_solutions(remote, master, master_pos_e, store, solver, dd, iono))
    cpu = time.process_time() - t0
    for sol in sols:
        truth = truth_at(sol.gps_ns)
        if truth is None:
            continue
        lat, lon, _ = earth.ecef_to_geodetic(truth)
        errors.append(earth.dcm_e_l(lat, lon).T @ (sol.pos_e - truth))
        sigmas.append(np.sqrt(np.diag(cov_enu(sol.pos_cov_e, sol.pos_e))))
    return np.array(errors), np.array(sigmas), cpu, sum(s.mode == "dgps" for s in sols)


def walk() -> dict[str, Any]:
    import bench_receivers as br

    from insgps_ros.io.receivers.logs import log_records
    from insgps_ros.io.receivers.types import ReceiverFix
    from insgps_ros.nav import earth
    from insgps_ros.nav.gnss.ephemeris import EphemerisStore
    from insgps_ros.nav.gnss.types import GpsEphemeris, ObservationEpoch, ReceiverRole
    from insgps_ros.params.gnss import load_gnss_settings

    records = list(log_records(br.WALK / "gnss_1730.ubx", ReceiverRole.REMOTE, "walk"))
    epochs = [r for r in records if isinstance(r, ObservationEpoch)]
    pvt = {r.gps_ns: r for r in records if isinstance(r, ReceiverFix) and r.source == "NAV-PVT"}
    sep = {t: f.height_m - f.height_msl_m for t, f in pvt.items()}
    reference = {}
    for t, (lat, lon, h, _) in br._rtklib_pos(br.WALK / "gnss_1730_sf.pos").items():
        near = min(sep, key=lambda k: abs(k - t))
        reference[t] = earth.geodetic_to_ecef(lat, lon, h + sep[near])
    keys = np.array(sorted(reference))

    def truth_at(gps_ns: int) -> Any:
        i = int(np.argmin(np.abs(keys - gps_ns)))
        return reference[int(keys[i])] if abs(int(keys[i]) - gps_ns) <= 2_000_000 else None

    settings = load_gnss_settings()
    store = EphemerisStore(settings.ephemeris, [r for r in records if isinstance(r, GpsEphemeris)])
    out: dict[str, Any] = {}
    for name, solver in _steps(settings, "ublox").items():
        errors, sigmas, cpu = _solve(epochs, truth_at, store, solver, solver.klobuchar_default)
        out[name] = _figures(errors, sigmas, len(epochs), cpu, bias_removed=True)
    return out


def static_rover() -> dict[str, Any]:
    from bench_static_pair import DATA, _reference

    from insgps_ros.io.rinex import read_nav_file, read_obs
    from insgps_ros.nav.gnss.ephemeris import EphemerisStore
    from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
    from insgps_ros.params.gnss import load_gnss_settings

    settings = load_gnss_settings()
    nav = read_nav_file(DATA / "base.nav")
    assert nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None
    iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
    store = EphemerisStore(settings.ephemeris, nav.all_ephemerides + nav.galileo_fnav)   # as insgps gnss
    epochs = list(read_obs(DATA / "rover.obs", systems=[s.system for s in settings.solver.systems()]))
    truth = _reference("rover_position.txt")
    out: dict[str, Any] = {}
    for name, solver in _steps(settings, "septentrio").items():
        errors, sigmas, cpu = _solve(epochs, lambda _t: truth, store, solver, iono)
        out[name] = _figures(errors, sigmas, len(epochs), cpu)
    return out


def run() -> dict[str, Any]:
    return {"simulated_urban_gps": simulated(), "walk_0827_ublox": walk(),
            "static_pair_rover": static_rover()}


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
