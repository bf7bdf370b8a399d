"""The launcher's process supervision with real child processes."""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

import pytest

from insgps_ros.nodes.supervisor import EXIT_CONFIG, EXIT_GAVE_UP, EXIT_OK, ProcessSpec, Supervisor


def _py(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def _run(sup: Supervisor, seconds: float) -> bool:
    end = time.monotonic() + seconds
    ok = True
    while time.monotonic() < end and ok:
        ok = sup.poll()
        time.sleep(0.02)
    return ok


def test_a_node_that_keeps_dying_ends_the_run(caplog: pytest.LogCaptureFixture) -> None:
    sup = Supervisor([ProcessSpec("crasher", _py("raise SystemExit(1)"))], max_restarts=3,
                     restart_window_s=30)
    sup.start()
    with caplog.at_level(logging.WARNING, logger="insgps.run"):
        ok = _run(sup, 5.0)
    sup.stop()
    assert not ok and sup.exit_status == EXIT_GAVE_UP and sup.restart_counts["crasher"] == 3
    assert sup.failure == "crasher could not be kept alive"
    lines = [r.message for r in caplog.records]
    assert sum("crasher died (status 1)" in m and "restarting" in m for m in lines) == 3


def test_a_refused_configuration_is_not_restarted() -> None:
    sup = Supervisor([ProcessSpec("picky", _py(f"raise SystemExit({EXIT_CONFIG})"))])
    sup.start()
    ok = _run(sup, 3.0)
    sup.stop()
    assert not ok and sup.exit_status == EXIT_CONFIG and sup.restart_counts["picky"] == 0


def test_one_death_is_restarted_and_the_run_goes_on(tmp_path: Path) -> None:
    marker = tmp_path / "died"
    code = (f"import os, time, pathlib\np = pathlib.Path({str(marker)!r})\n"
            "if not p.exists():\n    p.touch(); os.kill(os.getpid(), 9)\ntime.sleep(30)\n")
    steady = _py("import time; time.sleep(30)")
    sup = Supervisor([ProcessSpec("once", _py(code)), ProcessSpec("steady", steady)])
    sup.start()
    first = sup.pids()["once"]
    assert _run(sup, 2.0)
    assert sup.restart_counts == {"once": 1, "steady": 0}
    assert sup.pids()["once"] != first and sup.exit_status == EXIT_OK
    sup.stop()
    assert sup.pids() == {}


def test_stop_escalates_for_children_that_ignore_signals() -> None:
    polite = _py("import time\ntry:\n    time.sleep(30)\nexcept KeyboardInterrupt:\n    pass\n")
    stubborn = _py("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                   "signal.signal(signal.SIGTERM, signal.SIG_IGN)\ntime.sleep(30)\n")
    sup = Supervisor([ProcessSpec("polite", polite), ProcessSpec("stubborn", stubborn)], stop_timeout_s=0.5)
    sup.start()
    time.sleep(0.5)
    t0 = time.monotonic()
    sup.stop()
    assert sup.pids() == {}
    assert sup.children["polite"].popen.returncode == 0
    assert sup.children["stubborn"].popen.returncode == -9
    assert time.monotonic() - t0 < 3.0
