"""The post-mission report of a solution file (what ``insgps report`` runs).

Input: a solution in DESIGN.md's trajectory layout (``insgps process``/``replay`` ``solution.csv`` or
``forward.csv``, ``insgps gnss`` output, any file of that layout; ``sd_`` columns used where present),
optionally a reference trajectory and the filter's innovations (``innovations.csv``, found beside the
solution when not named).

Output folder:

- ``report.md``: inputs, span, solution modes, satellites, sigma percentiles; with a reference the
  thesis-style tables (mean and RMS of E/N/U velocity, latitude/longitude/height and
  roll/pitch/heading errors, :mod:`insgps_ros.nav.filter.evaluation`, the tables 6.1-6.6 layout),
  the share of errors inside 1 and 2 sigma per component (68.3 / 95.4 % for honest sigmas) and the
  NEES; the figures.
- ``report.json``: the same numbers for machines.
- ``trajectory.kml`` (:mod:`insgps_ros.io.kml`).
- PNGs (:mod:`insgps_ros.io.plots`, when matplotlib is installed): ``errors_velocity.png``,
  ``errors_position.png``, ``errors_attitude.png`` (figs. 6.7-6.9, errors with +-sigma) with a
  reference, else ``sigma_*.png``; ``trajectory.png``; ``satellites.png`` (with PDOP when the file has
  a ``pdop`` column); ``innovations.png``; ``nees.png``.

NEES from a file. A CSV carries standard deviations, not the covariance: the NEES here uses the
diagonal covariance the ``sd_`` columns give (attitude sigmas mapped back to misalignments through
the Jacobian of eq. 3.3), so correlations are ignored; ``insgps process`` computes the full-covariance
NEES from the filter itself. Both use :func:`insgps_ros.nav.filter.evaluation.nees`.

All files are written into a temporary folder and moved into the output folder when the report is
complete, so a failed or interrupted run leaves no report-looking file.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from insgps_ros.io import kml, plots
from insgps_ros.io.errors import DataError
from insgps_ros.io.innovations_csv import Innovations, read_innovations
from insgps_ros.io.trajectory.csv import Trajectory, read_trajectory
from insgps_ros.nav import earth
from insgps_ros.nav.attitude import dcm_l_b_from_euler, dcm_to_quat, yaw_from_heading
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import evaluation as ev
from insgps_ros.nav.filter.output import Solution, _attitude_jacobian
from insgps_ros.nav.gpstime import NS_PER_S, to_week_tow

FloatArray = npt.NDArray[np.float64]
D2R = math.pi / 180.0
POS_SD = ("north_m", "east_m", "up_m")          # evaluation.Errors.pos order: north, east, up
VEL_SD = ("vel_e_mps", "vel_n_mps", "vel_u_mps")
ATT_SD = ("roll_deg", "pitch_deg", "heading_deg")
GAUSS_1SIGMA, GAUSS_2SIGMA = 0.6827, 0.9545


def load_reference(path: Path) -> ev.Reference:
    """A reference trajectory file as :class:`~insgps_ros.nav.filter.evaluation.Reference`."""
    return reference_from(read_trajectory(path), path)


def reference_from(t: Trajectory, path: Path) -> ev.Reference:
    if len(t) < 2:
        raise DataError(f"{path}: fewer than two reference rows")
    v = t.values
    bad = [c for c in ("lat_deg", "lon_deg", "height_m") if not np.all(np.isfinite(v[c]))]
    if bad:
        raise DataError(f"{path}: empty or non-finite values in {bad}")
    return ev.Reference(t.gps_ns, v["lat_deg"] * D2R, v["lon_deg"] * D2R, v["height_m"],
                        np.stack([v["vel_e_mps"], v["vel_n_mps"], v["vel_u_mps"]], axis=1),
                        v["roll_deg"] * D2R, v["pitch_deg"] * D2R, v["heading_deg"] * D2R)


def _sd(t: Trajectory, names: tuple[str, str, str]) -> FloatArray:
    n = len(t)
    return np.stack([t.sd.get(k, np.full(n, math.nan)) for k in names], axis=1)


def solution_from(t: Trajectory) -> Solution:
    """A trajectory file as a :class:`~insgps_ros.nav.filter.output.Solution` (e-frame states, and the
    diagonal covariance of its ``sd_`` columns; module docstring)."""
    v = t.values
    lat, lon, h = v["lat_deg"] * D2R, v["lon_deg"] * D2R, v["height_m"]
    vel = np.stack([v["vel_e_mps"], v["vel_n_mps"], v["vel_u_mps"]], axis=1)
    roll, pitch, heading = v["roll_deg"] * D2R, v["pitch_deg"] * D2R, v["heading_deg"] * D2R
    c_e_l = earth.dcm_e_l_array(lat, lon)
    pos_e = earth.geodetic_to_ecef_array(lat, lon, h)
    vel_e = np.einsum("nij,nj->ni", c_e_l, vel)
    att_ok = np.isfinite(roll) & np.isfinite(pitch) & np.isfinite(heading)
    c_l_b = dcm_l_b_from_euler(np.where(att_ok, roll, 0.0), np.where(att_ok, pitch, 0.0),
                               yaw_from_heading(np.where(att_ok, heading, 0.0)))
    q = dcm_to_quat(c_e_l @ c_l_b)
    q[~att_ok] = math.nan
    sd_pos_neu = _sd(t, POS_SD)
    sd_enu = sd_pos_neu[:, [1, 0, 2]]
    sd_vel = _sd(t, VEL_SD)
    sd_att = _sd(t, ATT_SD) * D2R
    n = len(t)
    c_t = np.swapaxes(c_e_l, 1, 2)
    p = np.full((n, 9, 9), math.nan)
    p[:, 0:3, 0:3] = c_e_l @ (np.eye(3) * (sd_enu**2)[:, None, :]) @ c_t
    p[:, 3:6, 3:6] = c_e_l @ (np.eye(3) * (sd_vel**2)[:, None, :]) @ c_t
    jac = _attitude_jacobian(c_l_b)
    with np.errstate(invalid="ignore"):
        j_inv = np.linalg.inv(jac)
    p_psi_l = j_inv @ (np.eye(3) * (sd_att**2)[:, None, :]) @ np.swapaxes(j_inv, 1, 2)
    p[:, 6:9, 6:9] = c_e_l @ p_psi_l @ c_t
    p[:, 0:3, 3:9] = p[:, 3:9, 0:3] = 0.0
    p[:, 3:6, 6:9] = p[:, 6:9, 3:6] = 0.0
    modes = np.array(t.solution if len(t.solution) == n else [""] * n, dtype=np.str_)
    sats = np.nan_to_num(t.num_sats if len(t.num_sats) == n else np.zeros(n)).astype(np.int64)
    return Solution(t.gps_ns, lat, lon, h, vel, roll, pitch, heading, modes, sats, sd_enu, sd_vel, sd_att,
                    pos_e, vel_e, q, p, np.arange(n, dtype=np.int64))


def read_optional_column(path: Path, name: str) -> FloatArray | None:
    """A numeric column the trajectory layout does not define (``pdop``), or None when absent."""
    with open(path, newline="") as fh:
        rows = (line for line in fh if line.strip() and not line.lstrip().startswith("#"))
        reader = csv.reader(rows)
        header = [c.strip() for c in next(reader, [])]
        if name not in header:
            return None
        k = header.index(name)
        out = []
        for cells in reader:
            cell = cells[k].strip() if k < len(cells) else ""
            try:
                out.append(float(cell) if cell else math.nan)
            except ValueError:
                out.append(math.nan)
    return np.array(out)


@dataclass
class ReportResult:
    out: Path
    files: list[Path]
    summary: dict[str, object]
    markdown: str
    plots_skipped: str | None = None
    notes: list[str] = field(default_factory=list)


def _pct(a: FloatArray, q: float) -> float | None:
    a = a[np.isfinite(a)]
    return float(np.percentile(a, q)) if len(a) else None


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _pc(share: float | None) -> str:
    return _fmt(None if share is None else 100 * share, 1)


def _within(err: FloatArray, sd: FloatArray, k: float) -> list[float | None]:
    out: list[float | None] = []
    for i in range(err.shape[1]):
        ok = np.isfinite(err[:, i]) & np.isfinite(sd[:, i]) & (sd[:, i] > 0)
        out.append(float(np.mean(np.abs(err[ok, i]) <= k * sd[ok, i])) if np.any(ok) else None)
    return out


def make_report(solution_path: Path, out: Path, reference_path: Path | None = None,
                innovations_path: Path | None = None, want_plots: bool = True, title: str | None = None
                ) -> ReportResult:
    """Write the report folder (module docstring); DataError naming the file on bad input."""
    traj = read_trajectory(solution_path)
    if len(traj) < 2:
        raise DataError(f"{solution_path}: fewer than two rows")
    if not np.all(np.diff(traj.gps_ns) > 0):
        i = int(np.argmax(np.diff(traj.gps_ns) <= 0)) + 1
        raise DataError(f"{solution_path}: data row {i + 1}: time does not increase")
    for c in ("lat_deg", "lon_deg", "height_m"):
        if not np.any(np.isfinite(traj.values[c])):
            raise DataError(f"{solution_path}: column {c} has no values")
    ref_traj = read_trajectory(reference_path) if reference_path is not None else None
    reference = reference_from(ref_traj, reference_path) if ref_traj is not None and reference_path else None
    if innovations_path is None:
        beside = solution_path.with_name("innovations.csv")
        innovations_path = beside if beside.exists() else None
    innov: Innovations | None = read_innovations(innovations_path) if innovations_path else None
    pdop = read_optional_column(solution_path, "pdop")
    sol = solution_from(traj)
    title = title or solution_path.name

    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".report.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        result = _write(tmp, out, solution_path, reference_path, innovations_path, traj, sol, ref_traj,
                        reference, innov, pdop, want_plots, title)
        for f in sorted(tmp.iterdir()):
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    result.files = [out / f.name for f in result.files]
    return result


def _write(tmp: Path, out: Path, solution_path: Path, reference_path: Path | None,
           innovations_path: Path | None, traj: Trajectory, sol: Solution, ref_traj: Trajectory | None,
           reference: ev.Reference | None, innov: Innovations | None, pdop: FloatArray | None,
           want_plots: bool, title: str) -> ReportResult:
    t0 = int(traj.gps_ns[0])
    t_s = (traj.gps_ns - t0) / NS_PER_S
    span = float(t_s[-1])
    week0, tow0 = to_week_tow(t0)
    week1, tow1 = to_week_tow(int(traj.gps_ns[-1]))
    modes: dict[str, int] = {}
    for m in traj.solution:
        modes[m or "(none)"] = modes.get(m or "(none)", 0) + 1
    sats = traj.num_sats
    sd_pos = _sd(traj, POS_SD)
    sd_vel = _sd(traj, VEL_SD)
    sd_att = _sd(traj, ATT_SD)
    horiz = np.hypot(sd_pos[:, 0], sd_pos[:, 1])
    summary: dict[str, Any] = {
        "solution": str(solution_path), "reference": str(reference_path) if reference_path else None,
        "innovations": str(innovations_path) if innovations_path else None,
        "rows": len(traj), "span_s": span, "start": [week0, tow0], "end": [week1, tow1],
        "rate_hz": (len(traj) - 1) / span if span > 0 else None, "modes": modes,
        "num_sats": {"min": _pct(sats, 0), "median": _pct(sats, 50), "max": _pct(sats, 100)},
        "sigma_p50_p95": {
            "horizontal_m": [_pct(horiz, 50), _pct(horiz, 95)],
            "up_m": [_pct(sd_pos[:, 2], 50), _pct(sd_pos[:, 2], 95)],
            "velocity_3d_mps": [_pct(np.linalg.norm(sd_vel, axis=1), 50),
                                _pct(np.linalg.norm(sd_vel, axis=1), 95)],
            "roll_pitch_heading_deg": [[_pct(sd_att[:, i], 50), _pct(sd_att[:, i], 95)] for i in range(3)],
        },
    }
    rate = "" if summary["rate_hz"] is None else f", {summary['rate_hz']:.2f} Hz"
    md = [f"# Report: `{solution_path}`", "",
          f"- {len(traj)} rows over {span:.1f} s (GPS week {week0} {tow0:.3f} s to week {week1} "
          f"{tow1:.3f} s){rate}",
          "- solution modes: " + ", ".join(f"{k} {100 * v / len(traj):.1f} %" for k, v in modes.items()),
          f"- satellites used: min {_fmt(summary['num_sats']['min'], 0)}, median "
          f"{_fmt(summary['num_sats']['median'], 0)}, max {_fmt(summary['num_sats']['max'], 0)}",
          "- sigma (median / 95th percentile): horizontal "
          f"{_fmt(_pct(horiz, 50))} / {_fmt(_pct(horiz, 95))} m,"
          f" up {_fmt(_pct(sd_pos[:, 2], 50))} / {_fmt(_pct(sd_pos[:, 2], 95))} m, heading "
          f"{_fmt(_pct(sd_att[:, 2], 50))} / {_fmt(_pct(sd_att[:, 2], 95))} deg", ""]
    files: list[Path] = []
    notes: list[str] = []

    # -- errors against the reference ---------------------------------------------------------
    err = None
    if reference is not None:
        try:
            err = ev.errors(sol, reference)
        except NavError as exc:
            raise DataError(f"{solution_path} and {reference_path}: {exc}") from exc
        tab = ev.table(err)
        rows = err.rows
        sd_err = {"vel": sd_vel[rows], "pos": sd_pos[rows], "att": sd_att[rows]}
        cover = {k: {"1sigma": _within(getattr(err, k), sd_err[k], 1.0),
                     "2sigma": _within(getattr(err, k), sd_err[k], 2.0)} for k in ("vel", "pos", "att")}
        summary["errors"] = {"epochs": tab.n, **tab.as_dict(), "within_sigma": cover}
        md += [f"## Errors against `{reference_path}` ({tab.n} epochs)", "",
               ev.markdown_tables(tab, digits=4), "",
               f"max: position {np.round(tab.pos_max, 4).tolist()} m, attitude "
               f"{np.round(tab.att_max, 4).tolist()} deg", "",
               "Errors inside 1 sigma / 2 sigma of the file's `sd_` columns (68.3 / 95.4 % when the "
               "sigmas are honest):", "",
               "| | component 1 | component 2 | component 3 |", "|---|---|---|---|"]
        for k, label in (("vel", "velocity E / N / U"), ("pos", "latitude / longitude / height"),
                         ("att", "roll / pitch / heading")):
            pairs = zip(cover[k]["1sigma"], cover[k]["2sigma"], strict=True)
            cells = [f"{_pc(a)} / {_pc(b)} %" for a, b in pairs]
            md.append(f"| {label} | " + " | ".join(cells) + " |")
        md.append("")
        nees_ok = np.all(np.isfinite(sol.p_nav[rows]))
        if nees_ok:
            try:
                c = ev.nees(sol, err)
                summary["nees"] = {"epochs": c.epochs, "share_in_band": c.share_in_band,
                                   "share_below_upper": c.share_below_upper, "mean": c.mean_nees,
                                   "band": list(c.band), "by_block": c.share_in_band_by_block,
                                   "covariance": "diagonal, from the sd_ columns"}
                md += [f"NEES (9 navigation states, diagonal covariance from the `sd_` columns, {c.epochs} "
                       f"epochs at 1 Hz): {100 * c.share_in_band:.1f} % inside the 95 % band "
                       f"[{c.band[0]:.2f}, {c.band[1]:.2f}], {100 * c.share_below_upper:.1f} % below its "
                       f"upper bound, mean {c.mean_nees:.2f} (9 expected); by block (3 dof): "
                       + ", ".join(f"{k} {100 * v:.0f} %" for k, v in c.share_in_band_by_block.items()), ""]
            except NavError as exc:
                c = None
                md += [f"NEES not computed: {exc}", ""]
        else:
            c = None
            md += ["NEES not computed: the file lacks some `sd_` values (position, velocity and attitude "
                   "are all needed)", ""]
    else:
        c = None
        md += ["No reference given: sigma plots and the trajectory only.", ""]

    if innov is not None and len(innov):
        by_kind = {}
        for k in sorted(set(innov.kind)):
            sel = np.array([x == k for x in innov.kind])
            nz = innov.normalized[sel]
            by_kind[k] = {"rows": int(sel.sum()), "within_2sigma": float(np.mean(np.abs(nz) <= 2.0)),
                          "rms_normalized": float(np.sqrt(np.mean(nz**2)))}
        summary["innovations_by_kind"] = by_kind
        md += [f"Innovations (`{innovations_path}`, accepted rows):", "",
               "| type | rows | within ±2σ | RMS of z/σ |", "|---|---|---|---|"]
        md += [f"| {k} | {v['rows']} | {100 * v['within_2sigma']:.1f} % | {v['rms_normalized']:.2f} |"
               for k, v in by_kind.items()]
        md += ["", "(95.4 % and 1.0 for a consistent filter.)", ""]

    # -- KML ----------------------------------------------------------------------------------
    points = kml.write_kml(tmp / "trajectory.kml", title, traj.values["lat_deg"], traj.values["lon_deg"],
                           [m for m in (traj.solution or [""] * len(traj))],
                           description=f"{len(traj)} rows from {solution_path}")
    files.append(tmp / "trajectory.kml")
    summary["kml_points"] = points

    # -- plots --------------------------------------------------------------------------------
    skipped = plots.available() if want_plots else "plots not asked for (--no-plots)"
    figures: list[tuple[str, str]] = []
    if skipped is None:
        lat0, lon0, h0 = (float(traj.values[c_][np.isfinite(traj.values[c_])][0])
                          for c_ in ("lat_deg", "lon_deg", "height_m"))
        panels: list[tuple[str, str, tuple[str, str, str], str, FloatArray, str]]
        if err is not None:
            te = (err.gps_ns - t0) / NS_PER_S
            r = err.rows
            panels = [
                ("vel", "errors_velocity.png", ("Ve error", "Vn error", "Vu error"), "m/s", sd_vel[r],
                 "velocity"),
                ("pos", "errors_position.png", ("latitude error", "longitude error", "height error"), "m",
                 sd_pos[r], "position"),
                ("att", "errors_attitude.png", ("roll error", "pitch error", "heading error"), "deg",
                 sd_att[r], "attitude"),
            ]
            for key, fname, names, unit, sd, what in panels:
                plots.errors_figure(tmp / fname, f"{what} errors, {title}", te, getattr(err, key), sd, names,
                                    unit)
                figures.append((fname, f"{what} errors with ±1σ (figs. 6.7-6.9 layout)"))
        else:
            panels = [
                ("", "sigma_velocity.png", ("Ve", "Vn", "Vu"), "m/s", sd_vel, "velocity"),
                ("", "sigma_position.png", ("north", "east", "up"), "m", sd_pos, "position"),
                ("", "sigma_attitude.png", ("roll", "pitch", "heading"), "deg", sd_att, "attitude"),
            ]
            for _, fname, names, unit, sd, what in panels:
                if np.any(np.isfinite(sd)):
                    plots.sigma_figure(tmp / fname, f"{what} standard deviations, {title}", t_s, sd, names,
                                       unit)
                    figures.append((fname, f"{what} sigmas"))
        east, north = _local_en(traj.values["lat_deg"], traj.values["lon_deg"], traj.values["height_m"],
                                lat0, lon0, h0)
        ref_en: tuple[FloatArray | None, FloatArray | None] = (None, None)
        if ref_traj is not None:
            ref_en = _local_en(ref_traj.values["lat_deg"], ref_traj.values["lon_deg"],
                               ref_traj.values["height_m"], lat0, lon0, h0)
        plots.trajectory_figure(tmp / "trajectory.png",
                                f"{title}: trajectory, origin {lat0:.6f}°, {lon0:.6f}°, {h0:.1f} m",
                                east, north, list(traj.solution or [""] * len(traj)), *ref_en)
        figures.append(("trajectory.png", "trajectory (east/north from the first point)"))
        if np.any(np.isfinite(sats)):
            plots.satellites_figure(tmp / "satellites.png", f"satellites, {title}", t_s, sats, pdop)
            figures.append(("satellites.png", "satellites used" + (" and PDOP" if pdop is not None else "")))
        if innov is not None and len(innov):
            plots.innovations_figure(tmp / "innovations.png", f"normalized innovations, {title}",
                                     (innov.gps_ns - t0) / NS_PER_S, innov.normalized, innov.kind)
            figures.append(("innovations.png", "normalized innovations"))
        if c is not None and len(c.values):
            plots.nees_figure(tmp / "nees.png", f"NEES (diagonal covariance from sd_ columns), {title}",
                              (c.gps_ns - t0) / NS_PER_S, c.values, c.band, c.dof)
            figures.append(("nees.png", "NEES per epoch"))
        files += [tmp / f for f, _ in figures]
        md += ["## Figures", ""] + [f"![{d}]({f})" for f, d in figures] + [""]
    else:
        notes.append(f"plots skipped: {skipped}")
        md += [f"Plots skipped: {skipped}.", ""]
    md += ["Map: `trajectory.kml` (lines coloured by solution mode, clamped to the ground).", ""]
    summary["figures"] = [f for f, _ in figures]
    summary["plots_skipped"] = skipped
    markdown = "\n".join(md)
    from insgps_ros.io.atomic import atomic_output

    with atomic_output(tmp / "report.md") as fh:
        fh.write(markdown)
    with atomic_output(tmp / "report.json") as fh:
        json.dump(summary, fh, indent=1, default=_json_default)
        fh.write("\n")
    files += [tmp / "report.md", tmp / "report.json"]
    return ReportResult(out, files, summary, markdown, skipped, notes)


def _json_default(o: object) -> object:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _local_en(lat_deg: FloatArray, lon_deg: FloatArray, h: FloatArray, lat0: float, lon0: float, h0: float
              ) -> tuple[FloatArray, FloatArray]:
    pos = earth.geodetic_to_ecef_array(lat_deg * D2R, lon_deg * D2R, np.nan_to_num(h, nan=h0))
    origin = earth.geodetic_to_ecef(lat0 * D2R, lon0 * D2R, h0)
    enu = (pos - origin) @ earth.dcm_e_l(lat0 * D2R, lon0 * D2R)
    return enu[:, 0], enu[:, 1]
