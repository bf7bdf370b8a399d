"""Run the benchmarks: ``make bench`` or ``python benchmarks/run.py [name ...]``.

Each ``benchmarks/bench_<name>.py`` defines ``run() -> dict`` returning its figures; this runner
prints them and saves ``benchmarks/results/<name>.json`` (with the machine and date), which the
README quotes. Benchmarks measure; tests assert correctness.
"""

from __future__ import annotations

import datetime as dt
import importlib.util
import json
import os
import platform
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    wanted = set(argv)
    results_dir = HERE / "results"
    results_dir.mkdir(exist_ok=True)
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
                        "processor": platform.processor() or platform.machine()},
            "figures": figures,
        }
        for key, value in figures.items():
            print(f"   {key}: {value}")
        (results_dir / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
