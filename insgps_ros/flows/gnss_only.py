"""``insgps process`` without ``--imu``: the GNSS-only forward filter and RTS smoother
(:mod:`insgps_ros.nav.gnss.kinematic`) over the files a user brings.

Reads like ``insgps gnss`` (:func:`insgps_ros.flows.gnss.load_broadcast`, the master position
rules of :func:`insgps_ros.flows.gnss.master_position`, the receiver type's C/N0 weighting, Hatch
smoothing of both receivers as configured) and writes DIR/solution.csv (smoothed), DIR/forward.csv
(forward filter) in the trajectory layout of the antenna with ``solution`` ``dgps`` (DD mode,
with a master) or ``spp`` (undifferenced), ``num_sats`` and the position and velocity sigmas
(attitude columns empty: no IMU, no attitude), and DIR/report.md. Everything is written at the
end through atomic outputs: a failed run leaves no result-looking file.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from insgps_ros.io import gnss_files
from insgps_ros.io.atomic import atomic_output
from insgps_ros.io.errors import DataError
from insgps_ros.io.trajectory.csv import write_trajectory
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.kinematic import KinematicResult, run_kinematic
from insgps_ros.nav.gnss.smoothing import HatchSmoother
from insgps_ros.nav.gnss.types import ReceiverRole
from insgps_ros.params.gnss import GnssSettings


@dataclass
class GnssOnlyRun:
    result: KinematicResult
    mode: str
    comments: list[str]
    seconds: float


def process_gnss_only(settings: GnssSettings, remote: Path, navs: Sequence[Path], master: Path | None,
                      master_pos_e: Sequence[float] | None, out: Path) -> GnssOnlyRun:
    from insgps_ros.flows.gnss import gnss_rows, load_broadcast, master_position, receiver_type

    t0 = time.perf_counter()
    k = settings.kinematic
    if k is None:
        raise DataError("config/gnss.yaml: the kinematic_* keys of the GNSS-only filter are missing")
    settings = settings.for_receiver(receiver_type(remote), None if master is None else receiver_type(master))
    broadcast = load_broadcast(list(navs), settings.solver.klobuchar_default)
    store = EphemerisStore(settings.ephemeris, broadcast.ephemerides)
    systems = tuple(s.system for s in settings.solver.systems())
    rem = gnss_files.load_observation_epochs(remote, ReceiverRole.REMOTE, "remote", systems)
    if settings.hatch is not None:
        rem = HatchSmoother(settings.hatch).stream(rem)
    mode = "dgps" if master is not None else "spp"
    comments = [f"insgps process (GNSS only, {mode} filter + RTS smoother): remote {remote}, nav "
                + ", ".join(map(str, navs))]
    mas = None
    pos = None
    if master is not None:
        pos, source, warnings = master_position(master, master_pos_e)
        comments.append(f"master {master} at ECEF {pos.round(4).tolist()} m ({source})")
        comments += [f"warning: {w}" for w in warnings]
        mas = gnss_files.load_observation_epochs(master, ReceiverRole.MASTER, "master", systems)
        if settings.hatch is not None:
            mas = HatchSmoother(settings.hatch).stream(mas)
    comments.append(f"motion model: white acceleration {k.accel_psd_horizontal_m2ps3:g} / "
                    f"{k.accel_psd_vertical_m2ps3:g} m^2/s^3 (horizontal / vertical); receiver type "
                    f"{settings.profile}; carrier smoothing "
                    + ("off" if settings.hatch is None else f"{settings.hatch.window_s:g} s"))
    result = run_kinematic(rem, mas, pos, store, settings.solver, settings.dd, broadcast.iono, k)
    if not result.forward:
        raise DataError(f"{remote}: no epoch could be solved ({result.stats.epochs} epochs read; "
                        f"skipped: {result.skipped or 'nothing'})")
    out.mkdir(parents=True, exist_ok=True)
    write_trajectory(out / "forward.csv", gnss_rows(result.forward), [*comments, "forward filter"])
    write_trajectory(out / "solution.csv", gnss_rows(result.smoothed),
                     [*comments, "forward filter + RTS smoother"])
    seconds = time.perf_counter() - t0
    with atomic_output(out / "report.md") as fh:
        fh.write("# insgps process (GNSS only)\n\n")
        fh.writelines(f"- {c}\n" for c in comments)
        fh.write(f"- epochs read {result.stats.epochs}, solved {len(result.forward)} "
                 f"({dict(result.stats.solved)}); filter restarts {result.restarts}; rows excluded by the "
                 f"innovation gate {result.excluded_rows}; updates with inflated covariance "
                 f"{result.inflated_updates}; skipped {result.skipped or 'nothing'}\n")
        fh.write(f"- {seconds:.1f} s\n")
    return GnssOnlyRun(result, mode, comments, seconds)


def summary(run: GnssOnlyRun, out: Path) -> str:
    n = len(run.result.forward)
    return (f"insgps process: GNSS only ({run.mode}), {n} of {run.result.stats.epochs} epochs to "
            f"{out}/solution.csv and forward.csv ({run.seconds:.1f} s"
            + (f"; skipped {sum(run.result.skipped.values())}" if run.result.skipped else "") + ")")
