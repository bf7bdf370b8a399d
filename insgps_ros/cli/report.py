"""``insgps report``: tables, plots and KML of a solution file.

    insgps report SOLUTION.csv [--reference REF.csv] [--innovations INNOV.csv] [--out DIR] [--no-plots]

SOLUTION.csv is any file of DESIGN.md's trajectory layout (``solution.csv`` / ``forward.csv`` of
``insgps process`` or ``insgps replay``, ``insgps gnss`` output); REF.csv a reference trajectory of
the same layout. With a reference: the thesis-style error tables (tables 6.1-6.6 layout), the share
of errors inside the file's sigmas, the NEES, error plots with +-sigma envelopes (figs. 6.7-6.9);
without: sigma plots and the trajectory only. Also the trajectory as KML, satellites (and PDOP when
the file has a ``pdop`` column), innovations when ``innovations.csv`` lies beside the solution or is
named. DIR defaults to ``report/`` beside SOLUTION.csv; it receives report.md, report.json,
trajectory.kml and the PNGs (:mod:`insgps_ros.flows.report`). Plots need matplotlib (the ``plots``
extra); without it the tables and the KML are written and the command says the plots were skipped.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

NAME = "report"
HELP = "report of a solution CSV: thesis-style error tables, plots with sigma envelopes, KML"
log = logging.getLogger("insgps.report")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("solution", type=Path, help="solution CSV (trajectory layout with sd_ columns)")
    parser.add_argument("--reference", type=Path, help="reference trajectory CSV")
    parser.add_argument("--innovations", type=Path,
                        help="innovations CSV (default: innovations.csv beside the solution, if any)")
    parser.add_argument("--out", type=Path, help="output folder (default: report/ beside the solution)")
    parser.add_argument("--no-plots", action="store_true", help="tables and KML only")


def run(args: argparse.Namespace) -> int:
    from insgps_ros.flows.report import make_report
    from insgps_ros.io.errors import DataError

    out = args.out if args.out is not None else args.solution.parent / "report"
    try:
        for p, what in ((args.solution, "solution"), (args.reference, "--reference"),
                        (args.innovations, "--innovations")):
            if p is not None and not p.is_file():
                raise DataError(f"{p}: no such file ({what})")
        if out.exists() and not out.is_dir():
            raise DataError(f"--out {out}: is a file; give a folder")
        result = make_report(args.solution, out, args.reference, args.innovations,
                             want_plots=not args.no_plots)
    except DataError as err:
        print(f"insgps report: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("insgps report: interrupted; nothing written", file=sys.stderr)
        return 130
    print(result.markdown.split("## Figures")[0].rstrip())
    print()
    for note in result.notes:
        print(f"insgps report: {note}")
    print(f"insgps report: {len(result.files)} files in {out}: "
          + ", ".join(sorted(f.name for f in result.files)))
    return 0
