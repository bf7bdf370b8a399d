"""benchmarks/run.py runs from any Python and leaves the committed reference figures alone."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from tests.conftest import ROOT


def test_rerun_does_not_rewrite_the_reference(tmp_path: Path) -> None:
    bench = tmp_path / "benchmarks"
    (bench / "results").mkdir(parents=True)
    shutil.copy(ROOT / "benchmarks" / "run.py", bench / "run.py")
    (bench / "bench_dummy.py").write_text("def run():\n    return {'a': 1, 'b': {'c': 2.5}}\n")
    reference = {"benchmark": "dummy", "figures": {"a": 1, "b": {"c": 2.0}}}
    (bench / "results" / "dummy.json").write_text(json.dumps(reference))
    result = subprocess.run([sys.executable, str(bench / "run.py")], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert json.loads((bench / "results" / "dummy.json").read_text()) == reference      # untouched
    assert json.loads((bench / "runs" / "dummy.json").read_text())["figures"] == {"a": 1, "b": {"c": 2.5}}
    assert "1 figures differ" in result.stdout and "b.c: 2.0 -> 2.5" in result.stdout
    update = subprocess.run([sys.executable, str(bench / "run.py"), "--update-results"], capture_output=True,
                            text=True, timeout=60)
    assert update.returncode == 0
    assert json.loads((bench / "results" / "dummy.json").read_text())["figures"]["b"] == {"c": 2.5}


def test_runs_outside_the_venv() -> None:
    """The base interpreter (no project installed) re-starts the runner with .venv/bin/python."""
    base = getattr(sys, "_base_executable", sys.executable)
    result = subprocess.run([base, "-I", str(ROOT / "benchmarks" / "run.py"), "no-such-benchmark"],
                            capture_output=True, text=True, timeout=120, cwd="/")
    assert result.returncode == 2, result.stderr        # the runner got as far as checking the name
    assert "insgps_ros is not importable here; using" in result.stderr
    assert "no benchmark named no-such-benchmark; known: " in result.stderr and "rinex" in result.stderr


def test_help_and_unknown_options_run_nothing(tmp_path: Path) -> None:
    """``--help`` prints the usage and an unknown option is refused; neither runs a benchmark
    (2026-12-20: ``run.py --help`` ran the bags benchmark for five minutes)."""
    bench = tmp_path / "benchmarks"
    bench.mkdir()
    shutil.copy(ROOT / "benchmarks" / "run.py", bench / "run.py")
    (bench / "bench_dummy.py").write_text("def run():\n    raise SystemExit('the benchmark ran')\n")
    shown = subprocess.run([sys.executable, str(bench / "run.py"), "--help"], capture_output=True, text=True,
                           timeout=60)
    assert shown.returncode == 0 and "known benchmarks: dummy" in shown.stdout
    refused = subprocess.run([sys.executable, str(bench / "run.py"), "--updat-results"], capture_output=True,
                             text=True, timeout=60)
    assert refused.returncode == 2 and "unrecognized arguments: --updat-results" in refused.stderr
    assert "the benchmark ran" not in shown.stderr + refused.stderr
    assert not (bench / "runs").exists()


def test_saves_the_load_average(tmp_path: Path) -> None:
    bench = tmp_path / "benchmarks"
    bench.mkdir()
    shutil.copy(ROOT / "benchmarks" / "run.py", bench / "run.py")
    (bench / "bench_dummy.py").write_text("def run():\n    return {'a': 1}\n")
    subprocess.run([sys.executable, str(bench / "run.py")], check=True, capture_output=True, timeout=60)
    machine = json.loads((bench / "runs" / "dummy.json").read_text())["machine"]
    assert len(machine["load_avg_1_5_15_min_at_start"]) == 3
    assert len(machine["load_avg_1_5_15_min_at_end"]) == 3
