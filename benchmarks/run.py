"""Run the benchmarks: ``make bench`` or ``python benchmarks/run.py [--update-results] [name ...]``.

Each ``benchmarks/bench_<name>.py`` defines ``run() -> dict`` returning its figures; this runner
prints them, saves them (with the machine and date) to ``benchmarks/runs/<name>.json`` (not
tracked) and lists the figures that differ from the committed reference in
``benchmarks/results/<name>.json``, which the README quotes. ``--update-results`` writes the
reference instead (commit it with the README figures it changes). Benchmarks measure; tests
assert correctness.

Any Python works: without the project importable (outside the venv) the runner re-starts itself
with the checkout's ``.venv/bin/python`` (``make setup`` creates it).
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.util
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
VENV_PYTHON = HERE.parent / ".venv" / "bin" / "python"


def _ensure_project() -> None:
    if importlib.util.find_spec("insgps_ros") is not None:
        return
    if VENV_PYTHON.exists() and Path(sys.prefix).resolve() != VENV_PYTHON.parent.parent.resolve():
        print(f"benchmarks/run.py: insgps_ros is not importable here; using {VENV_PYTHON}", file=sys.stderr)
        os.execv(str(VENV_PYTHON), [str(VENV_PYTHON), *sys.argv])
    sys.exit(f"benchmarks/run.py: the insgps_ros package is not importable and {VENV_PYTHON} does not "
             "exist; run 'make setup' first")


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key, value in new.items():
        before = old.get(key)
        if isinstance(value, dict) and isinstance(before, dict):
            out += _differences(before, value, f"{prefix}{key}.")
        elif before != value:
            out.append(f"{prefix}{key}: {before} -> {value}")
    return out


def _parse(argv: list[str], known: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="benchmarks/run.py",
        description="Run the benchmarks, print their figures and save them (benchmarks/runs/<name>.json).",
        epilog=f"known benchmarks: {', '.join(known)}")
    parser.add_argument("names", nargs="*", metavar="NAME", help="benchmarks to run (default: all)")
    parser.add_argument("--update-results", action="store_true",
                        help="write the committed reference benchmarks/results/<name>.json instead")
    return parser.parse_args(argv)


def _load_average() -> list[float]:
    # Saved beside every figure: this 2-core machine is shared, and wall times follow its load.
    return [round(v, 2) for v in os.getloadavg()]


def main(argv: list[str]) -> int:
    known = sorted(p.stem[len("bench_"):] for p in HERE.glob("bench_*.py"))
    args = _parse(argv, known)
    update = args.update_results
    wanted = set(args.names)
    results_dir = HERE / "results"
    runs_dir = HERE / "runs"
    target = results_dir if update else runs_dir
    target.mkdir(exist_ok=True)
    unknown = sorted(wanted - set(known))
    if unknown:
        print(f"benchmarks/run.py: no benchmark named {', '.join(unknown)}; known: {', '.join(known)}",
              file=sys.stderr)
        return 2
    status = 0
    for path in sorted(HERE.glob("bench_*.py")):
        name = path.stem[len("bench_"):]
        if wanted and name not in wanted:
            continue
        spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
        assert spec and spec.loader
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        print(f"== {name}", flush=True)
        load_start = _load_average()
        try:
            figures = module.run()
        except Exception as err:  # report and continue with the other benchmarks
            print(f"   FAILED: {type(err).__name__}: {err}")
            status = 1
            continue
        record = {
            "benchmark": name,
            "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                        "processor": platform.processor() or platform.machine(),
                        "load_avg_1_5_15_min_at_start": load_start,
                        "load_avg_1_5_15_min_at_end": _load_average()},
            "figures": figures,
        }
        for key, value in figures.items():
            print(f"   {key}: {value}")
        (target / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n")
        reference = results_dir / f"{name}.json"
        if not update and reference.is_file():
            changed = _differences(json.loads(reference.read_text()).get("figures", {}),
                                   json.loads(json.dumps(figures)))
            print(f"   saved to {target / f'{name}.json'}; vs {reference.relative_to(HERE.parent)}: "
                  + (f"{len(changed)} figures differ" if changed else "every figure equal"))
            for line in changed:
                print(f"     {line}")
    return status


if __name__ == "__main__":
    _ensure_project()
    sys.exit(main(sys.argv[1:]))
