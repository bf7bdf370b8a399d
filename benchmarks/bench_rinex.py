"""RINEX reading speed on the real static_pair files (../shared/data/static_pair).

Figures: seconds to stream rover.obs (3.5 MB, 301 epochs, 5 systems) into ObservationEpoch
objects, all systems and GPS only (best of 2 runs after a warm-up); base.nav; the Hatanaka .crx
sample; and, for scale, georinex loading the same rover.obs into xarray (one run; it is the test
oracle, not a dependency). The machine is shared, so figures vary by tens of per cent.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from insgps_ros.io.rinex import read_nav, read_obs
from insgps_ros.nav.gnss.types import GnssSystem

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
T = TypeVar("T")


def _best_of(n: int, fn: Callable[[], T]) -> tuple[float, T]:
    best, result = float("inf"), fn()
    for _ in range(n - 1):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def run() -> dict[str, object]:
    rover = DATA / "static_pair" / "rover.obs"
    if not rover.is_file():
        raise FileNotFoundError(f"{rover} is absent")

    def all_systems() -> tuple[int, int]:
        epochs = list(read_obs(rover))
        return len(epochs), sum(len(e.observations) for e in epochs)

    t_all, (n_epochs, n_signals) = _best_of(3, all_systems)
    t_gps, _ = _best_of(3, lambda: list(read_obs(rover, systems=[GnssSystem.GPS])))
    t_nav, ephs = _best_of(3, lambda: read_nav(DATA / "static_pair" / "base.nav"))
    crx = DATA / "rinex" / "P43300USA_R_20190012056_17M_15S_MO.crx"
    t_crx, _ = _best_of(3, lambda: list(read_obs(crx)))
    figures: dict[str, object] = {
        "rover_obs_bytes": rover.stat().st_size,
        "rover_obs_epochs": n_epochs,
        "rover_obs_signals": n_signals,
        "rover_obs_all_systems_s": round(t_all, 3),
        "rover_obs_gps_only_s": round(t_gps, 3),
        "rover_obs_MB_per_s": round(rover.stat().st_size / t_all / 1e6, 1),
        "base_nav_s": round(t_nav, 4),
        "base_nav_gps_ephemerides": len(ephs),
        "crx_17min_15s_s": round(t_crx, 3),
    }
    try:
        import georinex
    except ImportError:
        return figures
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        georinex.load(rover)
        figures["georinex_rover_obs_all_systems_s"] = round(time.perf_counter() - t0, 2)
    return figures
