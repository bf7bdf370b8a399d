"""``insgps process``: post-mission INS/GPS integration (forward filter + RTS smoother).

    insgps process (--remote R --nav N [--master M --master-position X,Y,Z] | --fixes F.csv)
                   --imu IMU.csv [--heading H.csv] [--lever-arm X,Y,Z] [--imu-calibration FILE]
                   [--config DIR] [--set NODE.KEY=VALUE ...] [--reference TRUTH.csv] --out DIR

R and M are RINEX 2/3 observation files or UBX / RTCM 3 logs, N broadcast navigation (RINEX or a
log with ephemerides), IMU.csv the DESIGN.md IMU layout (engineering units or volts), H.csv the
dual-antenna heading layout. Without ``--master`` the remote is processed single-receiver
(undifferenced pseudorange and Doppler with clock states). ``--fixes F.csv`` instead of the
observations: loosely coupled on a receiver's position (and velocity) fixes in the trajectory
layout with their ``sd_`` sigmas (:mod:`insgps_ros.io.fixes_csv`; what ``insgps gnss`` writes).
The lever arm is the antenna's offset from the IMU in body axes (x right, y forward, z up), metres;
it overrides ``lever_arm_m`` of
ekf.yaml. ``--config DIR`` takes ekf.yaml, gnss.yaml, mechanization.yaml, imu_sampler.yaml and
process.yaml from DIR where present (the shipped ones otherwise); ``--set NODE.KEY=VALUE`` overrides
single values of them (nodes ekf, gnss, mechanization, process), checked like the files.

IMU gaps (config/process.yaml): short ones are bridged, a longer one splits the run into parts
processed one after the other (each starts again from GNSS); every gap is logged and listed in the
report.

Writes DIR/solution.csv (forward filter + smoother: the best post-mission answer), DIR/forward.csv
(the forward filter alone: what the live system would have had), both in the trajectory layout
with ``solution``, ``num_sats`` and ``sd_`` columns on the 1/64 s GPS-time grid, and DIR/report.md
(inputs, counters, and with ``--reference`` the thesis-style error tables and the NEES). Files are
written under temporary names and renamed at the end: a failed run leaves no result-looking file.
Negative coordinates work as ``--master-position -1640342.3,...`` and ``--master-position=...``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

NAME = "process"
NODES = ("ekf", "gnss", "mechanization", "process")
HELP = "post-mission INS/GPS: forward filter + RTS smoother to solution.csv, forward.csv, report.md"
log = logging.getLogger("insgps.process")


def _triplet(text: str) -> tuple[float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(
            f"expected X,Y,Z (three comma-separated numbers in metres), got {text!r}"
        )
    try:
        x, y, z = (float(p) for p in parts)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"not a number in {text!r}: {err}") from err
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise argparse.ArgumentTypeError(f"{text!r}: not finite")
    return x, y, z


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli.gnss import ecef_triplet

    parser.add_argument("--remote", type=Path, help="remote (vehicle) GNSS observations")
    parser.add_argument("--nav", type=Path, action="append",
                        help="broadcast navigation: RINEX nav or a receiver log; may be given several "
                             "times (one file per system, or mixed)")
    parser.add_argument("--fixes", type=Path, metavar="F.csv",
                        help="loosely coupled: receiver fixes in the trajectory layout with sd_ sigmas "
                        "(instead of --remote/--nav/--master)")
    parser.add_argument("--master", type=Path, help="master (base) observations: DD mode")
    parser.add_argument(
        "--master-position",
        type=ecef_triplet,
        metavar="X,Y,Z",
        help="master ECEF position, m (default: the master file's header position)",
    )
    parser.add_argument("--imu", type=Path,
                        help="IMU CSV (engineering units or volts); without it: GNSS-only filter + smoother")
    parser.add_argument("--heading", type=Path, help="dual-antenna heading CSV")
    parser.add_argument(
        "--lever-arm",
        type=_triplet,
        metavar="X,Y,Z",
        help="GPS antenna from the IMU in body axes (x right, y forward, z up), m",
    )
    parser.add_argument(
        "--imu-calibration",
        type=Path,
        metavar="FILE",
        help="calibration of this IMU unit (compensation file); required for volts",
    )
    parser.add_argument("--config", type=Path, metavar="DIR", help="folder with the parameter files")
    parser.add_argument("--reference", type=Path, help="reference trajectory CSV for the report's tables")
    parser.add_argument("--out", required=True, type=Path, help="output folder")


def _config_file(folder: Path | None, name: str) -> Path | None:
    if folder is None:
        return None
    p = folder / name
    return p if p.exists() else None


def _progress(total_ns: int, start_ns: int) -> Any:
    if not sys.stderr.isatty():
        return None, None
    try:
        from tqdm import tqdm
    except ImportError:
        return None, None
    bar = tqdm(total=round(total_ns / 1e9), unit="s", desc="insgps process", leave=False)
    state = {"done": 0}

    def update(t_ns: int) -> None:
        done = round((t_ns - start_ns) / 1e9)
        if done > state["done"]:
            bar.update(done - state["done"])
            state["done"] = done

    return update, bar


def _check_sources(args: argparse.Namespace) -> None:
    from insgps_ros.cli._helpers import UsageError

    if args.fixes is not None:
        clash = [o for o, v in (("--remote", args.remote), ("--nav", args.nav), ("--master", args.master),
                                ("--master-position", args.master_position)) if v is not None]
        if clash:
            raise UsageError(f"--fixes {args.fixes} (loosely coupled) cannot be combined with "
                             f"{', '.join(clash)} (tightly coupled): give one or the other")
        return
    missing = [o for o, v in (("--remote", args.remote), ("--nav", args.nav)) if v is None]
    if missing:
        raise UsageError(f"{' and '.join(missing)} required (or --fixes F.csv for the loosely coupled mode)")


@dataclass
class _Run:
    """The parts of a run (split at long IMU gaps) and their concatenated solutions."""

    forward: Any
    smoothed: Any
    parts: list[Any]
    mode: str
    notes: list[str]


def _process_parts(imu: Any, options: Any, gnss: Any, fixes: Any, headings: Any, progress: Any) -> _Run:
    import dataclasses

    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.filter import output
    from insgps_ros.nav.filter import process as pr

    results = []
    notes: list[str] = []
    for k, rows in enumerate(imu.parts):
        opt = options if len(imu.parts) == 1 else dataclasses.replace(
            options, start_ns=rows.start_ns, end_ns=rows.end_ns)
        try:
            results.append(pr.process(rows, opt, gnss, fixes, headings, progress=progress))
        except NavError as err:
            if len(imu.parts) == 1:
                raise
            note = (f"IMU part {k + 1} of {len(imu.parts)} ({(rows.end_ns - rows.start_ns) / 1e9:.1f} s) "
                    f"not processed: {err}")
            log.warning("%s", note)
            notes.append(note)
    if not results:
        raise NavError(f"no part of the IMU data could be processed ({'; '.join(notes)})")
    smoothed = [r.smoothed for r in results if r.smoothed is not None]
    return _Run(output.concatenate([r.forward for r in results]),
                output.concatenate(smoothed) if smoothed else None, results, results[0].mode, notes)


def _gnss_only(args: argparse.Namespace) -> int:
    """No --imu: the GNSS-only filter (insgps_ros.flows.gnss_only)."""
    from insgps_ros.cli._helpers import UsageError, overrides
    from insgps_ros.flows.gnss_only import process_gnss_only, summary
    from insgps_ros.io.errors import DataError
    from insgps_ros.nav.errors import NavError
    from insgps_ros.params.gnss import load_gnss_settings

    unused = [o for o, v in (("--fixes", args.fixes), ("--heading", args.heading),
                             ("--lever-arm", args.lever_arm), ("--imu-calibration", args.imu_calibration),
                             ("--reference", args.reference)) if v is not None]
    if unused:
        raise UsageError(f"{', '.join(unused)} need --imu (the GNSS-only mode has no IMU)")
    if args.master_position is not None and args.master is None:
        print("insgps process: --master-position given without --master", file=sys.stderr)
        return 1
    try:
        settings = load_gnss_settings(_config_file(args.config, "gnss.yaml"), overrides(args, "gnss"))
        result = process_gnss_only(settings, args.remote, list(args.nav), args.master, args.master_position,
                                   args.out)
    except (DataError, NavError) as err:
        print(f"insgps process: {err}", file=sys.stderr)
        return 1
    print(summary(result, args.out))
    return 0


def run(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from insgps_ros.cli._helpers import overrides
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.fixes_csv import read_fixes_csv
    from insgps_ros.io.heading_csv import read_heading_csv
    from insgps_ros.io.process_inputs import check_lever_arm, load_gnss, load_imu
    from insgps_ros.io.solution_csv import write_solution
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.filter import process as pr
    from insgps_ros.params import ekf as ekf_params
    from insgps_ros.params import mechanization
    from insgps_ros.params.gnss import load_gnss_settings
    from insgps_ros.params.process import load_process_settings

    t_start = time.perf_counter()
    _check_sources(args)
    if args.imu is None:
        return _gnss_only(args)
    # parameters first: a bad file, key or --set value is a usage error before any data are read
    if args.config is not None and not args.config.is_dir():
        print(f"insgps process: --config {args.config}: not a folder", file=sys.stderr)
        return 1
    if args.master_position is not None and args.master is None:
        print("insgps process: --master-position given without --master", file=sys.stderr)
        return 1
    ekf_file = _config_file(args.config, "ekf.yaml")
    ekf = ekf_params.load_ekf_settings(ekf_file, overrides(args, "ekf"))
    fcfg = ekf.filter
    if args.lever_arm is not None:
        fcfg = dataclasses.replace(fcfg, lever_arm_b_m=check_lever_arm(args.lever_arm))
    gnss_settings = load_gnss_settings(_config_file(args.config, "gnss.yaml"), overrides(args, "gnss"))
    alignment = ekf_params.load_alignment(ekf_file, overrides(args, "ekf"))
    mech_overrides = overrides(args, "mechanization")
    mech = mechanization.load_mechanization(_config_file(args.config, "mechanization.yaml"), mech_overrides)
    proc_settings = load_process_settings(_config_file(args.config, "process.yaml"),
                                          overrides(args, "process"))
    strapdown = mech.strapdown
    try:
        imu = load_imu(args.imu, args.imu_calibration, args.config, proc_settings, mech_overrides)
        gnss = None
        fixes = None
        fix_note = ""
        if args.fixes is not None:
            ff = read_fixes_csv(args.fixes)
            fixes = ff.fixes
            outages = _fix_outages(fixes, proc_settings.fix_max_interval_s)
            fix_note = (f"loosely coupled on {len(fixes)} receiver fixes of {args.fixes} "
                        f"({ff.with_velocity} with velocity; skipped: {dict(ff.skipped) or 'none'}; "
                        f"{len(outages)} outage(s) longer than {proc_settings.fix_max_interval_s:g} s"
                        + (f", longest {max(o[1] for o in outages):.1f} s" if outages else "") + ")")
            master_note = fix_note
        else:
            master_pos = (
                None if args.master_position is None else np.array(args.master_position, dtype=np.float64)
            )
            gnss, master_note = load_gnss(args.remote, args.nav, args.master, master_pos, gnss_settings)
            # one part: its passes are the last use of the observation epochs (freed before the
            # smoother and the outputs); several parts read them again
            gnss.release_after_passes = len(imu.parts) == 1
        headings = read_heading_csv(args.heading) if args.heading is not None else []
        reference = _load_reference(args.reference) if args.reference is not None else None
        args.out.mkdir(parents=True, exist_ok=True)
        options = pr.ProcessOptions(
            filter=fcfg,
            alignment=alignment,
            strapdown=strapdown,
            levelling_max_s=ekf.levelling_max_s,
            moving_tilt_sigma_rad=ekf.moving_tilt_sigma_rad,
            use_gsf=ekf.gsf_enabled,
            second_pass=ekf.second_pass,
            smooth=ekf.smoother,
        )
        first_ns, last_ns = imu.parts[0].start_ns, imu.parts[-1].end_ns
        progress, bar = _progress(last_ns - first_ns, first_ns)
        t_read = time.perf_counter()
        try:
            result = _process_parts(imu, options, gnss, fixes, headings, progress)
        finally:
            if bar is not None:
                bar.close()
        t_proc = time.perf_counter()
        source = (f"fixes {args.fixes}" if args.fixes is not None
                  else f"remote {args.remote}, nav {', '.join(map(str, args.nav))}")
        comments = [
            f"insgps process: {source}; {master_note}",
            f"IMU {args.imu} ({imu.units}, {imu.rate_hz:g} Hz); calibration: {imu.calibration}",
            f"lever arm {fcfg.lever_arm_b_m.tolist()} m (body x right, y forward, z up); "
            f"heading {args.heading or 'none'}",
            "rows on the 1/64 s GPS-time grid; IMU point; heading clockwise from North",
            *[g.describe(args.imu) for g in imu.gaps],
        ]
        write_solution(args.out / "forward.csv", result.forward, [*comments, "forward filter alone"])
        best = result.smoothed if result.smoothed is not None else result.forward
        write_solution(
            args.out / "solution.csv",
            best,
            [
                *comments,
                "forward filter + Rauch-Tung-Striebel smoother"
                if result.smoothed is not None
                else "forward filter (smoother off in ekf.yaml)",
            ],
        )
        t_write = time.perf_counter()
        timing = {"read_s": t_read - t_start, "process_s": t_proc - t_read, "write_s": t_write - t_proc}
        report = _report(args, result, imu, master_note, reference, timing)
        _write_text(args.out / "report.md", report)
    except (DataError, NavError, OSError) as err:
        print(f"insgps process: {err}", file=sys.stderr)
        return 1
    span = (result.forward.gps_ns[-1] - result.forward.gps_ns[0]) / 1e9 if len(result.forward) else 0.0
    wall = time.perf_counter() - t_start
    gaps = f"; {len(imu.gaps)} IMU gap(s), {len(imu.parts)} part(s)" if imu.gaps else ""
    print(
        f"insgps process: {len(best)} rows over {span:.0f} s ({result.mode}{gaps}) -> "
        f"{args.out}/solution.csv, forward.csv, report.md in {wall:.1f} s "
        f"({span / max(wall, 1e-9):.0f}x real time)"
    )
    return 0


def _fix_outages(fixes: Any, max_interval_s: float) -> list[tuple[int, float]]:
    """(GPS ns of the last fix before, length s) of every interval between fixes above the limit."""
    out = []
    for a, b in itertools.pairwise(fixes):
        dt = (b.gps_ns - a.gps_ns) / 1e9
        if dt > max_interval_s:
            out.append((a.gps_ns, dt))
    return out


def _write_text(path: Path, text: str) -> None:
    import os

    tmp = path.with_name(f".{path.name}.partial")
    tmp.write_text(text)
    os.replace(tmp, path)


def _load_reference(path: Path) -> Any:
    import numpy as np

    from insgps_ros.io.errors import DataError
    from insgps_ros.io.trajectory.csv import read_trajectory
    from insgps_ros.nav.filter.evaluation import Reference

    t = read_trajectory(path)
    if len(t) < 2:
        raise DataError(f"{path}: fewer than two reference rows")
    d2r = math.pi / 180.0
    v = t.values
    bad = [c for c in ("lat_deg", "lon_deg", "height_m") if not np.all(np.isfinite(v[c]))]
    if bad:
        raise DataError(f"{path}: empty or non-finite values in {bad}")
    return Reference(
        t.gps_ns,
        v["lat_deg"] * d2r,
        v["lon_deg"] * d2r,
        v["height_m"],
        np.stack([v["vel_e_mps"], v["vel_n_mps"], v["vel_u_mps"]], axis=1),
        v["roll_deg"] * d2r,
        v["pitch_deg"] * d2r,
        v["heading_deg"] * d2r,
    )


def _report(
    args: argparse.Namespace,
    result: Any,
    imu: Any,
    master_note: str,
    reference: Any,
    timing: dict[str, float],
) -> str:
    from collections import Counter

    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.filter import evaluation as ev

    events: Counter[str] = Counter()
    first: Counter[str] = Counter()
    counters: dict[str, Counter[str]] = {k: Counter() for k in ("updates", "offered", "rejected", "sources")}
    for part in result.parts:
        events.update(part.final.stats)
        first.update(part.first.stats)
        st = part.final.engine.counters
        counters["updates"].update(st.updates)
        counters["offered"].update(st.offered_rows)
        counters["rejected"].update(st.rejected_rows)
        counters["sources"].update(st.rejected_sources)
    source = (f"- receiver fixes `{args.fixes}`; {master_note}" if args.fixes is not None
              else f"- remote `{args.remote}`, navigation `{'`, `'.join(map(str, args.nav))}`; {master_note}")
    lines = [
        "# insgps process report",
        "",
        source,
        f"- IMU `{args.imu}`: {imu.units}, {imu.rate_hz:g} Hz, {imu.samples} samples; calibration: "
        f"{imu.calibration}",
        f"- heading `{args.heading}`" if args.heading else "- no dual-antenna heading",
        f"- mode: {result.mode}; rows: {len(result.forward)} forward, "
        f"{len(result.smoothed) if result.smoothed is not None else 0} smoothed",
        f"- time: read {timing['read_s']:.2f} s, filter + smoother {timing['process_s']:.2f} s, "
        f"write {timing['write_s']:.2f} s",
        "",
    ]
    if imu.gaps or imu.short_parts:
        bridged = [g for g in imu.gaps if g.bridged]
        lines += [
            f"## IMU gaps: {len(imu.gaps)} ({len(bridged)} bridged, {imu.bridged_samples} samples "
            f"interpolated; {len(imu.gaps) - len(bridged)} not bridged: {len(imu.parts)} part(s) processed "
            "one after the other, each starting again from GNSS)",
            "",
            *[f"- {g.describe(args.imu)}" for g in imu.gaps],
            *[f"- a part of {span:.1f} s from GPS ns {t0} is shorter than imu_part_min_s: left out"
              for t0, span in imu.short_parts],
            *[f"- {note}" for note in result.notes],
            "",
        ]
    lines += [
        "## Counters (final pass" + (", all parts" if len(result.parts) > 1 else "") + ")",
        "",
        "```",
        json.dumps(
            {
                "events": dict(events),
                "first pass": dict(first),
                "updates": dict(counters["updates"]),
                "rows offered": dict(counters["offered"]),
                "rows rejected by the gate": dict(counters["rejected"]),
                "satellites rejected (blunder attribution)": dict(counters["sources"]),
            },
            indent=1,
        ),
        "```",
        "",
    ]
    for part in result.parts:
        p1 = part.first
        if p1.aligned_ns is not None and not p1.aligned_at_start:
            lines += [
                f"Heading aligned after {(p1.aligned_ns - p1.start_ns) / 1e9:.1f} s "
                f"(sigma {math.degrees(p1.aligned_sigma_rad):.2f} deg)"
                + ("; the smoothed solution comes from a second pass started with that heading carried "
                   "back." if part.final is not p1 else "; no second pass (ekf.yaml second_pass)."),
                "",
            ]
    if reference is not None:
        for name, sol in (
            ("smoothed (solution.csv)", result.smoothed),
            ("forward (forward.csv)", result.forward),
        ):
            if sol is None:
                continue
            err = ev.errors(sol, reference)
            tab = ev.table(err)
            lines += [
                f"## Errors against `{args.reference}`: {name}, {tab.n} rows",
                "",
                ev.markdown_tables(tab, digits=4),
                f"max: position {tab.pos_max.round(4).tolist()} m, "
                f"attitude {tab.att_max.round(4).tolist()} deg",
                "",
            ]
            try:
                c = ev.nees(sol, err)
                lines += [
                    f"NEES (9 navigation states, {c.epochs} epochs at 1 Hz): "
                    f"{100 * c.share_in_band:.1f} % inside the 95 % band [{c.band[0]:.2f}, {c.band[1]:.2f}], "
                    f"{100 * c.share_below_upper:.1f} % below "
                    f"its upper bound; mean {c.mean_nees:.2f} (9 expected); by block (3 dof): "
                    + ", ".join(f"{k} {100 * v:.0f} %" for k, v in c.share_in_band_by_block.items()),
                    "",
                ]
            except NavError as exc:
                lines += [f"NEES not computed: {exc}", ""]
    return "\n".join(lines) + "\n"
